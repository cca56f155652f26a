//! What a report's caller provides ([`Host`]: where progress goes) and gets back
//! ([`ReportOutputs`]: what was written, the warnings).

use std::path::PathBuf;

use crate::progress::Progress;

/// Where a report's progress goes: lines for a person and, while a map is made from a
/// DSM ([`super::MapSource::Dsm`]), its stages and notes. By default, nowhere.
pub trait Host {
    /// A line of progress for a person (what an import read and merged).
    fn progress(&self, _line: &str) {}

    /// Where the progress of making the detectability map from a DSM goes (its tiles
    /// done, its notes on the DSM's CRS and units).
    fn map_progress(&self) -> Box<dyn Progress + '_> {
        Box::new(crate::progress::Silent)
    }
}

/// A [`Host`] that drops all progress.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Host for Silent {}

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
