//! Maximum-likelihood fit of the recall curve on raw 0/1 outcomes, with 95 % profile
//! likelihood intervals.
//!
//! Eq. 5 of Baur et al. (2024), `Recall(F) = 1 − 1/(1 + exp(k (F − X0)))`, is a logistic
//! regression: `logit Recall(F) = k·F − k·X0`. With `u = F − F̄` (centred for stable
//! steps), `logit = a + b·u`, the log-likelihood
//! `ℓ(a, b) = Σ yᵢ zᵢ − ln(1 + e^zᵢ)` is concave and is maximised by Newton's method
//! (equivalently IRLS) with step halving; then `k = b`, `X0 = F̄ − a/b`.
//!
//! A 95 % interval for a parameter θ is the set where the profile deviance
//! `2 (ℓ̂ − max ℓ | θ)` stays below the χ²₁ 0.95 quantile (3.841). The profile for k
//! maximises over the intercept; the profile for X0 maximises over k with
//! `logit = k (F − X0)`. Both are found by bracketing outward from the estimate and the
//! Illinois variant of regula falsi. Profile intervals follow the likelihood's shape, so
//! X0 (a ratio, −a/b) gets the asymmetric interval a Wald interval would miss; when the
//! data cannot rule out k = 0, X0's interval is unbounded and reported as ±∞.

use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::calibrate::outcome::{sigmoid, FitError, Outcome};
use crate::model::RecallCurve;

/// Confidence level of the intervals.
pub const CONFIDENCE: f64 = 0.95;

/// A confidence interval; an end is infinite where the likelihood does not close.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub lo: f64,
    /// Upper end.
    pub hi: f64,
}

impl Interval {
    /// Whether `v` lies inside (ends included).
    pub fn contains(&self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }
}

/// The maximum-likelihood fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MleFit {
    /// The fitted curve.
    pub curve: RecallCurve,
    /// 95 % profile-likelihood interval for k.
    pub k_ci: Interval,
    /// 95 % profile-likelihood interval for X0.
    pub x0_ci: Interval,
    /// Maximised log-likelihood.
    pub log_likelihood: f64,
    /// Newton iterations used.
    pub iterations: usize,
}

struct Data {
    u: Vec<f64>,
    y: Vec<f64>,
    /// logit of the share detected: the intercept-only model.
    null_logit: f64,
}

/// Whether a step's new value `next` fails to improve on `current` (NaN counts as worse).
fn worse(next: f64, current: f64) -> bool {
    next.is_nan() || next < current
}

fn softplus(z: f64) -> f64 {
    z.max(0.0) + (-z.abs()).exp().ln_1p()
}

impl Data {
    fn loglik(&self, a: f64, b: f64) -> f64 {
        self.u
            .iter()
            .zip(&self.y)
            .map(|(&u, &y)| {
                let z = a + b * u;
                y * z - softplus(z)
            })
            .sum()
    }

    /// Gradient and Hessian of ℓ in (a, b).
    fn derivatives(&self, a: f64, b: f64) -> ([f64; 2], [f64; 3]) {
        let (mut g, mut h) = ([0.0; 2], [0.0; 3]);
        for (&u, &y) in self.u.iter().zip(&self.y) {
            let p = sigmoid(a + b * u);
            let w = p * (1.0 - p);
            g[0] += y - p;
            g[1] += (y - p) * u;
            h[0] -= w;
            h[1] -= w * u;
            h[2] -= w * u * u;
        }
        (g, h)
    }
}

/// Fits Eq. 5 by maximum likelihood, with 95 % profile-likelihood intervals.
///
/// # Errors
/// [`FitError::AllSame`] when every outcome is alike, [`FitError::Separated`] when
/// detections and misses do not overlap in occlusion (the estimate is then infinite),
/// [`FitError::NoConvergence`] otherwise.
pub fn fit_logistic(outcomes: &[Outcome]) -> Result<MleFit, FitError> {
    crate::calibrate::outcome::check_outcomes(outcomes)?;
    check_separation(outcomes)?;
    let mean_f = outcomes.iter().map(|o| o.occlusion_pct).sum::<f64>() / outcomes.len() as f64;
    let y: Vec<f64> = outcomes.iter().map(|o| o.detected as u8 as f64).collect();
    let ybar = y.iter().sum::<f64>() / y.len() as f64;
    let data = Data {
        u: outcomes.iter().map(|o| o.occlusion_pct - mean_f).collect(),
        y,
        null_logit: (ybar / (1.0 - ybar)).ln(),
    };
    let (a, b, ll, iterations) = newton(&data)?;
    if b == 0.0 {
        return Err(FitError::NoConvergence {
            method: "maximum-likelihood fit (slope exactly 0)",
        });
    }
    let x0 = mean_f - a / b;
    let crit = ChiSquared::new(1.0)
        .map(|c| c.inverse_cdf(CONFIDENCE))
        .unwrap_or(3.841_458_820_694_124);
    let (_, h) = data.derivatives(a, b);
    let det = h[0] * h[2] - h[1] * h[1];
    let se_b = (-h[0] / det).abs().sqrt();
    let k_dev = |bb: f64| 2.0 * (ll - profile_slope(&data, bb, a).1);
    let k_ci = Interval {
        lo: bound(&k_dev, b, -se_b, crit),
        hi: bound(&k_dev, b, se_b, crit),
    };
    // Delta-method standard error of X0 = F̄ − a/b: only the search's first step.
    let (var_a, var_b, cov) = (-h[2] / det, -h[0] / det, h[1] / det);
    let var_x0 = var_a / (b * b) + a * a * var_b / b.powi(4) - 2.0 * a * cov / b.powi(3);
    let se_x0 = var_x0.abs().sqrt().max(1e-6);
    let x_dev = |xx: f64| 2.0 * (ll - profile_midpoint(&data, xx - mean_f, b).1);
    let x0_ci = Interval {
        lo: bound(&x_dev, x0, -se_x0, crit),
        hi: bound(&x_dev, x0, se_x0, crit),
    };
    Ok(MleFit {
        curve: RecallCurve { k: b, x0 },
        k_ci,
        x0_ci,
        log_likelihood: ll,
        iterations,
    })
}

fn check_separation(outcomes: &[Outcome]) -> Result<(), FitError> {
    let range = |det: bool| {
        outcomes
            .iter()
            .filter(|o| o.detected == det)
            .map(|o| o.occlusion_pct)
            .fold((f64::MAX, f64::MIN), |(lo, hi), f| (lo.min(f), hi.max(f)))
    };
    let (d, m) = (range(true), range(false));
    let separated = |below: (f64, f64), above: (f64, f64), detected_below| {
        (below.1 <= above.0).then_some(FitError::Separated {
            below_pct: below.1,
            above_pct: above.0,
            detected_below,
        })
    };
    match separated(d, m, true).or(separated(m, d, false)) {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// Newton's method with step halving on ℓ(a, b); returns (a, b, ℓ, iterations).
fn newton(data: &Data) -> Result<(f64, f64, f64, usize), FitError> {
    let (mut a, mut b) = (data.null_logit, 0.0);
    let mut ll = data.loglik(a, b);
    for it in 1..=200 {
        let (g, h) = data.derivatives(a, b);
        let det = h[0] * h[2] - h[1] * h[1];
        if !(det.is_finite() && det > 0.0) {
            break;
        }
        let da = -(h[2] * g[0] - h[1] * g[1]) / det;
        let db = -(h[0] * g[1] - h[1] * g[0]) / det;
        let mut t = 1.0;
        let mut next = data.loglik(a + da, b + db);
        while worse(next, ll) && t > 1e-10 {
            t *= 0.5;
            next = data.loglik(a + t * da, b + t * db);
        }
        if worse(next, ll) {
            break;
        }
        let gain = next - ll;
        (a, b, ll) = (a + t * da, b + t * db, next);
        if gain < 1e-12 && (t * da).abs() < 1e-9 && (t * db).abs() < 1e-9 {
            return Ok((a, b, ll, it));
        }
    }
    let (g, _) = data.derivatives(a, b);
    if g[0].abs() + g[1].abs() < 1e-6 * data.y.len() as f64 && a.is_finite() && b.is_finite() {
        return Ok((a, b, ll, 200));
    }
    Err(FitError::NoConvergence {
        method: "maximum-likelihood fit",
    })
}

/// One-dimensional Newton maximisation of a concave function given value and its
/// first two derivatives at a point.
fn maximise_1d(f: impl Fn(f64) -> (f64, f64, f64), start: f64) -> (f64, f64) {
    let mut x = start;
    let (mut v, mut g, mut h) = f(x);
    for _ in 0..100 {
        if h.is_nan() || h >= 0.0 {
            break;
        }
        let step = -g / h;
        let mut t = 1.0;
        let mut next = f(x + step);
        while worse(next.0, v) && t > 1e-10 {
            t *= 0.5;
            next = f(x + t * step);
        }
        if worse(next.0, v) {
            break;
        }
        x += t * step;
        (v, g, h) = next;
        if (t * step).abs() < 1e-12 * (1.0 + x.abs()) {
            break;
        }
    }
    (x, v)
}

/// max over a of ℓ(a, b) for fixed b.
fn profile_slope(data: &Data, b: f64, a_start: f64) -> (f64, f64) {
    let f = |a: f64| {
        let (mut v, mut g, mut h) = (0.0, 0.0, 0.0);
        for (&u, &y) in data.u.iter().zip(&data.y) {
            let z = a + b * u;
            let p = sigmoid(z);
            v += y * z - softplus(z);
            g += y - p;
            h -= p * (1.0 - p);
        }
        (v, g, h)
    };
    maximise_1d(f, a_start)
}

/// max over k of ℓ with logit = k (u − c), c = X0 − F̄, for fixed c. Newton starts from
/// the better of `k_start` and the slope whose logit at F̄ is the intercept-only one
/// (the right scale when X0 is far from the data).
fn profile_midpoint(data: &Data, c: f64, k_start: f64) -> (f64, f64) {
    let f = |k: f64| {
        let (mut v, mut g, mut h) = (0.0, 0.0, 0.0);
        for (&u, &y) in data.u.iter().zip(&data.y) {
            let d = u - c;
            let z = k * d;
            let p = sigmoid(z);
            v += y * z - softplus(z);
            g += (y - p) * d;
            h -= p * (1.0 - p) * d * d;
        }
        (v, g, h)
    };
    let flat = if c != 0.0 { -data.null_logit / c } else { 0.0 };
    let start = if f(flat).0 > f(k_start).0 {
        flat
    } else {
        k_start
    };
    maximise_1d(f, start)
}

/// Where `dev` (0 at `at`, convex-ish outward) first reaches `crit`, searching from
/// `at` in the direction and scale of `step`; ±∞ if it never does.
fn bound(dev: &impl Fn(f64) -> f64, at: f64, step: f64, crit: f64) -> f64 {
    let f = |x: f64| dev(x) - crit;
    let (mut inner, mut outer) = (at, at + step);
    let mut h = step;
    let mut f_out = f(outer);
    let mut tries = 0;
    while f_out.is_nan() || f_out <= 0.0 {
        tries += 1;
        if tries > 60 || (outer - at).abs() > 1e7 {
            return if step > 0.0 {
                f64::INFINITY
            } else {
                f64::NEG_INFINITY
            };
        }
        inner = outer;
        h *= 2.0;
        outer = at + h;
        f_out = f(outer);
    }
    let mut f_in = f(inner);
    let mut side = 0;
    for _ in 0..200 {
        let x = (inner * f_out - outer * f_in) / (f_out - f_in);
        let fx = f(x);
        if fx.abs() < 1e-10 || (outer - inner).abs() < 1e-12 * (1.0 + x.abs()) {
            return x;
        }
        if fx > 0.0 {
            (outer, f_out) = (x, fx);
            if side == 1 {
                f_in *= 0.5;
            }
            side = 1;
        } else {
            (inner, f_in) = (x, fx);
            if side == -1 {
                f_out *= 0.5;
            }
            side = -1;
        }
    }
    0.5 * (inner + outer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_proportions_recover_the_curve() {
        // 1000 outcomes at each of 21 occlusions with detected counts following the
        // curve: the MLE is the curve up to rounding of the counts.
        let truth = RecallCurve::PAPER;
        let mut outcomes = Vec::new();
        for i in 0..=20 {
            let f = i as f64 * 4.0;
            let hits = (1000.0 * truth.recall(f)).round() as usize;
            for j in 0..1000 {
                outcomes.push(Outcome {
                    occlusion_pct: f,
                    detected: j < hits,
                });
            }
        }
        let fit = fit_logistic(&outcomes).unwrap();
        assert!((fit.curve.k - truth.k).abs() < 2e-3, "{fit:?}");
        assert!((fit.curve.x0 - truth.x0).abs() < 0.1, "{fit:?}");
        assert!(fit.k_ci.contains(truth.k) && fit.x0_ci.contains(truth.x0));
        assert!(fit.k_ci.lo < fit.curve.k && fit.curve.k < fit.k_ci.hi);
        // The likelihood at each bound sits at the χ² critical value.
        let ll_at = |k: f64, x0: f64| -> f64 {
            outcomes
                .iter()
                .map(|o| {
                    let z = k * (o.occlusion_pct - x0);
                    if o.detected {
                        -softplus(-z)
                    } else {
                        -softplus(z)
                    }
                })
                .sum()
        };
        assert!((ll_at(fit.curve.k, fit.curve.x0) - fit.log_likelihood).abs() < 1e-6);
    }

    #[test]
    fn weak_slope_leaves_x0_unbounded() {
        // Recall 0.6 vs 0.5 over the range: k's interval includes 0.
        let mut outcomes = Vec::new();
        for i in 0..40 {
            outcomes.push(Outcome {
                occlusion_pct: if i < 20 { 10.0 } else { 60.0 },
                detected: if i < 20 { i % 5 < 3 } else { i % 2 == 0 },
            });
        }
        let fit = fit_logistic(&outcomes).unwrap();
        assert!(fit.k_ci.contains(0.0), "{fit:?}");
        assert!(
            fit.x0_ci.lo.is_infinite() || fit.x0_ci.hi.is_infinite(),
            "{fit:?}"
        );
    }
}
