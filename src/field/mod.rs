//! Field calibration: truth from QA sites corrects the detectability map (issue 11).
//!
//! The map predicts a detectability `pred` for every item; in the field the detector
//! finds fewer or more (Baur et al. 2024, Fig. 12: observed = 0.83 × predicted + 7 %;
//! Table 1 by environment). Pooled over sites, the probability that an item present is
//! found is modelled as `found ~ Bernoulli(expit(η(θ, x) + u_site))`, `u_site ~ N(0,
//! τ²)`, where η is one of the [`Form`]s (the paper's linear map, a logistic
//! recalibration on logit(pred), one with Hv, one with class intercepts) and `u_site`
//! the site's own departure (light, blur, SfM, vegetation type).
//!
//! - [`likelihood`]: the marginal likelihood, integrated over each site's effect by
//!   adaptive Gauss–Hermite quadrature ([`quadrature`]);
//! - [`fit`]: maximum likelihood for θ and τ;
//! - [`select`]: the form chosen by cross-validation leaving whole sites out;
//! - [`refit`]: the fits without one site, by one checked Newton step from the fit of
//!   all the data rather than from scratch, so that the work grows with the number of
//!   sites and not its square;
//! - [`posterior`]: τ on a grid (half-normal prior, profile likelihood, Laplace volume)
//!   and seeded draws of (θ, u) for a new site, which carry into every interval the
//!   uncertainty of the parameters and the spread between sites;
//! - [`zone_spread`]: how far a site's zones depart from its curve (`τ_zone`), from the
//!   zones the QA reports record, carried into every zone's draws;
//! - [`precision`]: the probability that a detection is real, by its score, so that
//!   false positives do not count as finds;
//! - [`calibration`]: the fitted calibration as a model file keeps it;
//! - [`table1`]: the paper's Table 1, the pooled evidence every report can cite;
//! - [`validate`]: each site left out in turn, its count of items estimated from the
//!   others' calibration and compared with the count known.
//!
//! [`run`] is the whole `clearsight calibrate --field | --field-table` command: a
//! [`request::FieldCalibrationRequest`] in, the truth of the QA sites pooled ([`pool`]),
//! the calibration fitted and a model file (and page) written.
//!
//! Aggregated rows (found of present per site or environment) are the same likelihood
//! in binomial form: a [`Unit`] has `present ≥ 1`.

pub mod calibration;
pub mod fit;
pub mod form;
pub mod likelihood;
pub mod pool;
pub mod posterior;
pub mod precision;
pub mod quadrature;
pub mod refit;
pub mod request;
pub mod run;
pub mod select;
pub mod settings;
pub mod table1;
pub mod validate;
pub mod zone_spread;

pub use calibration::{fit_calibration, FieldCalibration};
pub use form::Form;
pub use likelihood::Data;

/// Outcomes at one place: `found` of `present` items at a prediction.
#[derive(Debug, Clone, PartialEq)]
pub struct Unit {
    /// Site index.
    pub site: usize,
    /// Class index (into the calibration's class list).
    pub class: usize,
    /// The map's predicted detectability for the item's class, 0–1.
    pub predicted: f64,
    /// The vegetation around the item relative to its height,
    /// [`form::log_hv_ratio`] of the median Hv of the eight cells around it (or a row's
    /// mean Hv) and the object's height; NaN when unknown. Detection fails where
    /// vegetation outgrows the object, and a DSM that misses thin grass in Fcover still
    /// shows it in Hv.
    pub log_hv_ratio: f64,
    /// Items found.
    pub found: f64,
    /// Items present (1 for one item).
    pub present: f64,
}

impl Unit {
    /// An aggregated row: `found` of `present` items of class `class` at site `site`,
    /// with the row's mean prediction and mean Hv (metres) for objects `height_m` tall
    /// (the class's height).
    pub fn aggregated(
        site: usize,
        class: usize,
        predicted: f64,
        hv_m: f64,
        height_m: f64,
        found: u32,
        present: u32,
    ) -> Unit {
        Unit {
            site,
            class,
            predicted,
            log_hv_ratio: form::log_hv_ratio(hv_m, height_m),
            found: found as f64,
            present: present as f64,
        }
    }
}

/// Why no field calibration can be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FieldError {
    /// No item with a prediction.
    #[error("no reference item with a predicted detectability: nothing to calibrate on")]
    Empty,
    /// Every item found, or none.
    #[error("all {n} reference items were {}: the field recall cannot be told from the prediction; add sites or items where the detector {}", if *found { "found" } else { "missed" }, if *found { "misses some (more vegetation)" } else { "finds some (less vegetation)" })]
    AllSame {
        /// Whether all were found.
        found: bool,
        /// How many.
        n: usize,
    },
    /// The outcomes are separated by the covariates: the likelihood has no maximum.
    #[error("the {form} calibration diverges: found and missed items are perfectly separated by their predicted detectability, so no finite calibration fits; add reference items where the prediction is between the found and the missed ones")]
    Separated {
        /// The form.
        form: &'static str,
    },
    /// Newton's method made no progress.
    #[error("the {form} calibration did not converge")]
    NoConvergence {
        /// The form.
        form: &'static str,
    },
    /// A parameter is not determined by the data.
    #[error(
        "the {form} calibration has a parameter the data do not determine (singular information)"
    )]
    Singular {
        /// The form.
        form: &'static str,
    },
    /// No fitted form could be scored.
    #[error("no calibration form could be fitted to these data")]
    NothingFits,
    /// No detection on the QA sites matched a reference item.
    #[error("none of the {n} detections on the QA sites matched a reference item: the detections and the truth do not belong together (check their CRS and --match-distance)")]
    NoRealDetection {
        /// Detections.
        n: usize,
    },
}
