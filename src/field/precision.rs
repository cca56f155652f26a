//! False positives: the probability that a detection is a real item, as a function of
//! its score, fitted on QA sites where every item is known (a used detection that
//! matched no reference item is a false one). Without it, every false detection would
//! count as a find and inflate the estimated total by `1 / p̄` each.
//!
//! `logit P(real | score) = a + b (score − 0.5)`, by maximum likelihood with a weak
//! normal prior (sd 5) on both coefficients, which keeps them finite when scores
//! separate the real from the false detections perfectly; covariance from the penalised
//! information. A detection without a score takes the pooled share of real ones.

use nalgebra::{Matrix2, Vector2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::form::expit;
use super::FieldError;

/// Prior standard deviation of both coefficients.
const PRIOR_SD: f64 = 5.0;

/// The fitted precision model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Precision {
    /// `[a, b]` of `logit P(real) = a + b (score − 0.5)`.
    pub coefficients: [f64; 2],
    /// Their covariance.
    pub covariance: [[f64; 2]; 2],
    /// Detections it was fitted on.
    pub detections: usize,
    /// Of them matched to a reference item (real).
    pub real: usize,
}

impl Precision {
    /// The pooled share of real detections (for detections without a score).
    pub fn share(&self) -> f64 {
        self.real as f64 / self.detections.max(1) as f64
    }

    /// P(real) for a score under coefficients `c`; without a score, the pooled share.
    pub fn probability(&self, c: &[f64; 2], score: Option<f64>) -> f64 {
        match score {
            Some(s) if s.is_finite() => expit(c[0] + c[1] * (s - 0.5)),
            _ => self.share(),
        }
    }

    /// `n` seeded draws of the coefficients from `N(ĉ, Σ)`.
    pub fn draws(&self, n: usize, seed: u64) -> Vec<[f64; 2]> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cov = Matrix2::new(
            self.covariance[0][0],
            self.covariance[0][1],
            self.covariance[1][0],
            self.covariance[1][1],
        );
        let l = cov.cholesky().map(|c| c.l()).unwrap_or_else(Matrix2::zeros);
        (0..n)
            .map(|_| {
                let z = Vector2::new(
                    StandardNormal.sample(&mut rng),
                    StandardNormal.sample(&mut rng),
                );
                let d = l * z;
                [self.coefficients[0] + d[0], self.coefficients[1] + d[1]]
            })
            .collect()
    }
}

/// Whether a step from `current` to `next` fails to raise the objective (NaN fails).
fn falls(next: f64, current: f64) -> bool {
    !matches!(
        next.partial_cmp(&current),
        Some(std::cmp::Ordering::Greater | std::cmp::Ordering::Equal)
    )
}

/// Fits the precision model to `(score, real)` of every used detection of the QA sites.
/// `None` when every detection was real (no false positive to model).
///
/// # Errors
/// [`FieldError::NoRealDetection`] when none was real.
pub fn fit_precision(obs: &[(Option<f64>, bool)]) -> Result<Option<Precision>, FieldError> {
    let real = obs.iter().filter(|o| o.1).count();
    if real == obs.len() {
        return Ok(None);
    }
    if real == 0 {
        return Err(FieldError::NoRealDetection { n: obs.len() });
    }
    // Detections without a score inform only the pooled share.
    let scored: Vec<(f64, f64)> = obs
        .iter()
        .filter_map(|(s, r)| {
            s.filter(|v| v.is_finite())
                .map(|s| (s - 0.5, *r as u8 as f64))
        })
        .collect();
    let prior = 1.0 / (PRIOR_SD * PRIOR_SD);
    let mut c = Vector2::new((real as f64 / (obs.len() - real) as f64).ln(), 0.0);
    let info = |c: &Vector2<f64>| {
        let mut h = Matrix2::new(prior, 0.0, 0.0, prior);
        for &(x, _) in &scored {
            let p = expit(c[0] + c[1] * x);
            let w = p * (1.0 - p);
            h += Matrix2::new(w, w * x, w * x, w * x * x);
        }
        h
    };
    // Damped Newton on the penalised log-likelihood: a full step overshoots far past the
    // maximum when the scores all but separate the real from the false detections.
    let objective = |c: &Vector2<f64>| {
        let mut v = -0.5 * prior * c.norm_squared();
        for &(x, y) in &scored {
            let eta = c[0] + c[1] * x;
            let softplus = if eta > 0.0 {
                eta + (-eta).exp().ln_1p()
            } else {
                eta.exp().ln_1p()
            };
            v += y * eta - softplus;
        }
        v
    };
    let mut current = objective(&c);
    for _ in 0..200 {
        let mut g = -c * prior;
        for &(x, y) in &scored {
            let r = y - expit(c[0] + c[1] * x);
            g += Vector2::new(r, r * x);
        }
        let mut step = info(&c)
            .cholesky()
            .map(|ch| ch.solve(&g))
            .unwrap_or(g * 0.1);
        let mut next = objective(&(c + step));
        while falls(next, current) && step.norm() > 1e-12 {
            step *= 0.5;
            next = objective(&(c + step));
        }
        if falls(next, current) {
            break;
        }
        c += step;
        current = next;
        if step.norm() < 1e-10 {
            break;
        }
    }
    let cov = info(&c).try_inverse().unwrap_or_else(Matrix2::zeros);
    Ok(Some(Precision {
        coefficients: [c[0], c[1]],
        covariance: [[cov[(0, 0)], cov[(0, 1)]], [cov[(1, 0)], cov[(1, 1)]]],
        detections: obs.len(),
        real,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn recovers_a_known_precision_curve() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let (a, b) = (1.0, 6.0);
        let obs: Vec<(Option<f64>, bool)> = (0..3000)
            .map(|_| {
                let s: f64 = rng.random_range(0.2..0.95);
                (Some(s), rng.random::<f64>() < expit(a + b * (s - 0.5)))
            })
            .collect();
        let p = fit_precision(&obs).unwrap().unwrap();
        let se = |i: usize| p.covariance[i][i].sqrt();
        assert!((p.coefficients[0] - a).abs() < 3.0 * se(0), "{:?}", p);
        assert!((p.coefficients[1] - b).abs() < 3.0 * se(1), "{:?}", p);
        assert!((p.probability(&p.coefficients, None) - p.share()).abs() < 1e-12);
        let d = p.draws(4000, 1);
        let mean_b = d.iter().map(|c| c[1]).sum::<f64>() / 4000.0;
        assert!((mean_b - p.coefficients[1]).abs() < 0.1 * se(1) + 0.05);
    }

    #[test]
    fn separated_scores_stay_finite_and_all_real_needs_no_model() {
        let obs: Vec<(Option<f64>, bool)> = (0..100)
            .map(|i| (Some(i as f64 / 100.0), i >= 30))
            .collect();
        let p = fit_precision(&obs).unwrap().unwrap();
        assert!(
            p.coefficients
                .iter()
                .all(|c| c.is_finite() && c.abs() < 60.0),
            "{p:?}"
        );
        assert!(p.probability(&p.coefficients, Some(0.9)) > 0.95);
        assert!(p.probability(&p.coefficients, Some(0.1)) < 0.05);
        assert_eq!(fit_precision(&[(Some(0.5), true); 10]).unwrap(), None);
        // Many detections separated by a narrow gap in score, as a detector's QA sites
        // give: the fit is the penalised maximum, not a runaway Newton step.
        let obs: Vec<(Option<f64>, bool)> = (0..640)
            .map(|i| {
                if i < 40 {
                    (Some(0.25 + 0.2 * i as f64 / 40.0), false)
                } else {
                    (Some(0.47 + 0.5 * (i - 40) as f64 / 600.0), true)
                }
            })
            .collect();
        let p = fit_precision(&obs).unwrap().unwrap();
        let penalised = |a: f64, b: f64| {
            let mut v = -0.5 * (a * a + b * b) / (PRIOR_SD * PRIOR_SD);
            for &(s, r) in &obs {
                let q = expit(a + b * (s.unwrap() - 0.5));
                v += if r { q.ln() } else { (1.0 - q).ln() };
            }
            v
        };
        let [a, b] = p.coefficients;
        assert!(a.abs() < 60.0 && b.abs() < 200.0, "{p:?}");
        for (da, db) in [(0.05, 0.0), (-0.05, 0.0), (0.0, 0.5), (0.0, -0.5)] {
            assert!(
                penalised(a + da, b + db) < penalised(a, b),
                "{p:?} not a maximum"
            );
        }
        assert!(fit_precision(&[(Some(0.5), false); 10]).is_err());
    }
}
