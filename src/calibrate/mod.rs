//! Calibrating a detector's own recall curve (Baur et al. 2024, §2.2, §3.1, §4.2).
//!
//! The paper's curve belongs to one YOLOv8 model and one object (PFM-1). For another
//! detector or object, grow synthetic grass over images of the object
//! ([`occlusion`], with parameter ranges from [`params`]), run the detector on them, and
//! fit the sigmoid of Eq. 5 to the outcomes ([`fit`]): the paper's least squares on 1 %
//! bin means ([`binned`]) and a maximum-likelihood logistic fit with profile-likelihood
//! intervals ([`mle`]). [`plot`] draws both against the paper's curve.
//!
//! Everything here works on in-memory arrays and values; reading and writing images and
//! tables is in [`crate::io`], except [`occlude`], which writes a folder of occluded
//! images for a detector to run on, and [`run`], the whole `clearsight calibrate
//! --results` command: a [`request::CalibrateRequest`] in, a model file out.

pub mod binned;
pub mod fit;
pub mod mle;
pub mod occlude;
pub mod occlusion;
pub mod outcome;
pub mod params;
pub mod plot;
pub mod request;
pub mod run;

pub use fit::{calibrate, Calibration, FitError, Outcome};
