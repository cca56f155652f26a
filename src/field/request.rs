//! What a field calibration is asked for: the typed request
//! [`FieldCalibrationRequest`] that [`super::run::run`] carries out.

use std::path::{Path, PathBuf};

use crate::field::refit::Refits;

/// Where the field truth comes from.
#[derive(Debug, Clone)]
pub enum FieldTruth {
    /// Report folders made with `--truth`, one per QA site (their manifests are
    /// verified first).
    Reports(Vec<PathBuf>),
    /// An aggregated table (CSV, one row per site or environment:
    /// name,predicted,hv_m,found,present), e.g. the paper's Table 1.
    Table(PathBuf),
}

/// A field calibration's truth, base model and outputs, as the command line gives
/// them.
#[derive(Debug, Clone)]
pub struct FieldCalibrationRequest {
    /// The field truth.
    pub truth: FieldTruth,
    /// The base model the calibration belongs to; `None`: the reports' own model, or
    /// the paper's for a table.
    pub model: Option<PathBuf>,
    /// Draws behind the held-out check (at least 1000).
    pub draws: usize,
    /// How the held-out folds are fitted.
    pub refits: Refits,
    /// The model file to write (TOML).
    pub output: PathBuf,
    /// The calibration's page (HTML) to write too.
    pub plot: Option<PathBuf>,
    /// Replace outputs that exist.
    pub force: bool,
}

/// Fewest draws a held-out check takes.
pub const MIN_DRAWS: usize = 1000;

impl FieldCalibrationRequest {
    /// The files it writes: the model, then the page.
    pub fn outputs(&self) -> Vec<PathBuf> {
        std::iter::once(self.output.clone())
            .chain(self.plot.clone())
            .collect()
    }

    /// The files it reads, with the option that gave each: every report's manifest,
    /// summary and truth, or the table; the base model.
    pub fn inputs(&self) -> Vec<(&'static str, PathBuf)> {
        let mut inputs: Vec<(&'static str, PathBuf)> = match &self.truth {
            FieldTruth::Reports(dirs) => dirs
                .iter()
                .flat_map(|d| ["manifest.json", "summary.json", "truth.geojson"].map(|f| d.join(f)))
                .map(|p| ("--field", p))
                .collect(),
            FieldTruth::Table(t) => vec![("--field-table", t.clone())],
        };
        inputs.extend(
            self.model
                .as_deref()
                .map(|p| ("--model", Path::to_path_buf(p))),
        );
        inputs
    }
}
