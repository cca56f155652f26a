//! Choosing a calibration form by cross-validation by site: each site in turn is left
//! out, every form is fitted on the others (θ and τ by maximum likelihood), and the
//! left-out site's outcomes are scored by their marginal likelihood under that fit, the
//! site's own effect unknown (integrated over N(0, τ̂²)), as a new site's would be.
//! Items of one site are not independent, so leaving items out would flatter the forms
//! that fit site-specific noise.

use serde::Serialize;

use rayon::prelude::*;

use super::fit::{fit_ml, fit_theta};
use super::likelihood::{Data, Likelihood};
use super::posterior::GridFit;
use super::refit::{polish, Anchor, Refits};
use super::{FieldError, Form};

/// Upper end of the τ search in the cross-validation fits.
pub const TAU_SEARCH_MAX: f64 = 4.0;

/// One form's cross-validated score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    /// The form.
    pub form: Form,
    /// Σ over sites of the held-out marginal log-likelihood; `None` when a fold could
    /// not be fitted (e.g. separated outcomes without that site).
    pub held_out_log_likelihood: Option<f64>,
    /// Parameters fitted (besides τ).
    pub parameters: usize,
    /// Why a fold failed, if one did.
    pub note: Option<String>,
}

/// The step of the τ grid around the full fit's τ on which the folds' profile
/// likelihoods are read ([`Refits::OneStep`]).
const TAU_GRID_STEP: f64 = 0.05;
/// Grid points on each side of the full fit's τ.
const TAU_GRID_HALF: usize = 3;

/// Scores every form in `forms` by leaving each site out in turn. The forms and the
/// folds run in parallel; `fold_done` is called once per fold fitted.
pub fn cross_validate(
    data: &Data,
    forms: &[Form],
    refits: Refits,
    fold_done: &(dyn Fn() + Sync),
) -> Vec<Score> {
    forms
        .par_iter()
        .map(|&form| score_form(data, form, refits, fold_done))
        .collect()
}

/// One form's cross-validated score.
fn score_form(data: &Data, form: Form, refits: Refits, fold_done: &(dyn Fn() + Sync)) -> Score {
    let sites = data.sites.len();
    let folds: Vec<Result<f64, String>> = if !form.is_fitted() {
        let lik = Likelihood::new(form, data);
        let (mut values, mut grads) = (Vec::new(), Vec::new());
        lik.per_site(&[], 0.0, &mut values, &mut grads);
        (0..sites).for_each(|_| fold_done());
        values.into_iter().map(Ok).collect()
    } else {
        // With two sites a fold is one site, whose τ is not identified (fit_ml fixes it
        // at 0): nothing to gain.
        let grid = match refits {
            Refits::OneStep if sites > 2 => TauGrid::new(form, data),
            _ => None,
        };
        (0..sites)
            .into_par_iter()
            .map(|s| {
                let score = grid
                    .as_ref()
                    .and_then(|g| g.held_out(data, s))
                    .map_or_else(|| exact_fold(form, data, s), Ok);
                fold_done();
                score
            })
            .collect()
    };
    let mut total = 0.0;
    let mut note = None;
    for (s, f) in folds.into_iter().enumerate() {
        match f {
            Ok(v) => total += v,
            Err(e) => {
                note = Some(format!("without site {}: {e}", s + 1));
                break;
            }
        }
    }
    Score {
        form,
        held_out_log_likelihood: note.is_none().then_some(total),
        parameters: form.n_params(data.n_classes),
        note,
    }
}

/// Site `s`'s held-out score under the fit of the other sites from scratch.
fn exact_fold(form: Form, data: &Data, s: usize) -> Result<f64, String> {
    let (train, test) = data.split(s);
    let f = fit_ml(form, &train, TAU_SEARCH_MAX).map_err(|e| e.to_string())?;
    Ok(Likelihood::new(form, &test).value(&f.theta, f.tau, None))
}

/// Fits of all the data on a few τ around its maximum-likelihood τ, from which each
/// fold's profile likelihood is read by one-step refits; and at τ = 0 when the grid does
/// not reach it, since the exact fit compares its peak with τ = 0 too.
struct TauGrid {
    form: Form,
    anchors: Vec<Anchor>,
    zero: Option<Anchor>,
}

impl TauGrid {
    /// The grid, or `None` when the full data cannot be fitted (each fold is then
    /// fitted from scratch, and says why it fails).
    fn new(form: Form, data: &Data) -> Option<TauGrid> {
        let full = fit_ml(form, data, TAU_SEARCH_MAX).ok()?;
        let span = 2.0 * TAU_GRID_HALF as f64 * TAU_GRID_STEP;
        let low = (full.tau - 0.5 * span).clamp(0.0, TAU_SEARCH_MAX - span);
        let mut taus: Vec<f64> = (0..=2 * TAU_GRID_HALF)
            .map(|j| low + j as f64 * TAU_GRID_STEP)
            .collect();
        if low > 0.0 {
            taus.push(0.0);
        }
        let mut anchors: Vec<Anchor> = taus
            .par_iter()
            .map(|&tau| {
                fit_theta(form, data, tau, &full.theta)
                    .ok()
                    .map(|f| Anchor::new(form, data, &f.theta, tau))
            })
            .collect::<Option<_>>()?;
        let zero = (low > 0.0).then(|| anchors.pop()).flatten();
        Some(TauGrid {
            form,
            anchors,
            zero,
        })
    }

    /// Site `s`'s held-out score at the other sites' maximum over (θ, τ). The profile is
    /// read off the grid by one-step refits; a parabola through the best grid point's
    /// and its neighbours' one-step objectives gives the peak in τ, θ there is
    /// interpolated, and the best grid point and the peak are polished against the exact
    /// objective, the higher kept. Only these two polishes read every site, so they are
    /// kept to two per fold: the rest of a fold costs one site's terms. `None` where that cannot be trusted (the
    /// peak at the grid's edge, τ = 0 higher than the peak, a refit that does not
    /// settle): the fold is then fitted from scratch.
    fn held_out(&self, data: &Data, s: usize) -> Option<f64> {
        let refits: Vec<GridFit> = self
            .anchors
            .iter()
            .map(|a| a.without(s))
            .collect::<Option<_>>()?;
        let best = (0..refits.len())
            .max_by(|&a, &b| refits[a].objective.total_cmp(&refits[b].objective))?;
        let last = refits.len() - 1;
        if best == last || (best == 0 && refits[0].tau > 0.0) {
            return None;
        }
        let mid = best.clamp(1, last - 1);
        let around = &refits[mid - 1..=mid + 1];
        let x = [around[0].tau, around[1].tau, around[2].tau];
        let y = [
            around[0].objective,
            around[1].objective,
            around[2].objective,
        ];
        let tau = parabola_peak(x, y).clamp(x[0], x[2]);
        let theta: Vec<f64> = (0..around[1].theta.len())
            .map(|j| {
                lagrange(
                    x,
                    [around[0].theta[j], around[1].theta[j], around[2].theta[j]],
                    tau,
                )
            })
            .collect();
        let at_peak = GridFit {
            theta,
            tau,
            objective: f64::NAN,
            information: around[1].information.clone(),
        };
        let mut settled = vec![polish(self.form, data, s, refits[best].clone())?];
        if let Some(p) = polish(self.form, data, s, at_peak) {
            settled.push(p);
        }
        let (fit, score) = settled
            .into_iter()
            .max_by(|a, b| a.0.objective.total_cmp(&b.0.objective))?;
        if let Some(zero) = &self.zero {
            if zero.without(s)?.objective > fit.objective {
                return None;
            }
        }
        Some(score)
    }
}

/// Where the parabola through three points peaks: where its derivative is zero when it
/// opens downwards, else the x of the highest point.
fn parabola_peak(x: [f64; 3], y: [f64; 3]) -> f64 {
    let d1 = (y[1] - y[0]) / (x[1] - x[0]);
    let d2 = (y[2] - y[1]) / (x[2] - x[1]);
    let curvature = (d2 - d1) / (x[2] - x[0]);
    if curvature >= 0.0 || !curvature.is_finite() {
        let top = (0..3).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap_or(1);
        return x[top];
    }
    // y' = d1 + curvature·(2t − x0 − x1) = 0.
    0.5 * (x[0] + x[1]) - d1 / (2.0 * curvature)
}

/// The quadratic through three points, at `t`.
fn lagrange(x: [f64; 3], y: [f64; 3], t: f64) -> f64 {
    (0..3)
        .map(|i| {
            let mut w = 1.0;
            for j in (0..3).filter(|&j| j != i) {
                w *= (t - x[j]) / (x[i] - x[j]);
            }
            w * y[i]
        })
        .sum()
}

/// The fitted form with the best held-out score, and a sentence saying why.
///
/// # Errors
/// [`FieldError::NothingFits`] when no fitted form could be scored.
pub fn choose(scores: &[Score]) -> Result<(Form, String), FieldError> {
    let best = scores
        .iter()
        .filter(|s| s.form.is_fitted())
        .filter_map(|s| s.held_out_log_likelihood.map(|l| (s, l)))
        .max_by(|a, b| {
            a.1.total_cmp(&b.1)
                .then(b.0.parameters.cmp(&a.0.parameters))
        })
        .ok_or(FieldError::NothingFits)?;
    let runner_up = scores
        .iter()
        .filter(|s| s.form != best.0.form)
        .filter_map(|s| s.held_out_log_likelihood.map(|l| (s, l)))
        .max_by(|a, b| a.1.total_cmp(&b.1));
    let baseline = scores
        .iter()
        .find(|s| s.form == Form::Identity)
        .and_then(|s| s.held_out_log_likelihood);
    let mut why = format!(
        "{} has the highest held-out log-likelihood ({:.1}) when each site is left out in turn",
        best.0.form.name(),
        best.1
    );
    if let Some((r, l)) = runner_up {
        why.push_str(&format!(
            "; next {} ({:.1}, {:.1} lower)",
            r.form.name(),
            l,
            best.1 - l
        ));
    }
    if let Some(b) = baseline {
        why.push_str(&format!(
            "; the map as it is scores {b:.1} ({:.1} lower)",
            best.1 - b
        ));
    }
    Ok((best.0.form, why))
}
