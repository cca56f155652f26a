//! One zone's missed-mine figures together (issue 3, "The join and the estimates"), and
//! the order in which zones should be cleared.

use std::cmp::Ordering;

use serde::Serialize;

use crate::survey::estimate::{
    horvitz_thompson, p_miss, per_area, upper_bound, HorvitzThompson, UpperBound, DEFAULT_ALPHA,
    DEFAULT_MIN_DETECTABILITY, DEFAULT_UPPER_BOUND_CAP,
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
    /// Detectability (0–1) at each found item, one per detection counted in the zone.
    pub detection_p: &'a [f64],
    /// The zone's area-weighted mean detectability D̄ (0–1); `None` when unknown (no
    /// valid pixel under the zone).
    pub mean_detectability: Option<f64>,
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
    /// D̄, the zone's area-weighted mean detectability (0–1); `None` when unknown.
    pub mean_detectability: Option<f64>,
    /// Per detection: `N̂ = Σ 1/p_i` with its variance, floors and clamps.
    pub horvitz_thompson: HorvitzThompson,
    /// Per area: `n / D̄`; `None` when D̄ is unknown or 0.
    pub per_area_expected_total: Option<f64>,
    /// Per area: `n / D̄ − n`; `None` when D̄ is unknown or 0.
    pub per_area_expected_undetected: Option<f64>,
    /// Largest count present still consistent with finding `n_found` at D̄ (95 % by
    /// default); `None` when D̄ is unknown or 0.
    pub upper_bound: Option<UpperBound>,
    /// `1 − D̄`: probability that an item present was missed; `None` when D̄ is unknown.
    pub p_miss: Option<f64>,
    /// Found items per hectare; `None` for a zone of zero area.
    pub found_per_ha: Option<f64>,
    /// Per-area expected total per hectare; `None` for zero area or unknown D̄.
    pub expected_per_ha: Option<f64>,
}

/// Computes every figure of one zone.
///
/// ```
/// use clearsight::survey::zone::{estimate_zone, EstimateParams, ZoneInput};
/// let z = estimate_zone(
///     &ZoneInput { id: "A", area_m2: 10_000.0, detection_p: &[0.1], mean_detectability: Some(0.1) },
///     &EstimateParams::default(),
/// );
/// assert_eq!(z.per_area_expected_undetected, Some(9.0));
/// ```
pub fn estimate_zone(input: &ZoneInput, params: &EstimateParams) -> ZoneEstimate {
    let n = input.detection_p.len();
    let d = input.mean_detectability;
    let per_area = per_area(n, d);
    let hectares =
        (input.area_m2.is_finite() && input.area_m2 > 0.0).then_some(input.area_m2 / M2_PER_HA);
    ZoneEstimate {
        id: input.id.to_string(),
        area_m2: input.area_m2,
        n_found: n,
        mean_detectability: d,
        horvitz_thompson: horvitz_thompson(input.detection_p, params.min_detectability),
        per_area_expected_total: per_area.map(|p| p.0),
        per_area_expected_undetected: per_area.map(|p| p.1),
        upper_bound: upper_bound(n, d, params.alpha, params.upper_bound_cap),
        p_miss: p_miss(d),
        found_per_ha: hectares.map(|ha| n as f64 / ha),
        expected_per_ha: hectares.zip(per_area).map(|(ha, p)| p.0 / ha),
    }
}

/// Which expected-undetected figure ranks the zones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub enum RankBy {
    /// `n / D̄ − n` (the default): defined for every zone with a known D̄, consistent
    /// with the upper bound, and robust to a single detection at a low p_i.
    #[default]
    PerArea,
    /// `Σ 1/p_i − n` (Horvitz–Thompson): 0 for every zone where nothing was found.
    HorvitzThompson,
}

/// The clearance priority: indices into `zones`, most urgent first.
///
/// Zones are ranked by expected undetected (the estimator `by` names) descending, then
/// by upper bound descending (a capped bound counts as its cap), then by `id`, then by
/// position in `zones`, so the order is total and deterministic. A missing figure (D̄
/// unknown or 0) ranks below every known one.
///
/// # Runtime
/// O(z log z) for z zones.
pub fn priority_order(zones: &[ZoneEstimate], by: RankBy) -> Vec<usize> {
    let undetected = |z: &ZoneEstimate| match by {
        RankBy::PerArea => z.per_area_expected_undetected,
        RankBy::HorvitzThompson => Some(z.horvitz_thompson.expected_undetected),
    };
    let mut order: Vec<usize> = (0..zones.len()).collect();
    order.sort_by(|&a, &b| {
        let (za, zb) = (&zones[a], &zones[b]);
        descending(undetected(za), undetected(zb))
            .then_with(|| {
                let ub = |z: &ZoneEstimate| z.upper_bound.map(|u| u.count as f64);
                descending(ub(za), ub(zb))
            })
            .then_with(|| za.id.cmp(&zb.id))
            .then_with(|| a.cmp(&b))
    });
    order
}

/// Larger first; `None` and NaN last.
fn descending(a: Option<f64>, b: Option<f64>) -> Ordering {
    let key = |v: Option<f64>| v.filter(|x| !x.is_nan());
    match (key(a), key(b)) {
        (Some(x), Some(y)) => y.total_cmp(&x),
        (Some(_), None) => Ordering::Less,
        (None, Some(_)) => Ordering::Greater,
        (None, None) => Ordering::Equal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zone(id: &str, p: &[f64], d: Option<f64>) -> ZoneEstimate {
        let input = ZoneInput {
            id,
            area_m2: 5_000.0,
            detection_p: p,
            mean_detectability: d,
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
        assert_eq!(z.expected_per_ha, Some(8.0));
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
        let unknown = zone("nodata", &[], None);
        assert_eq!((unknown.upper_bound, unknown.p_miss), (None, None));
        let flat = estimate_zone(
            &ZoneInput {
                id: "line",
                area_m2: 0.0,
                detection_p: &[],
                mean_detectability: Some(0.5),
            },
            &EstimateParams::default(),
        );
        assert_eq!((flat.found_per_ha, flat.expected_per_ha), (None, None));
    }

    #[test]
    fn priority_ranks_by_undetected_then_bound_then_id() {
        let zones = vec![
            zone("b", &[], Some(0.5)),       // 0 missed, bound 4
            zone("high", &[0.2], Some(0.2)), // 4 missed
            zone("unknown", &[0.5], None),   // no per-area figure
            zone("a", &[], Some(0.5)),       // ties with "b" on both: id decides
            zone("c", &[], Some(0.1)),       // 0 missed, bound 28
        ];
        let ids = |o: Vec<usize>| {
            o.into_iter()
                .map(|i| zones[i].id.clone())
                .collect::<Vec<_>>()
        };
        assert_eq!(
            ids(priority_order(&zones, RankBy::PerArea)),
            ["high", "c", "a", "b", "unknown"]
        );
        // Horvitz–Thompson: "high" 4 missed, "unknown" 1, the empty zones 0.
        assert_eq!(
            ids(priority_order(&zones, RankBy::HorvitzThompson)),
            ["high", "unknown", "c", "a", "b"]
        );
        assert!(priority_order(&[], RankBy::PerArea).is_empty());
    }
}
