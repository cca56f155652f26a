//! Where the report goes: the output folder (a bag's data/), the files it will write
//! there, and the check that none of them is an input or, without `force`, exists.

use std::path::PathBuf;

use crate::io::evidence::bagit::TAG_FILES;
use crate::io::evidence::pdf::find_chromium;
use crate::io::targets::check_targets;
use crate::{Error, Result};

use super::request::{Layout, ReportRequest};
use super::stale;

/// The output folder and what the report writes in it.
pub(super) struct Output {
    /// Where the outputs go: the requested folder, or a bag's data/.
    pub folder: PathBuf,
    /// The bag's root, with [`Layout::BagIt`].
    pub bag_root: Option<PathBuf>,
    /// The files written in `folder`.
    pub names: Vec<&'static str>,
}

impl Output {
    /// The outputs of `req`, checked before any work starts.
    ///
    /// # Errors
    /// No Chromium for a PDF; an earlier bag's stray files; an output that is an input
    /// or exists (without `force`).
    pub(super) fn of(req: &ReportRequest) -> Result<Output> {
        let (folder, bag_root) = match req.layout {
            Layout::BagIt => (req.output.join("data"), Some(req.output.clone())),
            Layout::Plain => (req.output.clone(), None),
        };
        if req.pdf {
            find_chromium(&folder.join("report.pdf"))?;
        }
        let out = Output {
            names: output_names(req),
            folder,
            bag_root,
        };
        out.check(req)?;
        Ok(out)
    }

    /// Refuses outputs that would write over an input or an existing file (without
    /// `force`), and a bag's data/ holding files this run would not rewrite.
    fn check(&self, req: &ReportRequest) -> Result<()> {
        let mut targets: Vec<PathBuf> = self.names.iter().map(|n| self.folder.join(n)).collect();
        if self.bag_root.is_some() && self.folder.is_dir() {
            self.refuse_strays(req.force)?;
        }
        if let Some(root) = &self.bag_root {
            targets.extend(TAG_FILES.iter().map(|n| root.join(n)));
        }
        let targets: Vec<&std::path::Path> = targets.iter().map(PathBuf::as_path).collect();
        check_targets(&req.input_files(), &targets, req.force)
    }

    /// A file of an earlier bag that this run does not write would stay in data/,
    /// outside the new manifests: the bag would not validate.
    fn refuse_strays(&self, force: bool) -> Result<()> {
        let stray: Vec<String> = std::fs::read_dir(&self.folder)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| !self.names.iter().any(|o| o == n))
            // An earlier report's own file that this run does not rewrite goes with force.
            .filter(|n| !(force && stale::may_write(n)))
            .collect();
        if stray.is_empty() {
            return Ok(());
        }
        Err(Error::Refused(format!(
            "{}: holds files this report would not rewrite ({}); give --bagit a new folder, or remove them, so that the bag lists exactly its payload",
            self.folder.display(),
            stray.join(", ")
        )))
    }
}

/// The files a report writes in its output folder.
fn output_names(req: &ReportRequest) -> Vec<&'static str> {
    let mut v = vec![
        "report.html",
        "summary.json",
        "zones.geojson",
        "zones.csv",
        "detections.geojson",
        "report.gpkg",
    ];
    if req.truth.is_some() {
        v.push("truth.geojson");
    }
    if req.dsm().is_some() {
        v.push("detectability.tif");
        v.push("detectability.qml");
    }
    v.push("report.qgz");
    if req.pdf {
        v.push("report.pdf");
    }
    v.push("manifest.json");
    if req.signing.is_some() {
        v.push("manifest.json.minisig");
    }
    v
}
