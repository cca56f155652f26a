//! The empirical-Bayes objective with its exact gradient and Hessian on `[logit π, ln α,
//! ln μ]`: what Newton's method needs at each step in one pass over the zones, instead of
//! the eighteen passes of central differences. Every calibration draw of a report fits
//! the density distribution again, so this pass is most of a large report's work.
//!
//! Per zone with effective area E, x = μE, q = x/(α + x) and ℓ₁ = ln(1 + x/α):
//! - `ln P(none | contaminated) = −α ℓ₁`: ∂/∂ln α = α(q − ℓ₁), ∂/∂ln μ = −αq; second
//!   derivatives α(q − ℓ₁) + αq², −αq² and −αq(1 − q);
//! - n finds add `lnΓ(α + n) − lnΓ(α) + n(ln μ − ln(α + x))` (with `ψ` and `ψ′`
//!   differences for the shape, and ±n(1 − q), −n q(1 − q) for the rest);
//! - the share π enters through `ln π` and `ln(1 − π)`, whose derivatives in logit π are
//!   `1 − π`, `−π` and `−π(1 − π)`;
//! - a sum of exponentials (no find: empty or contaminated and unseen; finds that are a
//!   likelihood) mixes its terms' derivatives by their weights s: gradient `Σ s g`,
//!   Hessian `Σ s (H + g gᵀ) − ḡ ḡᵀ`.
//!
//! Checked against central differences of [`super::fit::log_posterior`] in the tests.

use super::fit::{ln_shares, max_count, FitZone, LnGammaTable, Theta};
use super::Hyperprior;

/// A value with its gradient and Hessian in the three parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Jet {
    /// The value.
    pub v: f64,
    /// Its gradient.
    pub g: [f64; 3],
    /// Its Hessian.
    pub h: [[f64; 3]; 3],
}

impl Jet {
    const ZERO: Jet = Jet {
        v: 0.0,
        g: [0.0; 3],
        h: [[0.0; 3]; 3],
    };

    /// `self + k · other`.
    fn add_scaled(&mut self, other: &Jet, k: f64) {
        self.v += k * other.v;
        for i in 0..3 {
            self.g[i] += k * other.g[i];
            for j in 0..3 {
                self.h[i][j] += k * other.h[i][j];
            }
        }
    }

    /// `ln Σ exp(cᵢ + termᵢ)` for constants cᵢ: the terms' derivatives mixed by their
    /// weights. `None` when every term is −∞. A few terms (a zone's "no find" has two)
    /// keep their weights on the stack.
    fn log_sum_exp(terms: &[(f64, Jet)]) -> Option<Jet> {
        let top = terms
            .iter()
            .map(|(c, t)| c + t.v)
            .fold(f64::NEG_INFINITY, f64::max);
        if top == f64::NEG_INFINITY || top.is_nan() {
            return None;
        }
        let mut few = [0.0; 8];
        let mut many = Vec::new();
        let weights: &mut [f64] = if terms.len() <= few.len() {
            &mut few[..terms.len()]
        } else {
            many.resize(terms.len(), 0.0);
            &mut many
        };
        for (w, (c, t)) in weights.iter_mut().zip(terms) {
            *w = (c + t.v - top).exp();
        }
        let total: f64 = weights.iter().sum();
        let mut out = Jet {
            v: top + total.ln(),
            ..Jet::ZERO
        };
        for ((_, t), w) in terms.iter().zip(weights.iter()) {
            let s = w / total;
            for i in 0..3 {
                out.g[i] += s * t.g[i];
                for j in 0..3 {
                    out.h[i][j] += s * (t.h[i][j] + t.g[i] * t.g[j]);
                }
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                out.h[i][j] -= out.g[i] * out.g[j];
            }
        }
        Some(out)
    }
}

/// What every zone shares at one point of the parameters.
struct Shared {
    alpha: f64,
    mu: f64,
    m: f64,
    /// `ln π` and `ln(1 − π)` with their derivatives (in logit π only).
    ln_empty: Jet,
    ln_full: Jet,
    table: LnGammaTable,
}

impl Shared {
    fn new(zones: &[FitZone], theta: &Theta) -> Shared {
        let [t, a, m] = *theta;
        let (le, lf) = ln_shares(t);
        let pi = le.exp();
        let curv = -pi * (1.0 - pi);
        let only_t = |v: f64, g: f64| {
            let mut j = Jet { v, ..Jet::ZERO };
            j.g[0] = g;
            j.h[0][0] = curv;
            j
        };
        let alpha = a.exp();
        Shared {
            alpha,
            mu: m.exp(),
            m,
            ln_empty: only_t(le, 1.0 - pi),
            ln_full: only_t(lf, -pi),
            table: LnGammaTable::with_derivatives(alpha, max_count(zones)),
        }
    }

    /// What the counts of a zone of effective area `e` share: `ln(1 − π) + ln P(none |
    /// contaminated)`, q and `ln μ − ln(α + x)`.
    fn zone(&self, e: f64) -> ZoneTerms {
        let alpha = self.alpha;
        let x = self.mu * e;
        let q = x / (alpha + x);
        let l1 = (x / alpha).ln_1p();
        let mut none = self.ln_full;
        none.add_scaled(
            &Jet {
                v: -alpha * l1,
                g: [0.0, alpha * (q - l1), -alpha * q],
                h: [
                    [0.0; 3],
                    [0.0, alpha * (q - l1) + alpha * q * q, -alpha * q * q],
                    [0.0, -alpha * q * q, -alpha * q * (1.0 - q)],
                ],
            },
            1.0,
        );
        ZoneTerms {
            none,
            q,
            per_find: self.m - (alpha + x).ln(),
        }
    }

    /// `ln P(n)` of a zone (without `n ln E − lnΓ(n + 1)`): for no find, empty or
    /// contaminated and unseen; for n finds, contaminated with n seen.
    fn count(&self, z: &ZoneTerms, n: f64) -> Jet {
        if n == 0.0 {
            return Jet::log_sum_exp(&[(0.0, self.ln_empty), (0.0, z.none)]).unwrap_or(Jet {
                v: f64::NEG_INFINITY,
                ..Jet::ZERO
            });
        }
        let (alpha, q) = (self.alpha, z.q);
        let (d1, d2) = self.table.psi(n);
        let c = n * q * (1.0 - q);
        let mut j = z.none;
        j.add_scaled(
            &Jet {
                v: self.table.shift(n) + n * z.per_find,
                g: [0.0, alpha * d1 - n * (1.0 - q), n * (1.0 - q)],
                h: [
                    [0.0; 3],
                    [0.0, alpha * d1 - alpha * alpha * d2 - c, c],
                    [0.0, c, -c],
                ],
            },
            1.0,
        );
        j
    }
}

/// What the counts of one zone share at one point of the parameters.
struct ZoneTerms {
    /// `ln(1 − π) + ln P(none | contaminated)`.
    none: Jet,
    /// `x / (α + x)`, x = μE.
    q: f64,
    /// `ln μ − ln(α + x)`.
    per_find: f64,
}

/// The log marginal likelihood of the zones and the hyperprior's log density at `theta`,
/// with gradient and Hessian: [`super::fit::log_posterior`] and its derivatives.
pub(super) fn log_posterior_jet(zones: &[FitZone], prior: &Hyperprior, theta: &Theta) -> Jet {
    let shared = Shared::new(zones, theta);
    let mut total = Jet::ZERO;
    for z in zones {
        let terms = shared.zone(z.effective_m2);
        match &z.fixed {
            Some(fixed) => {
                let mixed: Vec<(f64, Jet)> = z
                    .finds
                    .iter()
                    .zip(fixed)
                    .map(|(&(_, n), &c)| (c, shared.count(&terms, n)))
                    .collect();
                match Jet::log_sum_exp(&mixed) {
                    Some(j) => total.add_scaled(&j, 1.0),
                    None => total.v = f64::NEG_INFINITY,
                }
            }
            None => {
                for &(w, n) in z.finds {
                    total.add_scaled(&shared.count(&terms, n), w);
                }
            }
        }
    }
    let sd = [prior.logit_empty_sd, prior.ln_shape_sd, prior.ln_density_sd];
    let mean = [
        prior.logit_empty_mean,
        prior.ln_shape_mean,
        prior.ln_density_mean,
    ];
    total.v += prior.log_density(theta);
    for i in 0..3 {
        let prec = 1.0 / (sd[i] * sd[i]);
        total.g[i] -= (theta[i] - mean[i]) * prec;
        total.h[i][i] -= prec;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::super::fit::{log_posterior, trigamma};
    use super::*;

    /// Central differences of `log_posterior`, step `h`.
    fn numeric(zones: &[FitZone], prior: &Hyperprior, x: &Theta, h: f64) -> Jet {
        let f = |d: &[(usize, f64)]| {
            let mut y = *x;
            for &(i, s) in d {
                y[i] += s;
            }
            log_posterior(zones, prior, &y)
        };
        let mut j = Jet {
            v: f(&[]),
            ..Jet::ZERO
        };
        for i in 0..3 {
            j.g[i] = (f(&[(i, h)]) - f(&[(i, -h)])) / (2.0 * h);
            for k in 0..3 {
                j.h[i][k] = (f(&[(i, h), (k, h)]) - f(&[(i, h), (k, -h)]) - f(&[(i, -h), (k, h)])
                    + f(&[(i, -h), (k, -h)]))
                    / (4.0 * h * h);
            }
        }
        j
    }

    #[test]
    fn trigamma_meets_its_known_values() {
        let pi2 = std::f64::consts::PI.powi(2);
        assert!((trigamma(1.0) - pi2 / 6.0).abs() < 1e-10);
        assert!((trigamma(0.5) - pi2 / 2.0).abs() < 1e-10);
        // ψ′(x) − ψ′(x + 1) = 1/x².
        for x in [0.03, 0.7, 3.3, 12.0, 250.0] {
            assert!(
                (trigamma(x) - trigamma(x + 1.0) - 1.0 / (x * x)).abs()
                    < 1e-9 * (1.0 / (x * x)).max(1.0)
            );
        }
    }

    #[test]
    fn the_derivatives_are_those_of_the_objective() {
        // Zones with no find, whole counts, a count that is not whole (expected finds),
        // a distribution of finds and finds that are a likelihood.
        let counts = [(1.0, 0.0)];
        let three = [(1.0, 3.0)];
        let expected = [(1.0, 2.4)];
        let spread = [(0.2, 0.0), (0.5, 1.0), (0.3, 4.0)];
        let lik = [(0.6, 0.0), (0.3, 1.0), (0.1, 2.0)];
        let fixed: Vec<f64> = lik
            .iter()
            .map(|&(w, n): &(f64, f64)| {
                w.ln() - statrs::function::gamma::ln_gamma(n + 1.0) + n * 35.0f64.ln()
            })
            .collect();
        let zones = vec![
            FitZone {
                effective_m2: 80.0,
                finds: &counts,
                fixed: None,
            },
            FitZone {
                effective_m2: 12.0,
                finds: &three,
                fixed: None,
            },
            FitZone {
                effective_m2: 300.0,
                finds: &expected,
                fixed: None,
            },
            FitZone {
                effective_m2: 45.0,
                finds: &spread,
                fixed: None,
            },
            FitZone {
                effective_m2: 35.0,
                finds: &lik,
                fixed: Some(fixed),
            },
        ];
        let prior = Hyperprior::default();
        for x in [
            [0.0, 0.0, -4.6],
            [-2.0, 1.5, -3.0],
            [1.5, -2.0, -6.0],
            [0.3, 4.0, -2.0],
        ] {
            let exact = log_posterior_jet(&zones, &prior, &x);
            let num = numeric(&zones, &prior, &x, 1e-4);
            assert!(
                (exact.v - num.v).abs() < 1e-9 * num.v.abs().max(1.0),
                "{x:?}"
            );
            for i in 0..3 {
                let scale = num.g.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                assert!(
                    (exact.g[i] - num.g[i]).abs() < 1e-6 * scale,
                    "g {x:?}: {:?} vs {:?}",
                    exact.g,
                    num.g
                );
                for k in 0..3 {
                    let scale = num.h.iter().flatten().fold(1.0f64, |m, v| m.max(v.abs()));
                    assert!(
                        (exact.h[i][k] - num.h[i][k]).abs() < 1e-4 * scale,
                        "h {x:?}: {:?} vs {:?}",
                        exact.h,
                        num.h
                    );
                }
            }
        }
    }
}
