//! A fitted field calibration: the chosen form, its coefficients and covariance, the
//! between-site spread, the cross-validation that chose it, and the τ posterior that
//! new-site draws come from. It is stored in a model file's `[field_calibration]` table
//! and read back from it.

use serde::{Deserialize, Serialize};

use super::fit::fit_ml;
use super::form::{expit, Covariates, Form};
use super::likelihood::Data;
use super::posterior::{Draw, TauPosterior, TAU_PRIOR_SCALE};
use super::refit::Refits;
use super::select::{choose, cross_validate, TAU_SEARCH_MAX};
use super::validate::{leave_one_out, HeldOut};
use super::FieldError;

/// Fewer items than this: the fit is made, with a warning.
pub const FEW_ITEMS: f64 = 100.0;

/// A form's held-out score, as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SelectionRow {
    /// Form name.
    pub form: Form,
    /// Σ held-out marginal log-likelihood (leave one site out); absent when not scored.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub held_out_log_likelihood: Option<f64>,
    /// Parameters besides τ.
    pub parameters: usize,
}

/// One report folder the calibration was fitted on.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BundleRef {
    /// Site name.
    pub site: String,
    /// The folder, as given.
    pub path: String,
    /// SHA-256 of its manifest.json (which lists every file's digest).
    pub manifest_sha256: String,
    /// When the report was made.
    pub generated: String,
    /// Reference items used from it.
    pub items: usize,
    /// Of them found.
    pub found: usize,
}

/// A field calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldCalibration {
    /// The chosen form.
    pub method: Form,
    /// Its formula, with the site effect.
    pub formula: String,
    /// Parameter names.
    pub parameters: Vec<String>,
    /// Coefficients at the τ posterior's mode.
    pub coefficients: Vec<f64>,
    /// Their covariance there (inverse observed information), rows.
    pub covariance: Vec<Vec<f64>>,
    /// Posterior mean of the between-site spread τ (logit scale).
    pub tau: f64,
    /// Its 95 % posterior interval.
    pub tau_ci95: [f64; 2],
    /// The prior on τ, in words.
    pub tau_prior: String,
    /// The spread of a zone's departure from its site's curve, `v_zone ~ N(0,
    /// tau_zone²)` on the logit scale ([`super::zone_spread`]); 0 when the QA reports
    /// do not tell their zones apart.
    #[serde(default)]
    pub tau_zone: f64,
    /// The QA zones `tau_zone` was estimated from (0: not estimated).
    #[serde(default)]
    pub tau_zone_from: usize,
    /// Classes, in the order of class intercepts; other classes take their mean.
    pub classes: Vec<String>,
    /// The share of each class among the QA sites' items present: the mix a report's
    /// calibrated counts assume, since a present item's class is not known.
    pub class_mix: Vec<f64>,
    /// Sites pooled.
    pub sites: usize,
    /// Items pooled.
    pub items: usize,
    /// Of them found.
    pub found: usize,
    /// How the form was chosen.
    pub selection_method: String,
    /// Why this form.
    pub reason: String,
    /// Every form's score.
    pub selection: Vec<SelectionRow>,
    /// What the fit warns of (few items, few sites, absent classes).
    #[serde(default)]
    pub warnings: Vec<String>,
    /// The data it was fitted on.
    #[serde(default)]
    pub bundles: Vec<BundleRef>,
    /// The τ grid posterior behind new-site draws.
    pub posterior: TauPosterior,
    /// P(a detection is real | score), when the QA sites had false positives.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub precision: Option<super::precision::Precision>,
    /// The map settings the QA reports were made with (cell, σ, --min-valid, each
    /// class's height and curve), which a report must share; none for a field table
    /// (or a calibration older than the record).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<super::settings::MapSettings>,
}

/// How [`fit_calibration_with`] fits.
#[derive(Clone, Copy)]
pub struct FitOptions<'a> {
    /// How the fits without one site are made.
    pub refits: Refits,
    /// Draws behind the held-out check of each site.
    pub draws: usize,
    /// Their seed.
    pub seed: u64,
    /// Called once per fold fitted (of the forms' cross-validation and of the held-out
    /// check); [`FitOptions::folds`] says about how often.
    pub fold_done: &'a (dyn Fn() + Sync),
}

impl Default for FitOptions<'_> {
    fn default() -> Self {
        FitOptions {
            refits: Refits::OneStep,
            draws: crate::survey::calibrated::DEFAULT_DRAWS,
            seed: crate::survey::calibrated::DRAW_SEED,
            fold_done: &|| {},
        }
    }
}

impl FitOptions<'_> {
    /// How many folds a fit on `data` with `classes` fits, unless a chosen form must be
    /// dropped (each drop adds one held-out check).
    pub fn folds(data: &Data, classes: &[String]) -> u64 {
        let sites = data.sites.len() as u64;
        if sites < 2 {
            return 0;
        }
        (candidate_forms(data, classes).len() as u64 + 1) * sites
    }
}

/// A fitted calibration and each site's held-out check.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// The calibration.
    pub calibration: FieldCalibration,
    /// Each site left out in turn, estimated from the others (none with one site).
    pub held_out: Vec<HeldOut>,
}

/// Fits a field calibration with the default options, without the held-out check's
/// rows. `classes` name the units' class indices.
///
/// # Errors
/// As [`fit_calibration_with`].
pub fn fit_calibration(data: &Data, classes: &[String]) -> Result<FieldCalibration, FieldError> {
    fit_calibration_with(data, classes, &FitOptions::default()).map(|f| f.calibration)
}

/// The forms a calibration chooses among on `data`: the baselines, the linear and
/// logistic forms, the one with Hv where Hv is known and varies, and the class forms
/// where every class has at least 20 items, some found and some missed.
pub fn candidate_forms(data: &Data, classes: &[String]) -> Vec<Form> {
    let mut forms = vec![Form::Identity, Form::Paper, Form::Linear, Form::Logistic];
    let hv: Vec<f64> = data
        .units
        .iter()
        .map(|u| u.log_hv_ratio)
        .filter(|h| h.is_finite())
        .collect();
    let hv_varies = hv.len() == data.units.len()
        && hv.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            > hv.iter().cloned().fold(f64::INFINITY, f64::min) + 1e-6;
    if hv_varies {
        forms.push(Form::LogisticHv);
    }
    let rich = class_counts(data, classes.len())
        .iter()
        .filter(|(n, f)| *n >= 20.0 && *f > 0.0 && f < n)
        .count();
    if classes.len() >= 2 && rich == classes.len() {
        forms.push(Form::LogisticClass);
        if hv_varies {
            forms.push(Form::LogisticClassHv);
        }
    }
    forms
}

/// Items present and found, per class.
fn class_counts(data: &Data, n_classes: usize) -> Vec<(f64, f64)> {
    (0..n_classes)
        .map(|c| {
            data.units
                .iter()
                .filter(|u| u.class == c)
                .fold((0.0, 0.0), |a, u| (a.0 + u.present, a.1 + u.found))
        })
        .collect()
}

/// Fits a field calibration: checks the data, scores the forms by leaving sites out,
/// computes the τ posterior of the chosen one and checks it by leaving each site out in
/// turn. A form that scores best but cannot be fitted on all the data, or without one
/// of the sites, is dropped with a warning naming it, and the next best is used.
///
/// # Errors
/// [`FieldError`]: no data, all outcomes alike, separated outcomes, no fit.
pub fn fit_calibration_with(
    data: &Data,
    classes: &[String],
    opts: &FitOptions,
) -> Result<Fitted, FieldError> {
    let (n, found) = check_data(data)?;
    let mut warnings = Vec::new();
    let class_counts = class_counts(data, classes.len());
    for (c, (k, _)) in classes.iter().zip(&class_counts) {
        if *k == 0.0 {
            warnings.push(format!("class {c} has no field truth: it is calibrated with the pooled fit of the other classes"));
        }
    }
    let mut chosen = if data.sites.len() >= 2 {
        let forms = candidate_forms(data, classes);
        cross_validated(data, &forms, opts, &mut warnings)?
    } else {
        warnings.push("one site only: no cross-validation is possible, the logistic recalibration is used, and the spread between sites comes from the prior alone (wide intervals); calibrate on several sites".into());
        Chosen {
            form: Form::Logistic,
            reason: "one site: the logistic recalibration, without cross-validation".into(),
            selection: vec![],
            selection_method: "none (one site)".to_string(),
            posterior: posterior(Form::Logistic, data)?,
            held_out: vec![],
        }
    };
    if n < FEW_ITEMS {
        warnings.push(format!(
            "only {n} reference items (fewer than {FEW_ITEMS}): the calibration is uncertain and its intervals wide; add items"
        ));
    }
    if (2..5).contains(&data.sites.len()) {
        warnings.push(format!(
            "only {} sites: the spread between sites is weakly determined, and its prior widens the intervals",
            data.sites.len()
        ));
    }
    let counts = Counts {
        sites: data.sites.len(),
        items: n,
        found,
        class_mix: class_counts.iter().map(|(k, _)| k / n).collect(),
    };
    let held_out = std::mem::take(&mut chosen.held_out);
    Ok(Fitted {
        calibration: chosen.into_calibration(classes, counts, warnings),
        held_out,
    })
}

/// The items and finds of data a calibration can be fitted to.
///
/// # Errors
/// No data, all outcomes alike, outcomes separated by the prediction, or no
/// logistic fit.
fn check_data(data: &Data) -> Result<(f64, f64), FieldError> {
    let n = data.items();
    if data.units.is_empty() || n == 0.0 {
        return Err(FieldError::Empty);
    }
    let found = data.found();
    if found == 0.0 || found == n {
        return Err(FieldError::AllSame {
            found: found == n,
            n: n as usize,
        });
    }
    if separated(data) {
        return Err(FieldError::Separated {
            form: Form::Logistic.name(),
        });
    }
    fit_ml(Form::Logistic, data, TAU_SEARCH_MAX)?;
    Ok((n, found))
}

/// The form chosen, why and how, its τ posterior and its held-out check.
struct Chosen {
    form: Form,
    reason: String,
    selection: Vec<SelectionRow>,
    selection_method: String,
    posterior: TauPosterior,
    held_out: Vec<HeldOut>,
}

/// What a calibration was fitted on.
struct Counts {
    sites: usize,
    items: f64,
    found: f64,
    /// Each class's share of the items.
    class_mix: Vec<f64>,
}

/// The best of `forms` by leaving sites out that can also be fitted on all the data
/// and without each site; the forms left out of the choice, and why, in `warnings`.
///
/// # Errors
/// When every form is dropped, the reason the last one failed (which says more than
/// "nothing fits").
fn cross_validated(
    data: &Data,
    forms: &[Form],
    opts: &FitOptions,
    warnings: &mut Vec<String>,
) -> Result<Chosen, FieldError> {
    let mut scores = cross_validate(data, forms, opts.refits, opts.fold_done);
    let selection = scores
        .iter()
        .map(|s| SelectionRow {
            form: s.form,
            held_out_log_likelihood: s.held_out_log_likelihood,
            parameters: s.parameters,
        })
        .collect();
    for s in scores.iter().filter(|s| s.form.is_fitted()) {
        if let Some(note) = &s.note {
            warnings.push(format!(
                "{} is left out of the choice: it cannot be fitted {note}",
                s.form.name()
            ));
        }
    }
    let mut dropped: Option<FieldError> = None;
    loop {
        let (form, reason) = match choose(&scores) {
            Ok(c) => c,
            Err(e) => return Err(dropped.unwrap_or(e)),
        };
        let checked = posterior(form, data).and_then(|post| {
            let rows = leave_one_out(
                data,
                form,
                &post,
                opts.draws,
                opts.seed,
                opts.refits,
                opts.fold_done,
            )?;
            Ok((post, rows))
        });
        match checked {
            Ok((posterior, held_out)) => {
                let how = match opts.refits {
                    Refits::OneStep => "leave one site out (one-step refits from the fit of all sites, checked against the exact objective)",
                    Refits::Exact => "leave one site out (every fold refitted from scratch)",
                };
                return Ok(Chosen {
                    form,
                    reason,
                    selection,
                    selection_method: how.to_string(),
                    posterior,
                    held_out,
                });
            }
            Err(e) => {
                warnings.push(format!("{} scored best but cannot be fitted on all the data and without each site in turn ({e}); the next best form is used", form.name()));
                dropped = Some(e);
                for s in scores.iter_mut().filter(|s| s.form == form) {
                    s.held_out_log_likelihood = None;
                }
            }
        }
    }
}

impl Chosen {
    /// The calibration as the model file keeps it.
    fn into_calibration(
        self,
        classes: &[String],
        counts: Counts,
        warnings: Vec<String>,
    ) -> FieldCalibration {
        let method = self.form;
        let mode = self.posterior.mode().clone();
        let k = mode.coefficients.len();
        let (tau_mean, tau_lo, tau_hi) = self.posterior.tau_summary();
        FieldCalibration {
            method,
            formula: format!("{} + u_site, u_site ~ N(0, tau^2)", method.formula()),
            parameters: method.parameter_names(classes),
            coefficients: mode.coefficients.clone(),
            covariance: (0..k)
                .map(|i| mode.covariance[i * k..(i + 1) * k].to_vec())
                .collect(),
            tau: tau_mean,
            tau_ci95: [tau_lo, tau_hi],
            tau_prior: format!("half-normal, scale {TAU_PRIOR_SCALE} (logit scale)"),
            tau_zone: 0.0,
            tau_zone_from: 0,
            class_mix: counts.class_mix,
            classes: classes.to_vec(),
            sites: counts.sites,
            items: counts.items as usize,
            found: counts.found as usize,
            selection_method: self.selection_method,
            reason: self.reason,
            selection: self.selection,
            warnings,
            bundles: vec![],
            posterior: self.posterior,
            precision: None,
            settings: None,
        }
    }
}

/// The τ posterior of `form` on `data`, over a grid reaching three times the
/// maximum-likelihood τ (at least 3).
fn posterior(form: Form, data: &Data) -> Result<TauPosterior, FieldError> {
    let ml = fit_ml(form, data, TAU_SEARCH_MAX)?;
    TauPosterior::new_from(form, data, (3.0 * ml.tau).max(3.0), &ml.theta)
}

/// Complete separation by the prediction: every unit with a find lies above (or below)
/// every unit with a miss, so a logistic calibration's slope has no finite maximum.
fn separated(data: &Data) -> bool {
    let range = |keep: &dyn Fn(&super::Unit) -> bool| {
        data.units
            .iter()
            .filter(|u| keep(u))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), u| {
                (lo.min(u.predicted), hi.max(u.predicted))
            })
    };
    let (f_lo, f_hi) = range(&|u| u.found > 0.0);
    let (m_lo, m_hi) = range(&|u| u.found < u.present);
    f_lo > m_hi || m_lo > f_hi
}

impl FieldCalibration {
    /// `n` seeded draws of (θ, u) for a new site.
    pub fn draws(&self, n: usize, seed: u64) -> Vec<Draw> {
        self.posterior.draws(n, seed)
    }

    /// The class index a class name calibrates with (unknown classes: past the end,
    /// which the class-intercept form reads as the mean intercept).
    pub fn class_index(&self, class: &str) -> usize {
        self.classes
            .iter()
            .position(|c| c == class)
            .unwrap_or(self.classes.len())
    }

    /// The calibrated probability under one draw.
    pub fn probability(&self, draw: &Draw, predicted: f64, log_hv_ratio: f64, class: usize) -> f64 {
        self.probability_of(draw, 0.0, &Covariates::new(predicted, log_hv_ratio), class)
    }

    /// The calibrated probability under one draw at covariates prepared once, in a zone
    /// whose effect is `v` ([`FieldCalibration::tau_zone`]; 0: the curve itself).
    pub fn probability_of(&self, draw: &Draw, v: f64, c: &Covariates, class: usize) -> f64 {
        expit(self.method.eta_of(&draw.theta, c, class, None) + draw.u + v)
    }

    /// The calibrated probability at the coefficients' mode, for a site like the
    /// average one (u = 0).
    pub fn probability_at_mode(&self, predicted: f64, log_hv_ratio: f64, class: usize) -> f64 {
        expit(
            self.method
                .eta_at(&self.coefficients, predicted, log_hv_ratio, class, None),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Unit;

    #[test]
    fn a_class_without_field_truth_is_warned_of_and_the_mix_leaves_it_out() {
        let units: Vec<Unit> = (0..6)
            .flat_map(|s| {
                (0..30).map(move |i| Unit {
                    site: s,
                    class: 0,
                    predicted: 0.3 + 0.02 * i as f64,
                    log_hv_ratio: 0.1,
                    found: ((i * 7 + s) % 10 < 7) as u8 as f64,
                    present: 1.0,
                })
            })
            .collect();
        let data = Data::new(units, 2);
        let c = fit_calibration(&data, &["A".into(), "B".into()]).unwrap();
        assert!(
            c.warnings
                .iter()
                .any(|w| w.contains("class B has no field truth")),
            "{:?}",
            c.warnings
        );
        assert_eq!(c.class_mix, vec![1.0, 0.0]);
        assert_eq!(c.class_index("B"), 1);
        assert_eq!(c.class_index("nowhere"), 2);
        assert_eq!((c.sites, c.items, c.found), (6, 180, 126));
    }
}

#[cfg(test)]
mod refit_agreement {
    use super::*;
    use crate::field::form::{expit, logit};
    use crate::field::Unit;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// 20 QA sites of two classes whose field recall departs from the map by site and
    /// with the vegetation around, as the simulator's field departure does.
    fn sites(n: usize, per_site: usize, seed: u64) -> Data {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let mut units = Vec::new();
        for s in 0..n {
            let u = 0.5 * normal.sample(&mut rng);
            let vegetated: f64 = rng.random_range(0.0..1.0);
            for _ in 0..per_site {
                let class = rng.random_range(0..2);
                let pred = (0.99 - vegetated * rng.random_range(0.0..0.9f64)).max(0.02);
                let hv = rng.random_range(0.0..1.0) * vegetated * 2.0;
                let p = expit(0.4 * class as f64 - 0.2 + 0.8 * logit(pred) - 0.6 * hv + u);
                units.push(Unit {
                    site: s,
                    class,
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
    fn one_step_refits_choose_and_check_as_exact_refits_do() {
        let data = sites(20, 40, 5);
        let classes = ["A".to_string(), "B".to_string()];
        let run = |refits| {
            let opts = FitOptions {
                refits,
                draws: 2000,
                seed: 3,
                fold_done: &|| {},
            };
            fit_calibration_with(&data, &classes, &opts).unwrap()
        };
        let exact = run(Refits::Exact);
        let fast = run(Refits::OneStep);
        let (e, f) = (&exact.calibration, &fast.calibration);
        assert_eq!(e.method, f.method, "{:?} vs {:?}", e.selection, f.selection);
        for (j, (a, b)) in e.coefficients.iter().zip(&f.coefficients).enumerate() {
            let se = e.covariance[j][j].sqrt();
            assert!(
                (a - b).abs() <= se,
                "{}: {a} vs {b} (se {se})",
                e.parameters[j]
            );
        }
        // Every form's held-out score: well within the gaps the choice is made on.
        for (a, b) in e.selection.iter().zip(&f.selection) {
            assert_eq!(a.form, b.form);
            let (x, y) = (
                a.held_out_log_likelihood.unwrap(),
                b.held_out_log_likelihood.unwrap(),
            );
            assert!((x - y).abs() < 0.05, "{:?}: {x} vs {y}", a.form);
        }
        // The held-out check of each site: the same estimate and interval, up to the
        // draws' own noise. A far end of an interval is a tail quantile of the draws,
        // and a draw's samplers consume a varying share of the random stream: it moves
        // by a few items between seeds, as much under the exact refits as under the
        // one-step ones. That noise, measured here with another seed, bounds the ends.
        let reseeded = leave_one_out(
            &data,
            e.method,
            &e.posterior,
            2000,
            4,
            Refits::Exact,
            &|| {},
        )
        .unwrap();
        let noise: Vec<u64> = (0..2)
            .map(|i| {
                exact
                    .held_out
                    .iter()
                    .zip(&reseeded)
                    .map(|(a, b)| a.interval_95[i].abs_diff(b.interval_95[i]))
                    .max()
                    .unwrap()
            })
            .collect();
        assert_eq!(exact.held_out.len(), 20);
        for (a, b) in exact.held_out.iter().zip(&fast.held_out) {
            assert_eq!((a.site, a.found, a.present), (b.site, b.found, b.present));
            assert!(
                (a.expected - b.expected).abs() < 0.01 * a.expected,
                "site {}: {} vs {}",
                a.site,
                a.expected,
                b.expected
            );
            assert!((a.calibrated - b.calibrated).abs() < 0.005);
            for i in 0..2 {
                assert!(
                    a.interval_95[i].abs_diff(b.interval_95[i]) <= noise[i].max(1),
                    "{a:?} {b:?}, noise between seeds {noise:?}"
                );
            }
        }
    }
}
