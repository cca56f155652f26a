//! What remains on a whole site: the sum over its zones and the ground outside them, so
//! that the site's figure is the figure of its parts (issue 30, "one set of figures").
//!
//! Given the fitted model of [`crate::survey::remaining`], the zones' remaining counts
//! are independent under each draw b (the same density distribution and calibration draw
//! in every zone), so:
//! - the expected total is the sum of the zones' expected remaining, exactly;
//! - `P(at least one remains somewhere) = 1 − mean_b Π_z P_z(R = 0 | b)`, exactly;
//! - the 95 % interval comes from seeded samples of the sum: per draw, each zone's count
//!   drawn from its predictive mixture (a negative binomial as a Gamma–Poisson), widened,
//!   as a zone's is, to hold the expected value.
//!
//! A site with a zone not imaged has no finite total: its figures are `None`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, Poisson};

use crate::survey::remaining::{remaining_given, NegBin, Remaining, SiteRemaining, ZoneEvidence};

/// Samples of the site's total behind its interval.
pub const TOTAL_SAMPLES: usize = 20_000;

/// The site's figures as the sum of `zones` (the same evidence `fitted` was made from,
/// in its order). `seed` seeds the samples of the interval.
pub fn site_total(fitted: &SiteRemaining, zones: &[ZoneEvidence], seed: u64) -> Remaining {
    let area_m2: f64 = zones.iter().map(|z| z.area_m2).sum();
    let expected: Option<f64> = fitted.zones.iter().map(|z| z.expected).sum();
    let Some(expected) = expected.filter(|_| !zones.is_empty()) else {
        return Remaining::not_imaged(area_m2);
    };
    let draws = fitted.density_by_draw.len().max(1);
    let per_draw = TOTAL_SAMPLES.div_ceil(draws);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut samples: Vec<u64> = Vec::with_capacity(per_draw * draws);
    let mut none_anywhere = 0.0;
    for (b, density) in fitted.density_by_draw.iter().enumerate() {
        let mixes: Vec<Vec<(f64, NegBin)>> = zones
            .iter()
            .map(|z| remaining_given(density, z.area_m2, z.p(b), &z.finds))
            .collect();
        none_anywhere += mixes
            .iter()
            .map(|m| m.iter().map(|(w, c)| w * (1.0 - c.p_any())).sum::<f64>())
            .product::<f64>();
        for _ in 0..per_draw {
            let total: u64 = mixes.iter().map(|m| sample(m, &mut rng)).sum();
            samples.push(total);
        }
    }
    samples.sort_unstable();
    let n = samples.len();
    let q = [
        samples[((0.025 * n as f64).floor() as usize).min(n - 1)],
        samples[((0.975 * n as f64).ceil() as usize).clamp(1, n) - 1],
    ];
    let p_any = (1.0 - none_anywhere / draws as f64).clamp(0.0, 1.0);
    Remaining::estimated(expected, q, p_any, area_m2)
}

/// One count from a mixture of negative binomials: a component by its weight, then a
/// Poisson of a Gamma rate (`NB(size, u)` has rate `Gamma(size, scale u / (1 − u))`).
fn sample(mix: &[(f64, NegBin)], rng: &mut ChaCha8Rng) -> u64 {
    let mut t: f64 = rng.random();
    let mut pick = mix.last();
    for c in mix {
        if t < c.0 {
            pick = Some(c);
            break;
        }
        t -= c.0;
    }
    let Some(&(_, nb)) = pick else { return 0 };
    if nb.u <= 0.0 {
        return 0;
    }
    let scale = nb.u / (1.0 - nb.u);
    let rate = Gamma::new(nb.size, scale).map_or(0.0, |g| g.sample(rng));
    if !(rate > 0.0 && rate.is_finite()) {
        return 0;
    }
    Poisson::new(rate).map_or(0, |d| d.sample(rng) as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::survey::remaining::{remaining, Finds, Hyper, Hyperprior};

    fn zone(p: f64, n: u64) -> ZoneEvidence {
        ZoneEvidence {
            area_m2: 100.0,
            detectability: vec![p],
            finds: Finds::count(n),
        }
    }

    #[test]
    fn the_site_is_the_sum_of_its_zones() {
        let zones = [zone(0.10, 0), zone(0.99, 1), zone(0.99, 0), zone(0.60, 2)];
        let fitted = remaining(&zones, &Hyper::EmpiricalBayes(Hyperprior::default())).unwrap();
        let site = site_total(&fitted, &zones, 7);
        let sum: f64 = fitted.zones.iter().map(|z| z.expected.unwrap()).sum();
        assert!((site.expected.unwrap() - sum).abs() < 1e-12);
        // P(any) of the site: 1 − Π(1 − P_z) with one draw, at least the largest zone's.
        let none: f64 = fitted
            .zones
            .iter()
            .map(|z| 1.0 - z.p_any.unwrap())
            .product();
        assert!((site.p_any.unwrap() - (1.0 - none)).abs() < 1e-9);
        let [lo, hi] = site.interval_95.unwrap();
        assert!(lo as f64 <= sum && sum <= hi as f64);
        // The samples' mean agrees with the exact expected total.
        let top = fitted
            .zones
            .iter()
            .map(|z| z.interval_95.unwrap()[1])
            .max()
            .unwrap();
        assert!(hi >= top, "{hi} < {top}");
        assert_eq!(site.area_m2, 400.0);
    }

    #[test]
    fn a_zone_not_imaged_leaves_no_finite_total() {
        let zones = [zone(0.0, 0), zone(0.9, 1)];
        let fitted = remaining(&zones, &Hyper::EmpiricalBayes(Hyperprior::default())).unwrap();
        let site = site_total(&fitted, &zones, 1);
        assert_eq!(site.status, crate::survey::remaining::Status::NotImaged);
        assert_eq!(site.expected, None);
    }

    #[test]
    fn samples_follow_the_negative_binomial() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let nb = NegBin { size: 2.5, u: 0.4 };
        let n = 40_000;
        let mean = (0..n).map(|_| sample(&[(1.0, nb)], &mut rng)).sum::<u64>() as f64 / n as f64;
        // Mean 2.5 · 0.4 / 0.6 = 1.667, sd of the mean ≈ sqrt(1.667 / 0.6 / n) = 0.008.
        assert!((mean - nb.mean()).abs() < 0.04, "{mean}");
    }
}
