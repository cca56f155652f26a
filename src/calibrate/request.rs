//! What a recall-curve calibration is asked for: the typed request [`CalibrateRequest`]
//! that [`super::run::run`] carries out, and the fit it writes ([`FitMethod`]).

use std::path::PathBuf;

use crate::units::Length;

/// Which fit goes into the model file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FitMethod {
    /// Maximum-likelihood logistic fit on the raw 0/1 outcomes.
    #[default]
    Mle,
    /// The paper's least squares on 1 % bin means.
    Binned,
}

impl FitMethod {
    /// Its name in the model's provenance (`mle`, `binned`).
    pub fn name(self) -> &'static str {
        match self {
            FitMethod::Mle => "mle",
            FitMethod::Binned => "binned",
        }
    }

    /// What it does, as the model's provenance says it.
    pub fn note(self) -> &'static str {
        match self {
            FitMethod::Mle => "maximum-likelihood logistic regression on the raw 0/1 outcomes (Newton's method), logit = k*F - k*X0",
            FitMethod::Binned => "paper's least squares (Levenberg-Marquardt) of the sigmoid on mean detection per 1 % occlusion bin",
        }
    }

    /// The fit in a sentence: `maximum-likelihood`, `binned least-squares`.
    pub fn label(self) -> &'static str {
        match self {
            FitMethod::Mle => "maximum-likelihood",
            FitMethod::Binned => "binned least-squares",
        }
    }
}

/// A detector's results on occluded images to fit a recall curve to, and the model
/// file to write, as the command line gives them.
#[derive(Debug, Clone)]
pub struct CalibrateRequest {
    /// Detector results (CSV): occlusion_pct and detected per image.
    pub results: PathBuf,
    /// occlusion.csv from `clearsight occlude`, joined on the results' file column.
    pub occlusion: Option<PathBuf>,
    /// The class to fit (and to name in the model); `None`: the results' one class.
    pub class: Option<String>,
    /// The object's height; `None`: 2 cm (PFM-1).
    pub height: Option<Length>,
    /// The detector's description in the model; `None`: one naming the results.
    pub detector: Option<String>,
    /// Which fit the model gets.
    pub method: FitMethod,
    /// The model file to write (TOML).
    pub output: PathBuf,
    /// An HTML plot of the fits to write too.
    pub plot: Option<PathBuf>,
    /// Replace outputs that exist.
    pub force: bool,
}

impl CalibrateRequest {
    /// The files it writes: the model, then the plot.
    pub fn outputs(&self) -> Vec<PathBuf> {
        std::iter::once(self.output.clone())
            .chain(self.plot.clone())
            .collect()
    }
}
