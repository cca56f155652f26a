//! The marginal likelihood of field outcomes under a calibration form with a random
//! site effect: `found ~ Binomial(present, expit(η(θ, x) + u_s))`, `u_s ~ N(0, τ²)`,
//! integrated over each site's `u_s` by adaptive Gauss–Hermite quadrature (nodes
//! centred on the mode of each site's integrand and scaled by its curvature, so that a
//! site with many items, whose `u_s` is sharply determined, is integrated as accurately
//! as one with few).
//!
//! The binomial coefficients are left out: they do not depend on the parameters, so
//! likelihoods of different forms on the same data compare as they are.

use super::form::{expit, Form};
use super::quadrature::Rule;
use super::Unit;

/// Below this τ the site effect is taken as absent (the integral is the integrand at 0).
pub const TAU_MIN: f64 = 1e-4;

/// Quadrature points per site.
const NODES: usize = 12;

/// The data of a fit: units grouped by site, and the classes' count.
#[derive(Debug, Clone)]
pub struct Data {
    /// Units, sorted by site.
    pub units: Vec<Unit>,
    /// Each site's units: `units[sites[s].0 .. sites[s].1]`.
    pub sites: Vec<(usize, usize)>,
    /// Classes the units' `class` indexes.
    pub n_classes: usize,
}

impl Data {
    /// Groups units by their `site` (sites numbered 0..; a site without units is
    /// dropped).
    pub fn new(mut units: Vec<Unit>, n_classes: usize) -> Data {
        units.sort_by_key(|u| u.site);
        let mut sites = Vec::new();
        let mut start = 0;
        for i in 1..=units.len() {
            if i == units.len() || units[i].site != units[start].site {
                if i > start {
                    sites.push((start, i));
                }
                start = i;
            }
        }
        Data {
            units,
            sites,
            n_classes,
        }
    }

    /// The same data without site `s` (its position in [`Data::sites`]), and that
    /// site's data alone.
    pub fn split(&self, s: usize) -> (Data, Data) {
        let (a, b) = self.sites[s];
        let rest: Vec<Unit> = self.units[..a]
            .iter()
            .chain(&self.units[b..])
            .cloned()
            .collect();
        (
            Data::new(rest, self.n_classes),
            Data::new(self.units[a..b].to_vec(), self.n_classes),
        )
    }

    /// Items present in all (the sum of `present`).
    pub fn items(&self) -> f64 {
        self.units.iter().map(|u| u.present).sum()
    }

    /// Items found in all.
    pub fn found(&self) -> f64 {
        self.units.iter().map(|u| u.found).sum()
    }
}

/// `y η − m ln(1 + e^η)`: one unit's binomial log-likelihood at linear predictor η.
fn unit_ll(u: &Unit, eta: f64) -> f64 {
    let softplus = if eta > 0.0 {
        eta + (-eta).exp().ln_1p()
    } else {
        eta.exp().ln_1p()
    };
    u.found * eta - u.present * softplus
}

/// Evaluates the marginal log-likelihood (and optionally its gradient in θ) of one form.
pub struct Likelihood<'a> {
    form: Form,
    data: &'a Data,
    rule: Rule,
}

impl<'a> Likelihood<'a> {
    /// For `form` on `data`.
    pub fn new(form: Form, data: &'a Data) -> Self {
        Likelihood {
            form,
            data,
            rule: Rule::new(NODES),
        }
    }

    /// The parameter count.
    pub fn n_params(&self) -> usize {
        self.form.n_params(self.data.n_classes)
    }

    /// The marginal log-likelihood at `(theta, tau)`; with `grad`, also its gradient in
    /// `theta` (the posterior expectation, over each site's effect, of the conditional
    /// score).
    pub fn value(&self, theta: &[f64], tau: f64, mut grad: Option<&mut [f64]>) -> f64 {
        if let Some(g) = grad.as_deref_mut() {
            g.iter_mut().for_each(|v| *v = 0.0);
        }
        let want_grad = grad.is_some();
        let mut total = 0.0;
        self.each_site(theta, tau, want_grad, |_, v, site_grad| {
            total += v;
            if let Some(g) = grad.as_deref_mut() {
                for (gi, si) in g.iter_mut().zip(site_grad) {
                    *gi += si;
                }
            }
        });
        total
    }

    /// Each site's share of [`Likelihood::value`]: its log marginal likelihood into
    /// `values[s]` and its gradient in θ into `grads[s·k .. (s+1)·k]`, for the sites in
    /// the order of [`Data::sites`]. The likelihood is their sum.
    pub fn per_site(&self, theta: &[f64], tau: f64, values: &mut Vec<f64>, grads: &mut Vec<f64>) {
        values.clear();
        grads.clear();
        self.each_site(theta, tau, true, |_, v, g| {
            values.push(v);
            grads.extend_from_slice(g);
        });
    }

    /// Calls `f(s, value, gradient)` for every site (the gradient all zeros unless
    /// `want_grad`).
    fn each_site(
        &self,
        theta: &[f64],
        tau: f64,
        want_grad: bool,
        mut f: impl FnMut(usize, f64, &[f64]),
    ) {
        let k = self.n_params();
        let mut d_eta = vec![0.0; k];
        let mut site_grad = vec![0.0; k];
        let mut etas = Vec::new();
        let mut grads: Vec<f64> = Vec::new();
        for (s, &(a, b)) in self.data.sites.iter().enumerate() {
            let units = &self.data.units[a..b];
            etas.clear();
            grads.clear();
            for u in units {
                let e = if want_grad {
                    let e = self.form.eta(theta, u, Some(&mut d_eta));
                    grads.extend_from_slice(&d_eta);
                    e
                } else {
                    self.form.eta(theta, u, None)
                };
                etas.push(e);
            }
            let v = self.site(units, &etas, &grads, tau, want_grad, &mut site_grad);
            f(s, v, &site_grad);
        }
    }

    /// One site's log marginal likelihood; its θ-gradient into `grad_out` when asked.
    fn site(
        &self,
        units: &[Unit],
        etas: &[f64],
        grads: &[f64],
        tau: f64,
        want_grad: bool,
        grad_out: &mut [f64],
    ) -> f64 {
        let k = grad_out.len();
        grad_out.iter_mut().for_each(|v| *v = 0.0);
        let score_at = |u_eff: f64, out: &mut [f64]| {
            for (i, unit) in units.iter().enumerate() {
                let r = unit.found - unit.present * expit(etas[i] + u_eff);
                for j in 0..k {
                    out[j] += r * grads[i * k + j];
                }
            }
        };
        let ll_at = |u_eff: f64| -> f64 {
            units
                .iter()
                .zip(etas)
                .map(|(unit, &e)| unit_ll(unit, e + u_eff))
                .sum()
        };
        if tau < TAU_MIN {
            if want_grad {
                score_at(0.0, grad_out);
            }
            return ll_at(0.0);
        }
        let (mode, sd) = self.mode(units, etas, tau);
        // log of the integrand f(u) = L(u) φ(u; τ) at each adaptive node, times its weight.
        let log_norm = -(tau * (2.0 * std::f64::consts::PI).sqrt()).ln();
        let logs: Vec<f64> = self
            .rule
            .nodes
            .iter()
            .zip(&self.rule.weights)
            .map(|(&z, &w)| {
                let u = mode + sd * z;
                // ∫ f(u) du = ∫ [f(u)/φ((u − mode)/sd)·sd] φ(z) dz with u = mode + sd·z.
                w.ln()
                    + sd.ln()
                    + 0.5 * z * z
                    + 0.5 * (2.0 * std::f64::consts::PI).ln()
                    + ll_at(u)
                    + log_norm
                    - u * u / (2.0 * tau * tau)
            })
            .collect();
        let top = logs.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let sum: f64 = logs.iter().map(|l| (l - top).exp()).sum();
        if want_grad {
            let mut tmp = vec![0.0; k];
            for (q, &z) in self.rule.nodes.iter().enumerate() {
                let weight = (logs[q] - top).exp() / sum;
                tmp.iter_mut().for_each(|v| *v = 0.0);
                score_at(mode + sd * z, &mut tmp);
                for j in 0..k {
                    grad_out[j] += weight * tmp[j];
                }
            }
        }
        top + sum.ln()
    }

    /// The mode of a site's integrand `L(u) φ(u; τ)` and the standard deviation of the
    /// normal that matches its curvature there (Newton on the concave log-integrand).
    fn mode(&self, units: &[Unit], etas: &[f64], tau: f64) -> (f64, f64) {
        let prec = 1.0 / (tau * tau);
        let mut u = 0.0;
        let mut curv = prec;
        for _ in 0..60 {
            let (mut g, mut h) = (-u * prec, prec);
            for (unit, &e) in units.iter().zip(etas) {
                let p = expit(e + u);
                g += unit.found - unit.present * p;
                h += unit.present * p * (1.0 - p);
            }
            curv = h;
            let step = (g / h).clamp(-5.0, 5.0);
            u += step;
            if step.abs() < 1e-10 {
                break;
            }
        }
        (u, 1.0 / curv.sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn units() -> Vec<Unit> {
        let mut v = Vec::new();
        for s in 0..4 {
            for i in 0..15 {
                v.push(Unit {
                    site: s,
                    class: 0,
                    predicted: 0.2 + 0.05 * i as f64,
                    log_hv_ratio: 0.01 * i as f64,
                    found: ((i + s) % 3 != 0) as u8 as f64,
                    present: 1.0,
                });
            }
        }
        v
    }

    /// The marginal likelihood by brute force: a fine Riemann sum over u per site.
    fn brute(form: Form, data: &Data, theta: &[f64], tau: f64) -> f64 {
        let mut total = 0.0;
        for &(a, b) in &data.sites {
            let n = 20_000;
            let (lo, hi) = (-10.0 * tau, 10.0 * tau);
            let du = (hi - lo) / n as f64;
            let mut acc = 0.0;
            for j in 0..n {
                let u = lo + (j as f64 + 0.5) * du;
                let ll: f64 = data.units[a..b]
                    .iter()
                    .map(|x| unit_ll(x, form.eta(theta, x, None) + u))
                    .sum();
                let dens = (-u * u / (2.0 * tau * tau)).exp()
                    / (tau * (2.0 * std::f64::consts::PI).sqrt());
                acc += ll.exp() * dens * du;
            }
            total += acc.ln();
        }
        total
    }

    #[test]
    fn adaptive_quadrature_matches_a_brute_force_integral() {
        let data = Data::new(units(), 1);
        assert_eq!(data.sites.len(), 4);
        let lik = Likelihood::new(Form::LogisticHv, &data);
        let theta = [0.3, 0.8, 2.0];
        for tau in [0.05, 0.5, 1.5] {
            let got = lik.value(&theta, tau, None);
            let want = brute(Form::LogisticHv, &data, &theta, tau);
            assert!((got - want).abs() < 1e-6, "τ {tau}: {got} vs {want}");
        }
        // τ = 0: the plain binomial likelihood.
        let plain: f64 = data
            .units
            .iter()
            .map(|u| unit_ll(u, Form::LogisticHv.eta(&theta, u, None)))
            .sum();
        assert!((lik.value(&theta, 0.0, None) - plain).abs() < 1e-12);
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let data = Data::new(units(), 1);
        for form in [Form::Logistic, Form::LogisticHv, Form::Linear] {
            let lik = Likelihood::new(form, &data);
            let theta: Vec<f64> = match form {
                Form::Linear => vec![0.1, 0.7],
                _ => form.start(1).iter().map(|v| v + 0.2).collect(),
            };
            for tau in [0.0, 0.7] {
                let mut g = vec![0.0; theta.len()];
                lik.value(&theta, tau, Some(&mut g));
                for k in 0..theta.len() {
                    let h = 1e-5;
                    let mut up = theta.clone();
                    up[k] += h;
                    let mut dn = theta.clone();
                    dn[k] -= h;
                    let fd = (lik.value(&up, tau, None) - lik.value(&dn, tau, None)) / (2.0 * h);
                    assert!(
                        (fd - g[k]).abs() < 1e-4 * (1.0 + fd.abs()),
                        "{form:?} τ {tau} θ{k}: {fd} vs {}",
                        g[k]
                    );
                }
            }
        }
    }

    #[test]
    fn splitting_leaves_one_site_out() {
        let data = Data::new(units(), 1);
        let (rest, one) = data.split(1);
        assert_eq!((rest.sites.len(), one.sites.len()), (3, 1));
        assert_eq!(rest.units.len() + one.units.len(), data.units.len());
        assert!(one.units.iter().all(|u| u.site == 1));
        assert_eq!(data.items(), 60.0);
    }
}
