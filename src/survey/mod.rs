//! The statistics of a survey: what the detector found, how well each zone could be
//! seen, and what was probably missed (Baur et al. 2024 §3.2, §4.5; DOMAIN.md "What was
//! missed", "Field recall versus prediction", "Table 1").
//!
//! Everything here is pure computation on slices, iterators and `ArrayView2` bands:
//! - [`coverage`]: exact fractional pixel coverage of a zone polygon and the zone's
//!   area-weighted band statistics (D̄ and the Table 1 columns);
//! - [`sample`]: a band's value at a point and its mean over a box footprint;
//! - [`describe`]: mean, std, p05, p95 of a set of values;
//! - [`estimate`]: Horvitz–Thompson and per-area estimates of the missed count and the
//!   95 % upper bound on the number present;
//! - [`zone`]: one zone's estimates together, and the clearance priority order;
//! - [`matching`]: one-to-one matching of detections to ground truth, TP/FP/FN;
//! - [`qa`]: field recall against predicted detectability (rolling means, linear fit);
//! - [`calibration`]: reliability bins, Wilson intervals, ECE and Brier score;
//! - [`remaining`]: what remains in each zone (a Gamma–Poisson model across zones,
//!   nothing found weighed by how well the ground could be seen), and the clearance
//!   order on it;
//! - [`site_total`]: the whole site's remaining as the sum of its zones and the ground
//!   outside them.

pub mod calibrated;
pub mod calibration;
pub mod coverage;
pub mod describe;
pub mod estimate;
pub mod field_qa;
pub mod matching;
pub mod qa;
pub mod remaining;
pub mod sample;
pub mod site;
pub mod site_total;
pub mod zone;
