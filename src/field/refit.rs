//! Leaving one site out without refitting from scratch.
//!
//! Cross-validation by site ([`super::select`]) and the held-out check
//! ([`super::validate`]) need, for every site s, the fit of the other sites' data. A
//! refit from scratch costs a fit per site, each over all the data: the work grows with
//! the square of the number of sites. But the penalised log-likelihood is a sum over
//! sites plus the prior, `F(θ) = Σ_t ℓ_t(θ) + log π(θ)`, and leaving out one site of
//! many moves the maximum a little. So, at one τ:
//!
//! 1. the fit of all the data, θ̂, and each site's value `ℓ_s`, gradient `g_s` and
//!    Hessian `H_s` there ([`SiteTerms`]: one pass over the data per finite-difference
//!    step, for all sites at once);
//! 2. for site s, one Newton step for `F − ℓ_s` from θ̂ ([`Anchor::without`]):
//!    `θ₁ = θ̂ + (I + H_s)⁻¹ (r − g_s)`, with `I = −∇²F` and `r = ∇F(θ̂)` (zero up to the
//!    fit's tolerance); the objective there by the same quadratic;
//! 3. a check against the exact objective ([`polish`]): the exact gradient of `F − ℓ_s`
//!    at θ₁ (one pass over the data), further steps with the same curvature while its
//!    Newton decrement is not negligible; where that does not settle, the caller refits
//!    exactly.
//!
//! This is the one-step (influence-function) approximation of leave-one-out familiar from
//! generalized linear models; step 3 makes θ exact to a stated tolerance at the τ where
//! it is applied. Where τ varies too ([`super::select`], [`super::validate`]), the
//! callers say which τ are polished.

use nalgebra::{DMatrix, DVector};

use super::fit::{log_prior, prior_precision};
use super::likelihood::{Data, Likelihood};
use super::posterior::GridFit;
use super::Form;

/// How the fits without one site are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Refits {
    /// From the fit of all the data by one Newton step per site, checked against the
    /// exact objective and refitted from scratch where the check fails: the work grows
    /// with the number of sites, not its square.
    #[default]
    OneStep,
    /// Every fold fitted from scratch.
    Exact,
}

/// A refit is accepted when the Newton decrement `gᵀ I⁻¹ g` of the left-out objective
/// is below this: the objective is within half of it of its maximum at that τ, and θ
/// within `√TOLERANCE` standard errors of the exact fit.
pub const TOLERANCE: f64 = 1e-6;

/// Newton steps [`polish`] takes before it gives up.
const POLISH_STEPS: usize = 8;

/// Every site's share of the marginal log-likelihood at one (θ, τ).
#[derive(Debug, Clone, PartialEq)]
pub struct SiteTerms {
    /// Parameters.
    pub k: usize,
    /// `ℓ_s`, one per site of [`Data::sites`].
    pub values: Vec<f64>,
    /// `∂ℓ_s/∂θ`, `k` per site.
    pub grads: Vec<f64>,
    /// `∂²ℓ_s/∂θ²`, `k × k` per site (row-major), by central differences of the
    /// gradients, symmetrised.
    pub hessians: Vec<f64>,
}

impl SiteTerms {
    /// The terms of `form` on `data` at `(theta, tau)`: `2k + 1` passes over the data.
    pub fn at(form: Form, data: &Data, theta: &[f64], tau: f64) -> SiteTerms {
        let lik = Likelihood::new(form, data);
        let k = theta.len();
        let sites = data.sites.len();
        let (mut values, mut grads) = (Vec::new(), Vec::new());
        lik.per_site(theta, tau, &mut values, &mut grads);
        let mut hessians = vec![0.0; sites * k * k];
        let (mut vp, mut gp, mut vm, mut gm) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for j in 0..k {
            let step = 1e-5 * (1.0 + theta[j].abs());
            let mut up = theta.to_vec();
            up[j] += step;
            let mut dn = theta.to_vec();
            dn[j] -= step;
            lik.per_site(&up, tau, &mut vp, &mut gp);
            lik.per_site(&dn, tau, &mut vm, &mut gm);
            for s in 0..sites {
                for i in 0..k {
                    hessians[s * k * k + i * k + j] =
                        (gp[s * k + i] - gm[s * k + i]) / (2.0 * step);
                }
            }
        }
        for h in hessians.chunks_mut((k * k).max(1)) {
            for i in 0..k {
                for j in 0..i {
                    let m = 0.5 * (h[i * k + j] + h[j * k + i]);
                    h[i * k + j] = m;
                    h[j * k + i] = m;
                }
            }
        }
        SiteTerms {
            k,
            values,
            grads,
            hessians,
        }
    }

    /// Site `s`'s gradient.
    pub fn grad(&self, s: usize) -> DVector<f64> {
        DVector::from_column_slice(&self.grads[s * self.k..(s + 1) * self.k])
    }

    /// Site `s`'s Hessian.
    pub fn hessian(&self, s: usize) -> DMatrix<f64> {
        let kk = self.k * self.k;
        DMatrix::from_row_slice(self.k, self.k, &self.hessians[s * kk..(s + 1) * kk])
    }
}

/// The fit of all the data at one τ and what each site contributes there: where the
/// fits without one site start.
#[derive(Debug, Clone)]
pub struct Anchor {
    /// The form.
    pub form: Form,
    /// The between-site spread held fixed.
    pub tau: f64,
    /// θ̂, the penalised fit of all the data at `tau`.
    pub theta: Vec<f64>,
    /// `F(θ̂)`: the marginal log-likelihood plus the log prior.
    pub objective: f64,
    /// `∇F(θ̂)` (zero up to the fit's tolerance).
    pub gradient: DVector<f64>,
    /// `−∇²F(θ̂)`, prior included.
    pub information: DMatrix<f64>,
    /// Each site's terms at θ̂.
    pub terms: SiteTerms,
}

impl Anchor {
    /// The anchor at θ̂, the fit of all the data at `tau`.
    pub fn new(form: Form, data: &Data, theta: &[f64], tau: f64) -> Anchor {
        let terms = SiteTerms::at(form, data, theta, tau);
        let k = terms.k;
        let mut gradient = vec![0.0; k];
        let prior = log_prior(form, data.n_classes, theta, Some(&mut gradient));
        let mut information = DMatrix::zeros(k, k);
        for s in 0..data.sites.len() {
            information -= terms.hessian(s);
            for (g, v) in gradient.iter_mut().zip(&terms.grads[s * k..(s + 1) * k]) {
                *g += v;
            }
        }
        for j in 0..k {
            information[(j, j)] += prior_precision(form, j);
        }
        Anchor {
            form,
            tau,
            theta: theta.to_vec(),
            objective: terms.values.iter().sum::<f64>() + prior,
            gradient: DVector::from_vec(gradient),
            information,
            terms,
        }
    }

    /// The fit without site `s` by one Newton step from θ̂, its objective the step's
    /// quadratic prediction and its information the left-out one at θ̂; `None` when that
    /// information is not positive definite (a parameter only site s determines).
    pub fn without(&self, s: usize) -> Option<GridFit> {
        let info = &self.information + self.terms.hessian(s);
        let g = &self.gradient - self.terms.grad(s);
        let chol = info.clone().cholesky()?;
        let d = chol.solve(&g);
        let theta: Vec<f64> = self
            .theta
            .iter()
            .zip(d.iter())
            .map(|(t, x)| t + x)
            .collect();
        Some(GridFit {
            theta,
            tau: self.tau,
            objective: self.objective - self.terms.values[s] + 0.5 * g.dot(&d),
            information: info,
        })
    }
}

/// Checks a fit without site `s` against the exact left-out objective at its τ, and
/// improves it by Newton steps with its curvature (`start.information`) until the exact
/// Newton decrement is below [`TOLERANCE`]; `start.objective` is not read. Returns the
/// settled fit, carrying the exact left-out objective at its θ, and site s's own log
/// marginal likelihood there (its held-out score). `None` when it does not settle in a
/// few steps or the objective falls: the caller then fits without the site from scratch.
pub fn polish(form: Form, data: &Data, s: usize, start: GridFit) -> Option<(GridFit, f64)> {
    let lik = Likelihood::new(form, data);
    let k = start.theta.len();
    let chol = start.information.clone().cholesky()?;
    let (mut values, mut grads) = (Vec::new(), Vec::new());
    let mut theta = start.theta;
    let mut last = f64::NEG_INFINITY;
    for _ in 0..POLISH_STEPS {
        lik.per_site(&theta, start.tau, &mut values, &mut grads);
        let mut g = vec![0.0; k];
        let mut objective = log_prior(form, data.n_classes, &theta, Some(&mut g));
        for (t, v) in values.iter().enumerate().filter(|&(t, _)| t != s) {
            objective += v;
            for (gi, x) in g.iter_mut().zip(&grads[t * k..(t + 1) * k]) {
                *gi += x;
            }
        }
        if !objective.is_finite() || objective < last - 1e-9 * objective.abs().max(1.0) {
            return None;
        }
        last = objective;
        let g = DVector::from_vec(g);
        let step = chol.solve(&g);
        if g.dot(&step) < TOLERANCE {
            let held_out = values[s];
            let fit = GridFit {
                theta,
                tau: start.tau,
                objective,
                information: start.information,
            };
            return Some((fit, held_out));
        }
        for (t, x) in theta.iter_mut().zip(step.iter()) {
            *t += x;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::fit::fit_theta;
    use crate::field::form::{expit, logit};
    use crate::field::Unit;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    fn data(sites: usize, per_site: usize, seed: u64) -> Data {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut units = Vec::new();
        for s in 0..sites {
            let u = 0.6 * normal.sample(&mut rng);
            for _ in 0..per_site {
                let pred: f64 = rng.random_range(0.05..0.99);
                let hv: f64 = rng.random_range(0.0..1.5);
                let p = expit(-0.3 + 0.8 * logit(pred) - 0.7 * hv + u);
                units.push(Unit {
                    site: s,
                    class: rng.random_range(0..2),
                    predicted: pred,
                    log_hv_ratio: hv,
                    found: (rng.random::<f64>() < p) as u8 as f64,
                    present: 1.0,
                });
            }
        }
        Data::new(units, 2)
    }

    #[test]
    fn site_terms_sum_to_the_likelihood_and_its_derivatives() {
        let d = data(5, 30, 1);
        let form = Form::LogisticClassHv;
        let theta = [0.9, -0.5, 0.2, -0.1];
        let t = SiteTerms::at(form, &d, &theta, 0.4);
        let lik = Likelihood::new(form, &d);
        let mut g = vec![0.0; 4];
        let v = lik.value(&theta, 0.4, Some(&mut g));
        assert!((t.values.iter().sum::<f64>() - v).abs() < 1e-9);
        for (j, gj) in g.iter().enumerate() {
            let sum: f64 = (0..5).map(|s| t.grads[s * 4 + j]).sum();
            assert!((sum - gj).abs() < 1e-9, "{sum} {gj}");
        }
        // Each site's Hessian against second differences of its own value.
        let one = d.split(2).1;
        let lik1 = Likelihood::new(form, &one);
        let h = t.hessian(2);
        let e = 1e-4;
        for i in 0..4 {
            for j in 0..4 {
                let at = |di: f64, dj: f64| {
                    let mut x = theta;
                    x[i] += di;
                    x[j] += dj;
                    lik1.value(&x, 0.4, None)
                };
                let fd = (at(e, e) - at(e, -e) - at(-e, e) + at(-e, -e)) / (4.0 * e * e);
                assert!(
                    (fd - h[(i, j)]).abs() < 1e-3 * (1.0 + fd.abs()),
                    "H[{i},{j}] {fd} vs {}",
                    h[(i, j)]
                );
            }
        }
    }

    #[test]
    fn a_polished_refit_is_the_exact_fit_without_the_site() {
        let d = data(12, 40, 2);
        let form = Form::LogisticHv;
        let tau = 0.5;
        let full = fit_theta(form, &d, tau, &form.start(2)).unwrap();
        let anchor = Anchor::new(form, &d, &full.theta, tau);
        assert!(anchor.gradient.norm() < 1e-3, "{}", anchor.gradient);
        for s in [0, 5, 11] {
            let one = anchor.without(s).unwrap();
            let (polished, held_out) = polish(form, &d, s, one.clone()).unwrap();
            let (train, _) = d.split(s);
            let exact = fit_theta(form, &train, tau, &form.start(2)).unwrap();
            let cov = exact.information_matrix().try_inverse().unwrap();
            for j in 0..3 {
                let se = cov[(j, j)].sqrt();
                assert!(
                    (polished.theta[j] - exact.theta[j]).abs() < 0.01 * se,
                    "site {s} θ{j}: {} vs {} (se {se})",
                    polished.theta[j],
                    exact.theta[j]
                );
                // The one step alone is already close.
                assert!((one.theta[j] - exact.theta[j]).abs() < 0.2 * se);
            }
            assert!(
                (polished.objective - exact.log_likelihood).abs() < 1e-5,
                "{} vs {}",
                polished.objective,
                exact.log_likelihood
            );
            assert!((one.objective - exact.log_likelihood).abs() < 0.05);
            let alone = Likelihood::new(form, &d.split(s).1).value(&polished.theta, tau, None);
            assert!((held_out - alone).abs() < 1e-9, "{held_out} vs {alone}");
        }
    }
}
