//! One zone's missed-mine figures together (issue 3, "The join and the estimates"): the
//! map's estimators (n/D̄, Horvitz–Thompson, the upper bound), kept as diagnostics beside
//! what remains ([`crate::survey::remaining`]), which ranks the zones.

use serde::Serialize;

use crate::survey::estimate::{
    horvitz_thompson, p_miss, per_area_by_class, upper_bound, HorvitzThompson, UpperBound,
    DEFAULT_ALPHA, DEFAULT_MIN_DETECTABILITY, DEFAULT_UPPER_BOUND_CAP,
};

/// Square metres in a hectare.
const M2_PER_HA: f64 = 10_000.0;

/// Parameters of the zone estimates, with the CLI's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct EstimateParams {
    /// Floor on each detection's detectability for Horvitz–Thompson (0.05).
    pub min_detectability: f64,
    /// Significance of the upper bound (0.05: a 95 % bound).
    pub alpha: f64,
    /// Largest count the upper bound's search considers (10⁷).
    pub upper_bound_cap: u64,
}

impl Default for EstimateParams {
    fn default() -> Self {
        EstimateParams {
            min_detectability: DEFAULT_MIN_DETECTABILITY,
            alpha: DEFAULT_ALPHA,
            upper_bound_cap: DEFAULT_UPPER_BOUND_CAP,
        }
    }
}

/// What one zone's estimates are computed from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneInput<'a> {
    /// The zone's name or id (also the last tie-breaker of the priority order).
    pub id: &'a str,
    /// The zone's area, m².
    pub area_m2: f64,
    /// Detectability (0–1) at each found item for its own class, one per detection
    /// counted in the zone; NaN where the map has no value.
    pub detection_p: &'a [f64],
    /// The zone's mean detectability of each found item's own class (0–1, unimaged
    /// ground counted as 0), in the order of `detection_p`.
    pub found_class_mean: &'a [f64],
    /// The zone's area-weighted mean detectability D̄ of the reference class (0–1),
    /// unimaged ground counted as 0; `None` for a zone of zero area.
    pub mean_detectability: Option<f64>,
    /// Share of the zone's area with a detectability value (imaged and valid), 0–1.
    pub imaged_fraction: Option<f64>,
}

/// Every missed-mine figure of one zone (DOMAIN.md, "What was missed").
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneEstimate {
    /// The zone's name or id.
    pub id: String,
    /// The zone's area, m².
    pub area_m2: f64,
    /// Items found: every detection counted in the zone, whatever its detectability.
    pub n_found: usize,
    /// D̄, the zone's area-weighted mean detectability of the reference class (0–1),
    /// unimaged ground counted as 0; `None` for a zone of zero area.
    pub mean_detectability: Option<f64>,
    /// Share of the zone's area that was imaged with a valid detectability, 0–1.
    pub imaged_fraction: Option<f64>,
    /// The D̄ the per-area figures, the bound and P(miss) use: the harmonic mean of the
    /// found items' own-class D̄, or the reference D̄ when nothing was found
    /// ([`crate::survey::estimate::PerArea`]); `None` when no finite figure exists.
    pub effective_detectability: Option<f64>,
    /// Per detection: `N̂ = Σ 1/p_i` with its variance, floors and clamps.
    pub horvitz_thompson: HorvitzThompson,
    /// Per area: `Σ_c n_c / D̄_c`; `None` when a needed D̄ is 0 (nothing imaged).
    pub per_area_expected_total: Option<f64>,
    /// Per area: `Σ_c n_c / D̄_c − n`; `None` when a needed D̄ is 0.
    pub per_area_expected_undetected: Option<f64>,
    /// Largest count present still consistent with finding `n_found` at the effective
    /// D̄ (95 % by default); `None` when no finite bound exists (nothing imaged).
    pub upper_bound: Option<UpperBound>,
    /// `1 − D̄` (effective): probability that an item present was missed; `None` when
    /// unknown.
    pub p_miss: Option<f64>,
    /// Found items per hectare; `None` for a zone of zero area.
    pub found_per_ha: Option<f64>,
    /// Per-area expected total per hectare; `None` for zero area or unknown D̄.
    pub expected_total_per_area_per_ha: Option<f64>,
    /// The figures through a field calibration, when the model has one.
    pub calibrated: Option<crate::survey::calibrated::CalibratedEstimate>,
    /// What remains: the headline figures, the ones the ranking uses
    /// ([`crate::survey::remaining`]); set by the site's analysis, which fits the model
    /// over all the site's zones.
    pub remaining: Option<crate::survey::remaining::Remaining>,
}

/// Computes every figure of one zone.
///
/// ```
/// use clearsight::survey::zone::{estimate_zone, EstimateParams, ZoneInput};
/// let z = estimate_zone(
///     &ZoneInput {
///         id: "A",
///         area_m2: 10_000.0,
///         detection_p: &[0.1],
///         found_class_mean: &[0.1],
///         mean_detectability: Some(0.1),
///         imaged_fraction: Some(1.0),
///     },
///     &EstimateParams::default(),
/// );
/// assert_eq!(z.per_area_expected_undetected, Some(9.0));
/// ```
pub fn estimate_zone(input: &ZoneInput, params: &EstimateParams) -> ZoneEstimate {
    let n = input.detection_p.len();
    let per_area = per_area_by_class(input.found_class_mean, input.mean_detectability);
    let d = per_area.map(|p| p.effective_detectability);
    let hectares =
        (input.area_m2.is_finite() && input.area_m2 > 0.0).then_some(input.area_m2 / M2_PER_HA);
    ZoneEstimate {
        id: input.id.to_string(),
        area_m2: input.area_m2,
        n_found: n,
        mean_detectability: input.mean_detectability,
        imaged_fraction: input.imaged_fraction,
        effective_detectability: d,
        horvitz_thompson: horvitz_thompson(input.detection_p, params.min_detectability),
        per_area_expected_total: per_area.map(|p| p.expected_total),
        per_area_expected_undetected: per_area.map(|p| p.expected_undetected),
        upper_bound: upper_bound(n, d, params.alpha, params.upper_bound_cap),
        p_miss: p_miss(d).or_else(|| (input.area_m2 > 0.0).then_some(1.0)),
        found_per_ha: hectares.map(|ha| n as f64 / ha),
        expected_total_per_area_per_ha: hectares.zip(per_area).map(|(ha, p)| p.expected_total / ha),
        calibrated: None,
        remaining: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zone(id: &str, p: &[f64], d: Option<f64>) -> ZoneEstimate {
        let means = vec![d.unwrap_or(0.0); p.len()];
        let input = ZoneInput {
            id,
            area_m2: 5_000.0,
            detection_p: p,
            found_class_mean: &means,
            mean_detectability: d,
            imaged_fraction: Some(1.0),
        };
        estimate_zone(&input, &EstimateParams::default())
    }

    #[test]
    fn zone_figures_by_hand() {
        // Two found in half a hectare at D̄ = 0.5: 4 expected in all, 2 missed, 8 / ha.
        let z = zone("A", &[0.5, 0.25], Some(0.5));
        assert_eq!(z.n_found, 2);
        assert_eq!(z.per_area_expected_total, Some(4.0));
        assert_eq!(z.per_area_expected_undetected, Some(2.0));
        assert_eq!(z.found_per_ha, Some(4.0));
        assert_eq!(z.expected_total_per_area_per_ha, Some(8.0));
        assert_eq!(z.p_miss, Some(0.5));
        // 1/0.5 + 1/0.25 = 6.
        assert!((z.horvitz_thompson.expected_total - 6.0).abs() < 1e-12);
        assert!(z.upper_bound.unwrap().count >= 2);
    }

    #[test]
    fn empty_zone_keeps_its_upper_bound() {
        let z = zone("empty", &[], Some(0.9));
        assert_eq!(z.per_area_expected_undetected, Some(0.0));
        assert_eq!(
            z.upper_bound,
            Some(UpperBound {
                count: 1,
                capped: false
            })
        );
        // Nothing imaged: no finite bound, and anything present was missed.
        let unseen = zone("nodata", &[], Some(0.0));
        assert_eq!((unseen.upper_bound, unseen.p_miss), (None, Some(1.0)));
        let flat = estimate_zone(
            &ZoneInput {
                id: "line",
                area_m2: 0.0,
                detection_p: &[],
                found_class_mean: &[],
                mean_detectability: None,
                imaged_fraction: None,
            },
            &EstimateParams::default(),
        );
        assert_eq!(
            (flat.found_per_ha, flat.expected_total_per_area_per_ha),
            (None, None)
        );
        assert_eq!(flat.p_miss, None);
    }
}
