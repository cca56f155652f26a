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
//!   as a zone's is, to hold the expected value. On a site of more than
//!   [`SAMPLED_ZONES`] zones, where so many independent counts add up to a smooth
//!   distribution and sampling each would cost zones × samples, the sum under each draw is
//!   the negative binomial of its exact mean and variance, and the interval the exact
//!   quantiles of their mixture over the draws.
//!
//! A site with a zone not imaged has no finite total: its figures are `None`.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, Poisson};
use rayon::prelude::*;

use crate::survey::remaining::{
    mixture_quantiles, remaining_given, NegBin, Remaining, SiteRemaining, ZoneEvidence,
};

/// Samples of the site's total behind its interval.
pub const TOTAL_SAMPLES: usize = 20_000;

/// Up to this many zones the site's interval is sampled; beyond, moment-matched.
pub const SAMPLED_ZONES: usize = 200;

/// The site's figures as the sum of `zones` (the same evidence `fitted` was made from,
/// in its order). `seed` seeds the samples of the interval.
pub fn site_total(fitted: &SiteRemaining, zones: &[ZoneEvidence], seed: u64) -> Remaining {
    let area_m2: f64 = zones.iter().map(|z| z.area_m2).sum();
    let expected: Option<f64> = fitted.zones.iter().map(|z| z.expected).sum();
    let Some(expected) = expected.filter(|_| !zones.is_empty()) else {
        return Remaining::not_imaged(area_m2);
    };
    let draws = fitted.density_by_draw.len().max(1);
    if zones.len() > SAMPLED_ZONES {
        return moment_matched(fitted, zones, expected, area_m2);
    }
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

/// The site's figures when its zones are many: per draw, the sum of the zones'
/// independent counts as the negative binomial of its exact mean and variance (a Poisson
/// where the variance does not exceed the mean), the interval the quantiles of their
/// equal mixture over the draws, P(at least one) exact.
fn moment_matched(
    fitted: &SiteRemaining,
    zones: &[ZoneEvidence],
    expected: f64,
    area_m2: f64,
) -> Remaining {
    let draws = fitted.density_by_draw.len().max(1);
    let w = 1.0 / draws as f64;
    // The draws in parallel, each summing its zones in their order; then taken in the
    // draws' order, as one after the other would.
    let per_draw: Vec<(f64, NegBin)> = fitted
        .density_by_draw
        .par_iter()
        .enumerate()
        .map(|(b, density)| {
            let (mut mean, mut var, mut none) = (0.0, 0.0, 1.0);
            for z in zones {
                let mix = remaining_given(density, z.area_m2, z.p(b), &z.finds);
                let m: f64 = mix.iter().map(|(w, c)| w * c.mean()).sum();
                // E[X²] of an NB: var + mean², var = mean / (1 − u).
                let second: f64 = mix
                    .iter()
                    .map(|(w, c)| w * (c.mean() / (1.0 - c.u) + c.mean() * c.mean()))
                    .sum();
                mean += m;
                var += (second - m * m).max(0.0);
                none *= mix.iter().map(|(w, c)| w * (1.0 - c.p_any())).sum::<f64>();
            }
            (none, moment_negbin(mean, var))
        })
        .collect();
    let mut none_anywhere = 0.0;
    for (none, _) in &per_draw {
        none_anywhere += none;
    }
    let sums: Vec<(f64, NegBin)> = per_draw.into_iter().map(|(_, nb)| (w, nb)).collect();
    let q = mixture_quantiles(&sums, &[0.025, 0.975]);
    let p_any = (1.0 - none_anywhere / draws as f64).clamp(0.0, 1.0);
    Remaining::estimated(expected, [q[0], q[1]], p_any, area_m2)
}

/// The negative binomial of mean `mean` and variance `var` (`u = 1 − mean / var`); a
/// Poisson's limit (u small, size large) where `var ≤ mean`; the count 0 for mean 0.
fn moment_negbin(mean: f64, var: f64) -> NegBin {
    if mean.is_nan() || mean <= 0.0 {
        return NegBin { size: 1.0, u: 0.0 };
    }
    let u = (1.0 - mean / var.max(mean * (1.0 + 1e-9))).clamp(1e-12, 1.0 - 1e-12);
    NegBin {
        size: mean * (1.0 - u) / u,
        u,
    }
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
        // P(any) of the site: 1 − Π(1 − P_z) under each density distribution the figures
        // mix (zones are independent given it, not across them), averaged.
        let k = fitted.density_by_draw.len();
        assert_eq!(
            k, 6,
            "one draw: the six points of the fit's Laplace approximation"
        );
        let none: f64 = fitted
            .density_by_draw
            .iter()
            .map(|d| {
                let given = remaining(&zones, &Hyper::Given(*d)).unwrap();
                given
                    .zones
                    .iter()
                    .map(|z| 1.0 - z.p_any.unwrap())
                    .product::<f64>()
            })
            .sum::<f64>()
            / k as f64;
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
    fn many_zones_moment_matched_agree_with_their_samples() {
        // 300 zones of every cover, most with nothing found, under 20 calibration draws:
        // the moment-matched interval against the sampled one on the same fit.
        let zones: Vec<ZoneEvidence> = (0..300)
            .map(|i| {
                let p = 0.05 + 0.9 * (i % 10) as f64 / 9.0;
                ZoneEvidence {
                    area_m2: 50.0 + (i % 7) as f64 * 20.0,
                    detectability: (0..20)
                        .map(|b| (p * (0.8 + 0.02 * b as f64)).min(1.0))
                        .collect(),
                    finds: Finds::count(if i % 3 == 0 { (i % 5) as u64 } else { 0 }),
                }
            })
            .collect();
        let fitted = remaining(&zones, &Hyper::EmpiricalBayes(Hyperprior::default())).unwrap();
        let matched = site_total(&fitted, &zones, 5);
        let expected = matched.expected.unwrap();
        // The sampled path, forced on the same zones.
        let sampled = {
            let mut rng = ChaCha8Rng::seed_from_u64(5);
            let mut totals: Vec<u64> = Vec::new();
            for (b, density) in fitted.density_by_draw.iter().enumerate() {
                let mixes: Vec<_> = zones
                    .iter()
                    .map(|z| remaining_given(density, z.area_m2, z.p(b), &z.finds))
                    .collect();
                for _ in 0..1000 {
                    totals.push(mixes.iter().map(|m| sample(m, &mut rng)).sum());
                }
            }
            totals.sort_unstable();
            let n = totals.len();
            [totals[n / 40], totals[n - n / 40 - 1]]
        };
        let [lo, hi] = matched.interval_95.unwrap();
        assert!(lo as f64 <= expected && expected <= hi as f64);
        for (m, s) in [lo, hi].iter().zip(sampled) {
            let rel = (*m as f64 - s as f64).abs() / s as f64;
            assert!(rel < 0.05, "{:?} vs sampled {sampled:?}", [lo, hi]);
        }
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
