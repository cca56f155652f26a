//! The predictive distribution of what remains in one zone: the negative binomial, its
//! mixtures over draws and finds, and the figures (expected, interval, P(any), per ha)
//! drawn from them.

use super::*;

/// A negative binomial on 0, 1, 2, …: `P(k) = Γ(k + size) / (Γ(size) k!) (1 − u)^size u^k`,
/// mean `size · u / (1 − u)`. `u = 1 − q` is the chance of "one more": `u = 0` is the
/// count 0 for sure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NegBin {
    /// Size (real, > 0).
    pub size: f64,
    /// `1 − q` in [0, 1).
    pub u: f64,
}

impl NegBin {
    /// The mean, `size · u / (1 − u)`.
    pub fn mean(&self) -> f64 {
        self.size * self.u / (1.0 - self.u)
    }

    /// `P(count ≥ 1) = 1 − (1 − u)^size`.
    pub fn p_any(&self) -> f64 {
        -(self.size * (-self.u).ln_1p()).exp_m1()
    }
}

/// The posterior predictive of a zone's remaining items under one density distribution
/// and one p̄, for every component n of the finds, weighted as the finds are: with
/// `u = A(1 − p̄) / (β + A)`,
/// - n > 0: the zone holds items, `NB(size α + n, u)`;
/// - n = 0: the zone is empty with the posterior probability
///   `e = π / (π + (1 − π)(β / (β + A p̄))^α)` (nothing remains), else `NB(size α, u)`.
///
/// `p` is taken in [0, 1]. An expected count of finds above 0 counts as finds.
pub fn remaining_given(
    density: &DensityGamma,
    area_m2: f64,
    p: f64,
    finds: &Finds,
) -> Vec<(f64, NegBin)> {
    let p = p.clamp(0.0, 1.0);
    let u = area_m2 * (1.0 - p) / (density.rate_m2 + area_m2);
    let nothing = NegBin { size: 1.0, u: 0.0 };
    let weighted: Vec<(f64, f64)>;
    let components = if finds.likelihood {
        // The posterior of the true finds: the detections' likelihood times the model's
        // distribution of the finds.
        let (ln_empty, ln_full) = match density.empty {
            e if e > 0.0 => (e.ln(), (-e).ln_1p()),
            _ => (f64::NEG_INFINITY, 0.0),
        };
        let (alpha, m, lg) = (
            density.shape,
            density.mean_per_m2().ln(),
            ln_gamma(density.shape),
        );
        let e = area_m2 * p;
        let ln_w: Vec<f64> = finds
            .components
            .iter()
            .map(|&(w, n)| match e > 0.0 {
                true => w.ln() + ln_finds_pmf(ln_empty, ln_full, alpha, m, lg, e, n),
                false if n == 0.0 => 0.0,
                false => f64::NEG_INFINITY,
            })
            .collect();
        let top = ln_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = ln_w.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        weighted = finds
            .components
            .iter()
            .zip(&w)
            .map(|(&(_, n), x)| (x / total, n))
            .collect();
        &weighted
    } else {
        &finds.components
    };
    let mut mix = Vec::with_capacity(components.len() + 1);
    for &(w, n) in components {
        let holds = NegBin {
            size: density.shape + n,
            u,
        };
        if n == 0.0 && density.empty > 0.0 {
            let none_if_full = (-density.shape * (area_m2 * p / density.rate_m2).ln_1p()).exp();
            let empty = density.empty / (density.empty + (1.0 - density.empty) * none_if_full);
            mix.push((w * empty, nothing));
            mix.push((w * (1.0 - empty), holds));
        } else {
            mix.push((w, holds));
        }
    }
    mix
}

/// Mean of a mixture `(weight, NB)`, weights summing to 1.
pub fn mixture_mean(mix: &[(f64, NegBin)]) -> f64 {
    mix.iter().map(|(w, c)| w * c.mean()).sum()
}

/// `P(count ≥ 1)` of a mixture.
pub fn mixture_p_any(mix: &[(f64, NegBin)]) -> f64 {
    mix.iter().map(|(w, c)| w * c.p_any()).sum()
}

/// The smallest k with `P(count ≤ k) ≥ q` for each q of `qs` (ascending, each in (0, 1)),
/// by summing the mixture's mass function from 0 in logarithms (exact to rounding; no
/// underflow of a first term that is tiny).
///
/// # Runtime
/// O(components × the largest quantile).
pub fn mixture_quantiles(mix: &[(f64, NegBin)], qs: &[f64]) -> Vec<u64> {
    let comps: Vec<&(f64, NegBin)> = mix.iter().filter(|(w, _)| *w > MIN_WEIGHT).collect();
    let total: f64 = comps.iter().map(|(w, _)| w).sum();
    // Each component's P(k) is kept as `scale · m`: `m` follows the mass function's
    // ratio `P(k + 1) / P(k) = (k + size) u / (k + 1)` by multiplication alone, and
    // whenever it strays beyond 10^±150 it is folded into `scale` (its logarithm kept
    // apart, so that a first term far below the smallest double is no loss). A step
    // then costs a product per component, not a logarithm and an exponential.
    let mut ln_scale: Vec<f64> = comps.iter().map(|(_, c)| c.size * (-c.u).ln_1p()).collect();
    let mut scale: Vec<f64> = comps
        .iter()
        .zip(&ln_scale)
        .map(|((w, _), l)| w * l.exp())
        .collect();
    let mut m: Vec<f64> = vec![1.0; comps.len()];
    let mut out = Vec::with_capacity(qs.len());
    let mut cdf = 0.0;
    let mut k: u64 = 0;
    for &q in qs {
        loop {
            // P(count = k) summed in the mixture, then P(≤ k).
            let mass: f64 = scale.iter().zip(&m).map(|(f, x)| f * x).sum::<f64>() / total;
            let next = cdf + mass;
            // Rounding can leave the total a hair below 1: a tail that can hold no more
            // mass ends the search.
            if next >= q || (mass == 0.0 && k > 0 && 1.0 - next < 1e-12) || k >= MAX_SCAN {
                out.push(k);
                break;
            }
            cdf = next;
            let per = 1.0 / (k as f64 + 1.0);
            for (i, (_, c)) in comps.iter().enumerate() {
                let x = m[i] * ((k as f64 + c.size) * c.u * per);
                m[i] = x;
                if x != 0.0 && !(1e-150..=1e150).contains(&x) {
                    ln_scale[i] += x.ln();
                    m[i] = 1.0;
                    scale[i] = comps[i].0 * ln_scale[i].exp();
                }
            }
            k += 1;
        }
    }
    out
}

/// The per-zone figures from a mixture of the zone's predictive distributions.
pub(super) fn figures(mix: &[(f64, NegBin)], area_m2: f64) -> Remaining {
    let q = mixture_quantiles(mix, &QUANTILES_95);
    Remaining::estimated(mixture_mean(mix), [q[0], q[1]], mixture_p_any(mix), area_m2)
}
