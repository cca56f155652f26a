//! Choosing a calibration form by cross-validation by site: each site in turn is left
//! out, every form is fitted on the others (θ and τ by maximum likelihood), and the
//! left-out site's outcomes are scored by their marginal likelihood under that fit, the
//! site's own effect unknown (integrated over N(0, τ̂²)), as a new site's would be.
//! Items of one site are not independent, so leaving items out would flatter the forms
//! that fit site-specific noise.

use serde::Serialize;

use super::fit::fit_ml;
use super::likelihood::{Data, Likelihood};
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

/// Scores every form in `forms` by leaving each site out in turn.
pub fn cross_validate(data: &Data, forms: &[Form]) -> Vec<Score> {
    forms
        .iter()
        .map(|&form| {
            let mut total = 0.0;
            let mut note = None;
            for s in 0..data.sites.len() {
                let (train, test) = data.split(s);
                let (theta, tau) = if form.is_fitted() {
                    match fit_ml(form, &train, TAU_SEARCH_MAX) {
                        Ok(f) => (f.theta, f.tau),
                        Err(e) => {
                            note = Some(format!("without site {}: {e}", s + 1));
                            break;
                        }
                    }
                } else {
                    (vec![], 0.0)
                };
                total += Likelihood::new(form, &test).value(&theta, tau, None);
            }
            Score {
                form,
                held_out_log_likelihood: note.is_none().then_some(total),
                parameters: form.n_params(data.n_classes),
                note,
            }
        })
        .collect()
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
