//! How far a zone departs from its site's calibration: the spread `τ_zone` of a zone
//! effect `v_zone ~ N(0, τ_zone²)`, added on the logit scale to the site's own `u_site`.
//!
//! One curve per site is not the whole truth: within a site the detector departs from
//! the map differently in grass, in flowers and on gravel (light, the vegetation's
//! structure, what photogrammetry makes of it), and the calibration's curve is the mean
//! over them. A report's zone figures that ignored it would be sure of a curve that
//! holds for no zone in particular; with `τ_zone` every zone's draws carry their own
//! departure ([`crate::survey::calibrated`]).
//!
//! `τ_zone` is estimated from the QA zones the reports record (each reference item's
//! `zone` in truth.geojson) in two maximum-likelihood fits of the chosen form
//! ([`super::fit::fit_ml`]): one with a random effect per site, one per zone. The zone
//! fit's spread is that of `u_site + v_zone`, `τ_s² + τ_zone²`; the site fit's is
//! `τ_s² + τ_zone² Σ w²` for zones holding shares w of their site's items (a site's
//! effect absorbs its zones' weighted mean: `1/K` for K equal zones), so `τ_zone² =
//! (τ_zone-fit² − τ_site-fit²) / (1 − Σ w²)`, `Σ w²` averaged over the sites (a moment
//! correction). The site draws of a report keep the site fit's τ, which holds that
//! absorbed share too, so a zone's spread in a report is `τ_zone² Σ w²` wider than
//! estimated: slightly cautious. Zones are taken as exchangeable: a zone of a report is
//! like a QA zone drawn at random, whatever its vegetation. A zone-level departure
//! systematic for an environment (every meadow below the curve) is spread over all zones
//! alike, so the intervals widen everywhere rather than move where it applies.

use super::fit::fit_ml;
use super::likelihood::Data;
use super::select::TAU_SEARCH_MAX;
use super::{FieldError, Form, Unit};

/// The zone spread, and what it was estimated from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ZoneSpread {
    /// `τ_zone`, logit scale.
    pub tau: f64,
    /// QA zones it was estimated from.
    pub zones: usize,
    /// Sites with at least two of them.
    pub sites: usize,
}

/// Fewest QA zones `τ_zone` is estimated from.
pub const MIN_ZONES: usize = 6;

/// `τ_zone` of `form` on `units`, `zones[i]` the QA zone of `units[i]` (numbered across
/// sites); `None` when fewer than [`MIN_ZONES`] zones, or fewer than two sites with two
/// zones or more, record their items (then zones cannot be told from sites).
///
/// # Errors
/// As [`fit_ml`].
pub fn zone_spread(
    form: Form,
    units: &[Unit],
    zones: &[Option<usize>],
    n_classes: usize,
) -> Result<Option<ZoneSpread>, FieldError> {
    let mut per_site: std::collections::BTreeMap<usize, std::collections::BTreeSet<usize>> =
        Default::default();
    for (u, z) in units.iter().zip(zones) {
        if let Some(z) = z {
            per_site.entry(u.site).or_default().insert(*z);
        }
    }
    per_site.retain(|_, z| z.len() >= 2);
    let n_zones: usize = per_site.values().map(|z| z.len()).sum();
    if per_site.len() < 2 || n_zones < MIN_ZONES {
        return Ok(None);
    }
    let kept: Vec<(Unit, usize)> = units
        .iter()
        .zip(zones)
        .filter_map(|(u, z)| {
            let z = (*z)?;
            per_site.contains_key(&u.site).then(|| (u.clone(), z))
        })
        .collect();
    let by_site = Data::new(kept.iter().map(|(u, _)| u.clone()).collect(), n_classes);
    let by_zone = Data::new(
        kept.iter()
            .map(|(u, z)| Unit {
                site: *z,
                ..u.clone()
            })
            .collect(),
        n_classes,
    );
    let (site, zone) = rayon::join(
        || fit_ml(form, &by_site, TAU_SEARCH_MAX),
        || fit_ml(form, &by_zone, TAU_SEARCH_MAX),
    );
    let (site_tau, zone_tau) = (site?.tau, zone?.tau);
    let excess = (zone_tau * zone_tau - site_tau * site_tau).max(0.0) / (1.0 - absorbed(&kept));
    Ok(Some(ZoneSpread {
        tau: excess.sqrt(),
        zones: n_zones,
        sites: per_site.len(),
    }))
}

/// The share of the zone spread a site's effect absorbs, averaged over the sites: a
/// site's effect is about its zones' effects weighted by their items, whose variance is
/// `τ_zone² Σ w²` for shares w of the site's items (`1/K` for K equal zones).
fn absorbed(kept: &[(Unit, usize)]) -> f64 {
    let mut items: std::collections::BTreeMap<usize, std::collections::BTreeMap<usize, f64>> =
        Default::default();
    for (u, z) in kept {
        *items.entry(u.site).or_default().entry(*z).or_default() += u.present;
    }
    let shares: Vec<f64> = items
        .values()
        .map(|zones| {
            let total: f64 = zones.values().sum();
            zones.values().map(|n| (n / total).powi(2)).sum::<f64>()
        })
        .collect();
    shares.iter().sum::<f64>() / shares.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Items of a known logistic calibration (α 0.5, β 1) at `sites` sites of `per_zone`
    /// items in each of `k` zones, with site and zone effects of spreads `tau_site` and
    /// `tau_zone`: the units and their zones.
    fn simulate(
        sites: usize,
        k: usize,
        per_zone: usize,
        tau_site: f64,
        tau_zone: f64,
        seed: u64,
    ) -> (Vec<Unit>, Vec<Option<usize>>) {
        simulate_sized(sites, &vec![per_zone; k], tau_site, tau_zone, seed)
    }

    /// As [`simulate`], with zones of `sizes` items in every site.
    fn simulate_sized(
        sites: usize,
        sizes: &[usize],
        tau_site: f64,
        tau_zone: f64,
        seed: u64,
    ) -> (Vec<Unit>, Vec<Option<usize>>) {
        let k = sizes.len();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let (mut units, mut zones) = (vec![], vec![]);
        for s in 0..sites {
            let u = tau_site * normal.sample(&mut rng);
            for (z, &size) in sizes.iter().enumerate() {
                let v = tau_zone * normal.sample(&mut rng);
                for _ in 0..size {
                    let pred: f64 = rng.random_range(0.05..0.95);
                    let eta = 0.5 + (pred / (1.0 - pred)).ln() + u + v;
                    let found = rng.random::<f64>() < 1.0 / (1.0 + (-eta).exp());
                    units.push(Unit {
                        site: s,
                        class: 0,
                        predicted: pred,
                        log_hv_ratio: f64::NAN,
                        found: found as u8 as f64,
                        present: 1.0,
                    });
                    zones.push(Some(s * k + z));
                }
            }
        }
        (units, zones)
    }

    #[test]
    fn the_zone_spread_is_recovered_beside_a_site_spread() {
        // 40 sites of 5 zones: the spread of 200 zone effects is known to about ±0.1.
        let mut estimates = vec![];
        for seed in 1..=3 {
            let (units, zones) = simulate(40, 5, 30, 0.3, 0.5, seed);
            let s = zone_spread(Form::Logistic, &units, &zones, 1)
                .unwrap()
                .unwrap();
            assert_eq!((s.zones, s.sites), (200, 40));
            estimates.push(s.tau);
        }
        let mean = estimates.iter().sum::<f64>() / 3.0;
        assert!((mean - 0.5).abs() < 0.1, "τ_zone {estimates:?}");
    }

    #[test]
    fn unequal_zones_are_weighed_by_their_items() {
        // Zones of 40, 5 and 5 items: a site's effect absorbs 0.66 of the zone spread,
        // not the third of three equal zones.
        let mut estimates = vec![];
        for seed in 6..=9 {
            let (units, zones) = simulate_sized(60, &[40, 5, 5], 0.3, 0.5, seed);
            let s = zone_spread(Form::Logistic, &units, &zones, 1)
                .unwrap()
                .unwrap();
            estimates.push(s.tau);
        }
        let mean = estimates.iter().sum::<f64>() / estimates.len() as f64;
        assert!((mean - 0.5).abs() < 0.1, "τ_zone {estimates:?}");
    }

    #[test]
    fn zones_that_follow_their_site_give_a_spread_near_zero() {
        let (units, zones) = simulate(40, 5, 30, 0.5, 0.0, 4);
        let s = zone_spread(Form::Logistic, &units, &zones, 1)
            .unwrap()
            .unwrap();
        assert!(s.tau < 0.15, "τ_zone {}", s.tau);
    }

    #[test]
    fn without_enough_recorded_zones_there_is_no_estimate() {
        let (units, mut zones) = simulate(3, 2, 20, 0.3, 0.5, 5);
        assert!(zone_spread(Form::Logistic, &units, &zones, 1)
            .unwrap()
            .is_some());
        // One zone per site: zones are sites.
        for (u, z) in units.iter().zip(zones.iter_mut()) {
            *z = Some(u.site);
        }
        assert_eq!(
            zone_spread(Form::Logistic, &units, &zones, 1).unwrap(),
            None
        );
        // Reports that do not record zones.
        let none = vec![None; units.len()];
        assert_eq!(zone_spread(Form::Logistic, &units, &none, 1).unwrap(), None);
    }
}
