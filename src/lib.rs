//! # clearsight
//!
//! What a UAV mine detector could not see. From a photogrammetric Digital Surface Model
//! (DSM) clearsight maps how well the ground could be seen, and from a detector's boxes
//! it estimates how many mines were probably missed, following Baur, Dewey, Steinberg &
//! Nitsche (2024), *Modeling the Effect of Vegetation Coverage on UAV-Based Object
//! Detection*, Remote Sensing 16(12):2046.
//!
//! The pipeline:
//! 1. [`terrain`]: `veg = DSM − Gaussian(DSM, σ)`; per cell the 99th percentile of `veg`
//!    (Hv) and the share of pixels above the object height (Fcover); detectability =
//!    Recall(Fcover) through the detector's [`model::RecallCurve`].
//! 2. [`io`]: the only code that touches files (GDAL rasters, GeoJSON, atomic writes).
//! 3. [`survey`]: per zone, the area-weighted detectability D̄ and Table 1 statistics,
//!    the expected number of missed items (Horvitz–Thompson and per area), the 95 %
//!    upper bound and the clearance priority; with ground truth, detection matching,
//!    field recall against prediction and calibration (paper §3.2, §4.5).
//! 4. [`sim`]: a deterministic synthetic survey site for tests and demonstrations.
//! 5. [`calibrate`]: a detector's own recall curve: synthetic grass occlusion over
//!    images of the object (§2.2) and the sigmoid fitted to detection outcomes (§3.1).
//!
//! The command-line tool `clearsight` wraps these; see the README.
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod calibrate;
pub mod error;
pub mod field;
pub mod forecast;
pub mod geometry;
pub mod import;
pub mod io;
pub mod model;
pub mod programme;
pub mod report;
pub mod sim;
pub mod style;
pub mod survey;
pub mod terrain;
pub mod text;
pub mod timings;
pub mod units;

pub use error::{Error, Result};
