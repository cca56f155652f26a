//! What the field data say about a new site: the between-site spread τ on a grid, each
//! grid point weighted by its profile marginal likelihood, a half-normal prior and the
//! Laplace volume of θ there; and seeded draws of (θ, u) for a new site from it.
//!
//! A new site's effect `u` is unknown: with few sites, τ itself is uncertain and the
//! grid carries that into every interval (with one site the prior alone speaks). Draws
//! are `τ` from the grid (spread uniformly within its step), `θ ~ N(θ̂(τ), I(τ)⁻¹)` and
//! `u ~ N(0, τ²)`.

use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::fit::fit_theta;
use super::likelihood::Data;
use super::{FieldError, Form};

/// Scale of the half-normal prior on τ (logit scale): an odds ratio of e between sites
/// one prior standard deviation apart is plausible, five is not.
pub const TAU_PRIOR_SCALE: f64 = 1.0;

/// Grid points over τ.
const GRID: usize = 41;

/// Grid points fitted one after another, each started from the one before.
const WARM_RUN: usize = 7;

/// The τ of the grid over `[0, tau_max]`.
pub fn grid(tau_max: f64) -> impl Iterator<Item = f64> {
    let step = tau_max / (GRID - 1) as f64;
    (0..GRID).map(move |g| g as f64 * step)
}

/// θ fitted at one grid τ: what a grid point's weight is computed from.
#[derive(Debug, Clone, PartialEq)]
pub struct GridFit {
    /// θ̂(τ).
    pub theta: Vec<f64>,
    /// τ.
    pub tau: f64,
    /// The penalised log-likelihood there.
    pub objective: f64,
    /// θ's information there.
    pub information: DMatrix<f64>,
}

/// One grid point of the τ posterior.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TauPoint {
    /// τ.
    pub tau: f64,
    /// Posterior probability of the grid cell around it.
    pub weight: f64,
    /// θ̂ at this τ.
    pub coefficients: Vec<f64>,
    /// `I(τ)⁻¹`, θ's covariance at this τ, row-major.
    pub covariance: Vec<f64>,
}

/// The posterior over τ (and θ given τ).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TauPosterior {
    /// Grid step.
    pub step: f64,
    /// Grid points, τ ascending.
    pub points: Vec<TauPoint>,
}

impl TauPosterior {
    /// The grid posterior of `form` on `data` over `τ ∈ [0, tau_max]`.
    ///
    /// # Errors
    /// As [`fit_theta`]; [`FieldError::Singular`] when θ's information is not
    /// invertible at some τ (a parameter the data do not determine).
    pub fn new(form: Form, data: &Data, tau_max: f64) -> Result<TauPosterior, FieldError> {
        TauPosterior::new_from(form, data, tau_max, &form.start(data.n_classes))
    }

    /// As [`TauPosterior::new`], each grid point's fit started from `start` (a fit of
    /// the same data, such as the maximum-likelihood one); the grid points are fitted in
    /// parallel.
    ///
    /// # Errors
    /// As [`TauPosterior::new`].
    pub fn new_from(
        form: Form,
        data: &Data,
        tau_max: f64,
        start: &[f64],
    ) -> Result<TauPosterior, FieldError> {
        let step = tau_max / (GRID - 1) as f64;
        let taus: Vec<f64> = grid(tau_max).collect();
        // Runs of neighbouring τ, each fit started from its neighbour's; the runs in
        // parallel. Their length is fixed, so that the fits do not depend on how many
        // cores there are.
        let runs = taus
            .par_chunks(WARM_RUN)
            .map(|chunk| {
                let mut warm = start.to_vec();
                chunk
                    .iter()
                    .map(|&tau| {
                        let f = fit_theta(form, data, tau, &warm)?;
                        warm.clone_from(&f.theta);
                        Ok(GridFit {
                            information: f.information_matrix(),
                            theta: f.theta,
                            tau,
                            objective: f.log_likelihood,
                        })
                    })
                    .collect::<Result<Vec<_>, FieldError>>()
            })
            .collect::<Result<Vec<_>, FieldError>>()?;
        TauPosterior::from_fits(form, step, runs.into_iter().flatten().collect())
    }

    /// The posterior from the fits of θ at each grid τ (ascending, `step` apart).
    ///
    /// # Errors
    /// [`FieldError::Singular`] when θ's information is not invertible at some τ;
    /// [`FieldError::NothingFits`] when there are no fits.
    pub fn from_fits(
        form: Form,
        step: f64,
        fits: Vec<GridFit>,
    ) -> Result<TauPosterior, FieldError> {
        if fits.is_empty() {
            return Err(FieldError::NothingFits);
        }
        let mut log_posts = Vec::with_capacity(fits.len());
        for f in &fits {
            let logdet = match f.information.clone().cholesky() {
                Some(c) => 2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>(),
                None if f.theta.is_empty() => 0.0,
                None => return Err(FieldError::Singular { form: form.name() }),
            };
            log_posts.push(f.objective - 0.5 * logdet - 0.5 * (f.tau / TAU_PRIOR_SCALE).powi(2));
        }
        let top = log_posts.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let total: f64 = log_posts.iter().map(|lp| (lp - top).exp()).sum();
        let points = fits
            .into_iter()
            .zip(log_posts)
            .map(|(f, lp)| {
                let k = f.theta.len();
                let cov = f
                    .information
                    .try_inverse()
                    .unwrap_or_else(|| DMatrix::zeros(k, k));
                TauPoint {
                    tau: f.tau,
                    weight: (lp - top).exp() / total,
                    coefficients: f.theta,
                    covariance: cov.transpose().as_slice().to_vec(),
                }
            })
            .collect();
        Ok(TauPosterior { step, points })
    }

    /// The grid point of highest weight.
    pub fn mode(&self) -> &TauPoint {
        self.points
            .iter()
            .max_by(|a, b| a.weight.total_cmp(&b.weight))
            .expect("a grid has points")
    }

    /// The posterior mean and 2.5 / 97.5 % points of τ.
    pub fn tau_summary(&self) -> (f64, f64, f64) {
        let mean = self.points.iter().map(|p| p.weight * p.tau).sum();
        let quantile = |q: f64| {
            let mut acc = 0.0;
            for p in &self.points {
                acc += p.weight;
                if acc >= q {
                    return p.tau;
                }
            }
            self.points.last().map_or(0.0, |p| p.tau)
        };
        (mean, quantile(0.025), quantile(0.975))
    }

    /// `n` seeded draws of (θ, u) for a new site.
    pub fn draws(&self, n: usize, seed: u64) -> Vec<Draw> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let chol: Vec<Option<DMatrix<f64>>> = self
            .points
            .iter()
            .map(|p| {
                let k = p.coefficients.len();
                DMatrix::from_row_slice(k, k, &p.covariance)
                    .cholesky()
                    .map(|c| c.l())
            })
            .collect();
        let cumulative: Vec<f64> = self
            .points
            .iter()
            .scan(0.0, |acc, p| {
                *acc += p.weight;
                Some(*acc)
            })
            .collect();
        (0..n)
            .map(|_| {
                let r: f64 = rng.random::<f64>() * cumulative.last().copied().unwrap_or(1.0);
                let g = cumulative
                    .partition_point(|&c| c < r)
                    .min(self.points.len() - 1);
                let p = &self.points[g];
                let jitter: f64 = rng.random_range(-0.5..0.5);
                let tau = (p.tau + jitter * self.step).max(0.0);
                let k = p.coefficients.len();
                let z = DVector::from_fn(k, |_, _| rng.sample::<f64, _>(StandardNormal));
                let theta = match &chol[g] {
                    Some(l) => (DVector::from_column_slice(&p.coefficients) + l * z)
                        .as_slice()
                        .to_vec(),
                    None => p.coefficients.clone(),
                };
                let u = tau * rng.sample::<f64, _>(StandardNormal);
                Draw { theta, u }
            })
            .collect()
    }
}

/// One draw of the calibration for a new site.
#[derive(Debug, Clone, PartialEq)]
pub struct Draw {
    /// Coefficients.
    pub theta: Vec<f64>,
    /// The site's effect on the logit scale.
    pub u: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Unit;

    fn data(sites: usize, spread: f64) -> Data {
        let mut units = Vec::new();
        for s in 0..sites {
            // Sites alternate above and below the map by `spread` on the logit scale.
            let shift = if s % 2 == 0 { spread } else { -spread };
            for i in 0..100 {
                let pred = 0.1 + 0.8 * (i as f64 / 99.0);
                let p = crate::field::form::expit(crate::field::form::logit(pred) + shift);
                // Deterministic outcomes at the right rate: found for the first p share.
                let found = ((i * 37 + s * 11) % 100) as f64 / 100.0 < p;
                units.push(Unit {
                    site: s,
                    class: 0,
                    predicted: pred,
                    log_hv_ratio: 0.0,
                    found: found as u8 as f64,
                    present: 1.0,
                });
            }
        }
        Data::new(units, 1)
    }

    #[test]
    fn spread_between_sites_shows_in_the_posterior() {
        let alike = TauPosterior::new(Form::Logistic, &data(10, 0.0), 3.0).unwrap();
        let apart = TauPosterior::new(Form::Logistic, &data(10, 1.0), 3.0).unwrap();
        let (m0, _, hi0) = alike.tau_summary();
        let (m1, lo1, _) = apart.tau_summary();
        assert!(m1 > m0 + 0.4, "{m0} {m1}");
        assert!(lo1 > 0.3 && hi0 < 0.8, "{lo1} {hi0}");
        let total: f64 = apart.points.iter().map(|p| p.weight).sum();
        assert!((total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn one_site_leaves_tau_to_the_prior_and_draws_are_seeded() {
        let post = TauPosterior::new(Form::Logistic, &data(1, 0.0), 3.0).unwrap();
        let (mean, _, hi) = post.tau_summary();
        // A half-normal(1) has mean 0.80 and 97.5 % point 2.24.
        assert!(mean > 0.5 && hi > 1.5, "{mean} {hi}");
        let a = post.draws(500, 7);
        assert_eq!(a, post.draws(500, 7));
        assert_ne!(a, post.draws(500, 8));
        let sd = (a.iter().map(|d| d.u * d.u).sum::<f64>() / a.len() as f64).sqrt();
        assert!(sd > 0.5, "{sd}");
    }
}
