//! `summary.json` of a report: every figure of the run, machine-readable, as one typed
//! document (docs/commands.md, "summary.json"), so that its fields are named and ordered in one
//! place rather than assembled by hand where the files are written.

use serde::Serialize;

use crate::field::calibration::FieldCalibration;
use crate::field::settings::MapSettings;
use crate::geometry::grid::Grid;
use crate::import::ImportStats;
use crate::model::RecallModel;
use crate::report::geojson::Entries;
use crate::survey::field_qa::QaResult;
use crate::survey::site::{CalibrationSource, SiteParams};

/// One input file: what it was given as, where, and its SHA-256.
#[derive(Debug, Clone, Serialize)]
pub struct InputDigest<'a> {
    /// The flag or role it was given as (`dsm`, `detections`, …).
    pub role: &'a str,
    /// Its path as given.
    pub path: &'a str,
    /// Its SHA-256, hex.
    pub sha256: &'a str,
}

/// The field calibration a report used, with the draws it took of it.
#[derive(Debug, Clone, Serialize)]
pub struct FieldCalibrationUsed<'a> {
    /// The chosen form.
    pub method: &'a crate::field::Form,
    /// Its formula.
    pub formula: &'a str,
    /// Its parameters' names.
    pub parameters: &'a [String],
    /// Their fitted values.
    pub coefficients: &'a [f64],
    /// Their covariance.
    pub covariance: &'a [Vec<f64>],
    /// The between-site spread τ.
    pub tau: f64,
    /// Its 95 % interval.
    pub tau_ci95: [f64; 2],
    /// The spread between the zones of a site (0: not estimated).
    pub tau_zone: f64,
    /// The QA zones it was estimated from.
    pub tau_zone_from: usize,
    /// QA sites fitted.
    pub sites: usize,
    /// Reference items over them.
    pub items: usize,
    /// Of which found.
    pub found: usize,
    /// How the form was chosen.
    pub selection_method: &'a str,
    /// Why this form.
    pub reason: &'a str,
    /// The QA report folders it was fitted on.
    pub bundles: &'a [crate::field::calibration::BundleRef],
    /// The fit's warnings.
    pub warnings: &'a [String],
    /// Draws of the calibration behind every calibrated figure.
    pub draws: usize,
}

impl<'a> FieldCalibrationUsed<'a> {
    /// `c` as used with `draws` draws.
    pub fn of(c: &'a FieldCalibration, draws: usize) -> Self {
        FieldCalibrationUsed {
            method: &c.method,
            formula: &c.formula,
            parameters: &c.parameters,
            coefficients: &c.coefficients,
            covariance: &c.covariance,
            tau: c.tau,
            tau_ci95: c.tau_ci95,
            tau_zone: c.tau_zone,
            tau_zone_from: c.tau_zone_from,
            sites: c.sites,
            items: c.items,
            found: c.found,
            selection_method: &c.selection_method,
            reason: &c.reason,
            bundles: &c.bundles,
            warnings: &c.warnings,
            draws,
        }
    }
}

/// The raster the figures were computed on.
#[derive(Debug, Clone, Serialize)]
pub struct RasterSummary {
    /// Cells across.
    pub width: usize,
    /// Cells down.
    pub height: usize,
    /// Cell side, ground metres.
    pub cell_m: f64,
    /// σ of the high-pass it was made with, metres, when it records it.
    pub sigma_m: Option<f64>,
    /// Least valid share of a cell it was made with, when it records it.
    pub min_valid_frac: Option<f64>,
    /// Ground metres per unit of its CRS.
    pub ground_metres_per_unit: f64,
    /// GDAL's geotransform.
    pub geotransform: [f64; 6],
}

impl RasterSummary {
    /// The grid's and the map's settings.
    pub fn of(grid: &Grid, map: &MapSettings) -> Self {
        RasterSummary {
            width: grid.width,
            height: grid.height,
            cell_m: grid.pixel_size_m(),
            sigma_m: map.sigma_m,
            min_valid_frac: map.min_valid_frac,
            ground_metres_per_unit: grid.metres_per_unit,
            geotransform: grid.geotransform,
        }
    }
}

/// The whole document, in its fields' order.
#[derive(Debug, Clone, Serialize)]
pub struct ReportSummary<'a> {
    /// `clearsight`.
    pub tool: &'static str,
    /// The tool's version.
    pub version: &'static str,
    /// When the report was made (RFC 3339 UTC; `SOURCE_DATE_EPOCH` fixes it).
    pub generated: &'a str,
    /// The command line.
    pub command: &'a str,
    /// The site's name.
    pub site: &'a str,
    /// Every input file with its digest.
    pub inputs: Vec<InputDigest<'a>>,
    /// How detector outputs were imported (YOLO, COCO), when they were.
    pub detections_import: Option<&'a ImportStats>,
    /// Each vector input's CRS and why, in the order read.
    pub vector_crs: Entries<&'a str>,
    /// The analysis's parameters.
    pub parameters: &'a SiteParams,
    /// The recall model.
    pub model: &'a RecallModel,
    /// The model's field calibration, as used.
    pub field_calibration: Option<FieldCalibrationUsed<'a>>,
    /// The reference class.
    pub reference_class: &'a str,
    /// The raster.
    pub raster: RasterSummary,
    /// Every warning of the run.
    pub warnings: &'a [String],
    /// Detection counts.
    pub counts: &'a crate::survey::site::DetectionCounts,
    /// Which calibration weighs the finds.
    pub calibration: CalibrationSource,
    /// How the figures of what remains were made.
    pub remaining_model: &'a crate::survey::site::RemainingModel,
    /// The site's figures (the sum of its zones and the ground outside them).
    pub site_figures: &'a crate::survey::site::ZoneResult,
    /// The zones, in clearance order.
    pub zones: &'a [crate::survey::site::ZoneResult],
    /// The ground outside every zone, when there is some.
    pub outside_zones: Option<&'a crate::survey::site::ZoneResult>,
    /// The field QA, with `--truth`.
    pub qa: Option<&'a QaResult>,
}
