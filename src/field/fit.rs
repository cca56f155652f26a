//! Fits of a calibration form: θ at a given between-site spread τ by damped Newton
//! steps on the marginal likelihood with a weak normal prior ([`Form::prior_sd`]; the
//! Hessian from finite differences of the exact gradient), and τ by a golden-section
//! search on the profile.

use nalgebra::{DMatrix, DVector};

use super::likelihood::{Data, Likelihood, TAU_MIN};
use super::{FieldError, Form};

/// |θ| beyond this on the logit scale means the likelihood has no finite maximum
/// (outcomes separated by the covariates).
const DIVERGED: f64 = 40.0;

/// A fit of θ at one τ.
#[derive(Debug, Clone, PartialEq)]
pub struct ThetaFit {
    /// The estimate (the posterior mode under the weak prior of [`Form::prior_sd`]).
    pub theta: Vec<f64>,
    /// The between-site spread it was fitted at.
    pub tau: f64,
    /// Marginal log-likelihood there, plus the log prior density of θ.
    pub log_likelihood: f64,
    /// The observed information `−∂²ℓ/∂θ²` there, prior included (k × k, row-major).
    pub information: Vec<f64>,
}

impl ThetaFit {
    /// The information as a matrix.
    pub fn information_matrix(&self) -> DMatrix<f64> {
        let k = self.theta.len();
        DMatrix::from_row_slice(k, k, &self.information)
    }
}

/// The penalised log-likelihood: the marginal log-likelihood plus the weak normal prior
/// on θ ([`Form::prior_sd`]), with its gradient when asked.
struct Objective<'a> {
    lik: Likelihood<'a>,
    form: Form,
    n_classes: usize,
}

impl Objective<'_> {
    fn value(&self, theta: &[f64], tau: f64, grad: Option<&mut [f64]>) -> f64 {
        let has_grad = grad.is_some();
        let mut g = vec![0.0; theta.len()];
        let mut v = self.lik.value(theta, tau, has_grad.then_some(&mut g[..]));
        v += log_prior(self.form, self.n_classes, theta, Some(&mut g));
        if let Some(out) = grad {
            out.copy_from_slice(&g);
        }
        v
    }
}

/// The weak normal prior of [`Form::prior_sd`] around [`Form::start`]: its log density
/// (up to a constant) at θ, and its gradient added into `grad` when given.
pub fn log_prior(form: Form, n_classes: usize, theta: &[f64], grad: Option<&mut [f64]>) -> f64 {
    let centre = form.start(n_classes);
    let mut v = 0.0;
    let mut g = grad;
    for (j, (t, c)) in theta.iter().zip(&centre).enumerate() {
        let prec = prior_precision(form, j);
        v -= 0.5 * prec * (t - c) * (t - c);
        if let Some(g) = g.as_deref_mut() {
            g[j] -= prec * (t - c);
        }
    }
    v
}

/// `1 / prior_sd(j)²`: the prior's share of the information on parameter `j`.
pub fn prior_precision(form: Form, j: usize) -> f64 {
    1.0 / form.prior_sd(j).powi(2)
}

/// The observed information at θ by central differences of the analytic gradient.
fn information(lik: &Objective, theta: &[f64], tau: f64) -> DMatrix<f64> {
    let k = theta.len();
    let mut h = DMatrix::zeros(k, k);
    let mut gp = vec![0.0; k];
    let mut gm = vec![0.0; k];
    for j in 0..k {
        let step = 1e-5 * (1.0 + theta[j].abs());
        let mut up = theta.to_vec();
        up[j] += step;
        let mut dn = theta.to_vec();
        dn[j] -= step;
        lik.value(&up, tau, Some(&mut gp));
        lik.value(&dn, tau, Some(&mut gm));
        for i in 0..k {
            h[(i, j)] = -(gp[i] - gm[i]) / (2.0 * step);
        }
    }
    (&h + h.transpose()) * 0.5
}

/// Maximises the marginal log-likelihood over θ at a fixed τ, from `start`.
///
/// # Errors
/// [`FieldError::Separated`] when θ runs off to infinity (the outcomes are separated by
/// the covariates), [`FieldError::NoConvergence`] when no step improves and the gradient
/// is not small.
pub fn fit_theta(form: Form, data: &Data, tau: f64, start: &[f64]) -> Result<ThetaFit, FieldError> {
    let lik = Objective {
        lik: Likelihood::new(form, data),
        form,
        n_classes: data.n_classes,
    };
    let k = lik.lik.n_params();
    let mut theta = start.to_vec();
    let mut grad = vec![0.0; k];
    let mut ll = lik.value(&theta, tau, Some(&mut grad));
    let scale = data.items().max(1.0);
    for _ in 0..200 {
        if k == 0 {
            break;
        }
        let info = information(&lik, &theta, tau);
        let g = DVector::from_column_slice(&grad);
        // Levenberg–Marquardt damping: solve (I + λ·diag) δ = g, λ raised until the
        // step improves the likelihood.
        let mut lambda = 0.0;
        let mut improved = false;
        for _ in 0..40 {
            let mut a = info.clone();
            for i in 0..k {
                a[(i, i)] += lambda * (1.0 + info[(i, i)].abs());
            }
            let step = match a.clone().cholesky() {
                Some(c) => c.solve(&g),
                None => {
                    lambda = if lambda == 0.0 { 1e-4 } else { lambda * 10.0 };
                    continue;
                }
            };
            let cand: Vec<f64> = theta.iter().zip(step.iter()).map(|(t, s)| t + s).collect();
            let mut cg = vec![0.0; k];
            let cll = lik.value(&cand, tau, Some(&mut cg));
            if cll.is_finite() && cll >= ll - 1e-12 * scale {
                let gain = cll - ll;
                theta = cand;
                grad = cg;
                ll = cll;
                improved = true;
                if gain.abs() < 1e-10 * scale {
                    lambda = -1.0; // converged
                }
                break;
            }
            lambda = if lambda == 0.0 { 1e-4 } else { lambda * 10.0 };
        }
        if theta.iter().any(|t| t.abs() > DIVERGED) {
            return Err(FieldError::Separated { form: form.name() });
        }
        let gnorm = grad.iter().map(|g| g * g).sum::<f64>().sqrt();
        if lambda < 0.0 || gnorm < 1e-7 * scale {
            break;
        }
        if !improved {
            if gnorm < 1e-3 * scale {
                break;
            }
            return Err(FieldError::NoConvergence { form: form.name() });
        }
    }
    let info = information(&lik, &theta, tau);
    Ok(ThetaFit {
        theta,
        tau,
        log_likelihood: ll,
        information: info.transpose().as_slice().to_vec(),
    })
}

/// The maximum-likelihood fit over θ and τ: τ by golden-section search on the profile
/// likelihood over `[0, tau_max]` (and τ = 0 itself), θ at each τ by [`fit_theta`].
///
/// # Errors
/// As [`fit_theta`].
pub fn fit_ml(form: Form, data: &Data, tau_max: f64) -> Result<ThetaFit, FieldError> {
    let start = form.start(data.n_classes);
    let at_zero = fit_theta(form, data, 0.0, &start)?;
    if data.sites.len() < 2 {
        // One site: τ is not identified (its effect is the intercept's).
        return Ok(at_zero);
    }
    let mut warm = at_zero.theta.clone();
    let mut profile = |tau: f64| -> Result<ThetaFit, FieldError> {
        let f = fit_theta(form, data, tau, &warm)?;
        warm = f.theta.clone();
        Ok(f)
    };
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (TAU_MIN, tau_max);
    let mut x1 = hi - phi * (hi - lo);
    let mut x2 = lo + phi * (hi - lo);
    let mut f1 = profile(x1)?;
    let mut f2 = profile(x2)?;
    for _ in 0..30 {
        if hi - lo < 1e-3 {
            break;
        }
        if f1.log_likelihood >= f2.log_likelihood {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - phi * (hi - lo);
            f1 = profile(x1)?;
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + phi * (hi - lo);
            f2 = profile(x2)?;
        }
    }
    let best = if f1.log_likelihood >= f2.log_likelihood {
        f1
    } else {
        f2
    };
    Ok(if at_zero.log_likelihood >= best.log_likelihood {
        at_zero
    } else {
        best
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::form::{expit, logit};
    use crate::field::Unit;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// Items from a known logistic calibration with a normal site effect.
    fn simulate(sites: usize, per_site: usize, alpha: f64, beta: f64, tau: f64, seed: u64) -> Data {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut units = Vec::new();
        for s in 0..sites {
            let u = tau * normal.sample(&mut rng);
            for _ in 0..per_site {
                let pred: f64 = rng.random_range(0.05..0.99);
                let p = expit(alpha + beta * logit(pred) + u);
                units.push(Unit {
                    site: s,
                    class: 0,
                    predicted: pred,
                    log_hv_ratio: 0.0,
                    found: (rng.random::<f64>() < p) as u8 as f64,
                    present: 1.0,
                });
            }
        }
        Data::new(units, 1)
    }

    #[test]
    fn recovers_known_parameters() {
        let data = simulate(30, 200, -0.4, 0.7, 0.5, 3);
        let f = fit_ml(Form::Logistic, &data, 4.0).unwrap();
        let cov = f.information_matrix().try_inverse().unwrap();
        let (se_a, se_b) = (cov[(0, 0)].sqrt(), cov[(1, 1)].sqrt());
        assert!(
            (f.theta[0] + 0.4).abs() < 3.0 * se_a + 0.05,
            "α {} ± {se_a}",
            f.theta[0]
        );
        assert!(
            (f.theta[1] - 0.7).abs() < 3.0 * se_b,
            "β {} ± {se_b}",
            f.theta[1]
        );
        assert!((f.tau - 0.5).abs() < 0.25, "τ {}", f.tau);
        // No spread in the data: τ is estimated near 0.
        let flat = fit_ml(Form::Logistic, &simulate(20, 200, 0.2, 1.0, 0.0, 4), 4.0).unwrap();
        assert!(flat.tau < 0.2, "τ {}", flat.tau);
    }

    #[test]
    fn the_fit_is_a_maximum() {
        let data = simulate(6, 80, 0.3, 1.2, 0.4, 9);
        let f = fit_theta(Form::Logistic, &data, 0.4, &[0.0, 1.0]).unwrap();
        let lik = Objective {
            lik: Likelihood::new(Form::Logistic, &data),
            form: Form::Logistic,
            n_classes: 1,
        };
        for (da, db) in [(0.01, 0.0), (-0.01, 0.0), (0.0, 0.01), (0.0, -0.01)] {
            let v = lik.value(&[f.theta[0] + da, f.theta[1] + db], 0.4, None);
            assert!(v <= f.log_likelihood + 1e-9);
        }
    }

    #[test]
    fn separated_outcomes_stay_finite_and_are_refused() {
        // Found exactly when the prediction is above 0.5.
        let units = (0..200)
            .map(|i| {
                let pred = 0.01 + 0.98 * i as f64 / 199.0;
                Unit {
                    site: i % 4,
                    class: 0,
                    predicted: pred,
                    log_hv_ratio: 0.0,
                    found: (pred > 0.5) as u8 as f64,
                    present: 1.0,
                }
            })
            .collect();
        let data = Data::new(units, 1);
        // The weak prior keeps the fit finite (calibration::fit_calibration refuses such
        // data before fitting, since no honest calibration follows from it).
        let f = fit_theta(Form::Logistic, &data, 0.0, &[0.0, 1.0]).unwrap();
        assert!(
            f.theta.iter().all(|t| t.is_finite() && t.abs() < DIVERGED),
            "{:?}",
            f.theta
        );
        assert!(f.theta[1] > 3.0, "a steep slope: {:?}", f.theta);
        let refused = crate::field::fit_calibration(&data, &["A".into()]);
        assert!(
            matches!(refused, Err(FieldError::Separated { .. })),
            "{refused:?}"
        );
    }
}
