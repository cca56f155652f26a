//! What a report's caller provides ([`Host`]: progress lines, the map made from a
//! DSM) and gets back ([`ReportOutputs`]: what was written, the warnings).

use std::path::{Path, PathBuf};

use crate::io::atomic::PendingFile;
use crate::model::RecallModel;
use crate::{Error, Result};

use super::request::DsmMap;

/// What the caller provides a report with: somewhere for progress lines to go and,
/// for a map made from a DSM ([`super::MapSource::Dsm`]), the map's maker.
pub trait Host {
    /// A line of progress for a person (what an import read and merged).
    fn progress(&self, _line: &str) {}

    /// Makes the detectability map of `model`'s classes from `dsm`, staged at `output`
    /// (not committed: the report commits it with its other outputs).
    ///
    /// # Errors
    /// The map cannot be made; by default, always: give a map made earlier instead.
    fn make_map(&self, dsm: &DsmMap, _model: &RecallModel, _output: &Path) -> Result<MadeMap> {
        Err(Error::Refused(format!(
            "{}: this program makes no detectability map from a DSM; give a detectability raster made earlier (`clearsight detectability`)",
            dsm.dsm.display()
        )))
    }
}

/// A [`Host`] that drops progress lines and makes no map from a DSM.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Host for Silent {}

/// A detectability map made from a DSM by a [`Host`].
#[derive(Debug)]
pub struct MadeMap {
    /// The staged files, the raster first.
    pub files: Vec<PendingFile>,
    /// What making it noted (recorded with the report's warnings).
    pub notes: Vec<String>,
    /// The band of the reference class's detectability in the raster (from 1).
    pub reference_band: usize,
}

/// What a report wrote.
pub struct ReportOutputs {
    /// The folder the outputs are in (a bag's data/ with [`super::Layout::BagIt`]).
    pub folder: PathBuf,
    /// The files written there, by name.
    pub files: Vec<&'static str>,
    /// An earlier run's files that this one removed (with `force`), relative to the
    /// output folder.
    pub removed: Vec<String>,
    /// The warnings, as summary.json and report.html record them.
    pub warnings: Vec<String>,
    /// The zones the figures are given for.
    pub zones: usize,
    /// The inputs, analysis and pages the report was made from: a program that ends
    /// right after may leave them to the end of the process instead of freeing them.
    pub retained: Retained,
}

impl ReportOutputs {
    /// The HTML report.
    pub fn report(&self) -> PathBuf {
        self.folder.join("report.html")
    }
}

/// Values a report was made from, kept until dropped (see [`ReportOutputs::retained`]).
pub struct Retained(pub(super) Vec<Box<dyn std::any::Any>>);
