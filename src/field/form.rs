//! The candidate calibration models: how the map's prediction (and what else the map
//! knows everywhere) gives the probability that an item present is found in the field,
//! on the logit scale, before the site's own random effect is added.

use serde::{Deserialize, Serialize};

use super::Unit;

/// Predictions are taken in `[PRED_EPS, 1 − PRED_EPS]` before their logit is used.
pub const PRED_EPS: f64 = 1e-3;

/// The paper's pooled field map (Fig. 12): observed = 0.83 × predicted + 7.14 %.
pub const PAPER_SLOPE: f64 = 0.83;
/// Intercept of the paper's map, as a proportion.
pub const PAPER_INTERCEPT: f64 = 0.0714;

/// A calibration model's form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// The map as it is: `p = pred` (no parameter; the uncalibrated baseline).
    Identity,
    /// The paper's pooled map, fixed: `p = 0.83 pred + 0.0714` (no parameter).
    Paper,
    /// The paper's form, fitted: `p = a + b pred`.
    Linear,
    /// Logistic recalibration: `logit p = α + β logit(pred)`.
    Logistic,
    /// With the vegetation around relative to the object: `logit p = α + β logit(pred)
    /// + γ ln(1 + Hv/Ho)`.
    LogisticHv,
    /// One intercept per class: `logit p = α_c + β logit(pred)`.
    LogisticClass,
    /// One intercept per class, with the vegetation around: `logit p = α_c + β
    /// logit(pred) + γ ln(1 + Hv/Ho)`.
    LogisticClassHv,
}

impl Form {
    /// Every form, baselines first.
    pub const ALL: [Form; 7] = [
        Form::Identity,
        Form::Paper,
        Form::Linear,
        Form::Logistic,
        Form::LogisticHv,
        Form::LogisticClass,
        Form::LogisticClassHv,
    ];

    /// Standard deviation of the weak normal prior on every parameter (centred on
    /// [`Form::start`], the map as it is): 5 on the logit scale. It changes nothing where
    /// the data speak and keeps a fit finite where a small sample would let a
    /// coefficient run off (a class whose items were all found, outcomes separated by
    /// Hv).
    pub fn prior_sd(self, _j: usize) -> f64 {
        5.0
    }

    /// Whether the form reads Hv.
    pub fn uses_hv(self) -> bool {
        matches!(self, Form::LogisticHv | Form::LogisticClassHv)
    }

    /// Whether the form has parameters to fit.
    pub fn is_fitted(self) -> bool {
        !matches!(self, Form::Identity | Form::Paper)
    }

    /// The form's name, as written in model files.
    pub fn name(self) -> &'static str {
        match self {
            Form::Identity => "identity",
            Form::Paper => "paper",
            Form::Linear => "linear",
            Form::Logistic => "logistic",
            Form::LogisticHv => "logistic_hv",
            Form::LogisticClass => "logistic_class",
            Form::LogisticClassHv => "logistic_class_hv",
        }
    }

    /// The formula, in words a reader can check.
    pub fn formula(self) -> &'static str {
        match self {
            Form::Identity => "p = pred",
            Form::Paper => "p = 0.83 pred + 0.0714",
            Form::Linear => "p = a + b pred",
            Form::Logistic => "logit p = alpha + beta logit(pred)",
            Form::LogisticHv => "logit p = alpha + beta logit(pred) + gamma ln(1 + Hv/Ho)",
            Form::LogisticClass => "logit p = alpha_class + beta logit(pred)",
            Form::LogisticClassHv => {
                "logit p = alpha_class + beta logit(pred) + gamma ln(1 + Hv/Ho)"
            }
        }
    }

    /// Parameter names, in the order of the coefficient vector (`n_classes` is used by
    /// [`Form::LogisticClass`] only).
    pub fn parameter_names(self, classes: &[String]) -> Vec<String> {
        match self {
            Form::Identity | Form::Paper => vec![],
            Form::Linear => vec!["a".into(), "b".into()],
            Form::Logistic => vec!["alpha".into(), "beta".into()],
            Form::LogisticHv => vec!["alpha".into(), "beta".into(), "gamma".into()],
            Form::LogisticClass => std::iter::once("beta".to_string())
                .chain(classes.iter().map(|c| format!("alpha[{c}]")))
                .collect(),
            Form::LogisticClassHv => ["beta".to_string(), "gamma".to_string()]
                .into_iter()
                .chain(classes.iter().map(|c| format!("alpha[{c}]")))
                .collect(),
        }
    }

    /// How many parameters, for `n_classes` classes.
    pub fn n_params(self, n_classes: usize) -> usize {
        match self {
            Form::Identity | Form::Paper => 0,
            Form::Linear | Form::Logistic => 2,
            Form::LogisticHv => 3,
            Form::LogisticClass => 1 + n_classes,
            Form::LogisticClassHv => 2 + n_classes,
        }
    }

    /// Where the fit starts: the parameters under which the form equals the map as it is.
    pub fn start(self, n_classes: usize) -> Vec<f64> {
        match self {
            Form::Identity | Form::Paper => vec![],
            Form::Linear => vec![0.0, 1.0],
            Form::Logistic => vec![0.0, 1.0],
            Form::LogisticHv => vec![0.0, 1.0, 0.0],
            Form::LogisticClass => {
                let mut v = vec![1.0];
                v.extend(std::iter::repeat_n(0.0, n_classes));
                v
            }
            Form::LogisticClassHv => {
                let mut v = vec![1.0, 0.0];
                v.extend(std::iter::repeat_n(0.0, n_classes));
                v
            }
        }
    }

    /// The linear predictor `η = logit p` for a unit, and, when `grad` is given, its
    /// gradient with respect to `theta`.
    pub fn eta(self, theta: &[f64], u: &Unit, grad: Option<&mut [f64]>) -> f64 {
        self.eta_at(theta, u.predicted, u.log_hv_ratio, u.class, grad)
    }

    /// As [`Form::eta`], for a prediction, an Hv and a class index.
    pub fn eta_at(
        self,
        theta: &[f64],
        predicted: f64,
        log_hv_ratio: f64,
        class: usize,
        grad: Option<&mut [f64]>,
    ) -> f64 {
        self.eta_of(
            theta,
            &Covariates::new(predicted, log_hv_ratio),
            class,
            grad,
        )
    }

    /// As [`Form::eta_at`], for covariates prepared once (what a calibration's draws
    /// read at one place, each with its own θ).
    pub fn eta_of(
        self,
        theta: &[f64],
        c: &Covariates,
        class: usize,
        grad: Option<&mut [f64]>,
    ) -> f64 {
        let (pred, l) = (c.pred, c.logit);
        match self {
            Form::Identity => l,
            Form::Paper => logit(clamp_pred(PAPER_INTERCEPT + PAPER_SLOPE * pred)),
            Form::Linear => {
                let q = theta[0] + theta[1] * pred;
                let qc = clamp_pred(q);
                if let Some(g) = grad {
                    let d = if q == qc {
                        1.0 / (qc * (1.0 - qc))
                    } else {
                        0.0
                    };
                    g[0] = d;
                    g[1] = d * pred;
                }
                logit(qc)
            }
            Form::Logistic => {
                if let Some(g) = grad {
                    g[0] = 1.0;
                    g[1] = l;
                }
                theta[0] + theta[1] * l
            }
            Form::LogisticHv => {
                let h = c.hv;
                if let Some(g) = grad {
                    g[0] = 1.0;
                    g[1] = l;
                    g[2] = h;
                }
                theta[0] + theta[1] * l + theta[2] * h
            }
            Form::LogisticClass | Form::LogisticClassHv => {
                // Slopes first (β, and γ with Hv), then one intercept per class; a class
                // without an intercept of its own (absent from the field data) takes the
                // mean of the others.
                let slopes = if self == Form::LogisticClassHv { 2 } else { 1 };
                let h = c.hv;
                let n = theta.len() - slopes;
                if let Some(g) = grad {
                    g.iter_mut().for_each(|v| *v = 0.0);
                    g[0] = l;
                    if slopes == 2 {
                        g[1] = h;
                    }
                    if class < n {
                        g[slopes + class] = 1.0;
                    } else {
                        g[slopes..].iter_mut().for_each(|v| *v = 1.0 / n as f64);
                    }
                }
                let alpha = if class < n {
                    theta[slopes + class]
                } else {
                    theta[slopes..].iter().sum::<f64>() / n as f64
                };
                let hv_term = if slopes == 2 { theta[1] * h } else { 0.0 };
                theta[0] * l + hv_term + alpha
            }
        }
    }
}

/// A place's covariates as every form reads them: the prediction taken into `[PRED_EPS,
/// 1 − PRED_EPS]`, its logit, and the Hv ratio ([`log_hv_ratio`]; 0 where unknown).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Covariates {
    /// The prediction, clamped.
    pub pred: f64,
    /// Its logit.
    pub logit: f64,
    /// The Hv ratio, 0 where unknown.
    pub hv: f64,
}

impl Covariates {
    /// The covariates of a prediction and an Hv ratio (NaN: unknown).
    pub fn new(predicted: f64, log_hv_ratio: f64) -> Covariates {
        let pred = clamp_pred(predicted);
        Covariates {
            pred,
            logit: logit(pred),
            hv: if log_hv_ratio.is_finite() {
                log_hv_ratio
            } else {
                0.0
            },
        }
    }
}

/// The vegetation around an item relative to the item: `ln(1 + Hv / Ho)` for Hv the
/// median Hv of the cells around it, Ho its height. Near 0 on bare ground whatever the
/// object (where every object is seen alike), about 0.7 where the vegetation is as tall
/// as the object, growing slowly beyond (2.1 in flowers seven times its height). NaN
/// stays NaN. Every calibration with Hv reads it through this one function.
pub fn log_hv_ratio(hv_m: f64, height_m: f64) -> f64 {
    (hv_m.max(0.0) / height_m).ln_1p()
}

/// A prediction taken into `[PRED_EPS, 1 − PRED_EPS]` (NaN stays NaN).
pub fn clamp_pred(p: f64) -> f64 {
    p.clamp(PRED_EPS, 1.0 - PRED_EPS)
}

/// `ln(p / (1 − p))`.
pub fn logit(p: f64) -> f64 {
    (p / (1.0 - p)).ln()
}

/// `1 / (1 + e^−x)`, without overflow.
pub fn expit(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + (-x).exp())
    } else {
        let e = x.exp();
        e / (1.0 + e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(pred: f64, hv: f64, class: usize) -> Unit {
        Unit {
            site: 0,
            class,
            predicted: pred,
            log_hv_ratio: hv,
            found: 1.0,
            present: 1.0,
        }
    }

    #[test]
    fn every_fitted_form_starts_at_the_map() {
        for form in [
            Form::Linear,
            Form::Logistic,
            Form::LogisticHv,
            Form::LogisticClass,
            Form::LogisticClassHv,
        ] {
            let theta = form.start(3);
            assert_eq!(theta.len(), form.n_params(3));
            for pred in [0.05, 0.4, 0.9, 0.99] {
                let e = form.eta(&theta, &unit(pred, 0.1, 2), None);
                assert!((expit(e) - pred).abs() < 1e-12, "{form:?} {pred}");
            }
        }
        let paper = Form::Paper.eta(&[], &unit(0.5, 0.0, 0), None);
        assert!((expit(paper) - (0.0714 + 0.83 * 0.5)).abs() < 1e-12);
    }

    #[test]
    fn gradients_match_finite_differences() {
        for form in [
            Form::Linear,
            Form::Logistic,
            Form::LogisticHv,
            Form::LogisticClass,
            Form::LogisticClassHv,
        ] {
            let mut theta = form.start(2);
            for (k, t) in theta.iter_mut().enumerate() {
                *t += 0.1 * (k as f64 + 1.0) * if k % 2 == 0 { 1.0 } else { -0.5 };
            }
            if form == Form::Linear {
                theta = vec![0.05, 0.8];
            }
            let u = unit(0.6, 0.12, 1);
            let mut g = vec![0.0; theta.len()];
            form.eta(&theta, &u, Some(&mut g));
            for k in 0..theta.len() {
                let h = 1e-6;
                let mut up = theta.clone();
                up[k] += h;
                let mut dn = theta.clone();
                dn[k] -= h;
                let fd = (form.eta(&up, &u, None) - form.eta(&dn, &u, None)) / (2.0 * h);
                assert!(
                    (fd - g[k]).abs() < 1e-5 * (1.0 + fd.abs()),
                    "{form:?} θ{k}: {fd} vs {}",
                    g[k]
                );
            }
        }
    }

    #[test]
    fn expit_and_logit_invert_and_stay_finite() {
        for x in [-800.0, -30.0, -1.0, 0.0, 2.5, 40.0, 800.0] {
            let p = expit(x);
            assert!((0.0..=1.0).contains(&p));
            if x.abs() < 30.0 {
                assert!((logit(p) - x).abs() < 1e-9);
            }
        }
        assert_eq!(clamp_pred(0.0), PRED_EPS);
        assert_eq!(clamp_pred(1.0), 1.0 - PRED_EPS);
    }
}
