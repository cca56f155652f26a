//! What an earlier report left in the output folder that this run does not write again
//! (a PDF, truth.geojson, detectability.tif and its style, a bag's tag files and data/ when the new
//! run is no bag, or the plain layout's files when it is one): removed after the new
//! outputs are committed, with `--force`, so that the folder holds one run's outputs
//! and nothing its manifest does not list. The signature is the bundle's to remove
//! ([`crate::io::evidence::bundle`]). Only names a report writes are touched.

use std::path::{Path, PathBuf};

use crate::error::Context;
use crate::{Error, Result};

/// Every file `report` may write in its output folder (or a bag's data/).
pub const MAY_WRITE: [&str; 13] = [
    "report.html",
    "summary.json",
    "zones.geojson",
    "zones.csv",
    "detections.geojson",
    "report.gpkg",
    "truth.geojson",
    "detectability.tif",
    "detectability.qml",
    "report.qgz",
    "report.pdf",
    "manifest.json",
    "manifest.json.minisig",
];

/// Whether `name` is a file some report writes.
pub(super) fn may_write(name: &str) -> bool {
    MAY_WRITE.contains(&name)
}

/// The earlier run's files that this run (writing `written` into `output`, a bag's
/// data/ when `bag_root` is given) does not replace.
pub(super) fn stale_files(
    output: &Path,
    bag_root: Option<&Path>,
    written: &[&str],
) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = MAY_WRITE
        .iter()
        .filter(|n| !written.contains(n))
        .map(|n| output.join(n))
        .collect();
    match bag_root {
        // The plain layout's outputs at the bag's root.
        Some(root) => v.extend(MAY_WRITE.iter().map(|n| root.join(n))),
        // An earlier bag: its tag files and its data/.
        None => {
            v.extend(
                crate::io::evidence::bagit::TAG_FILES
                    .iter()
                    .map(|n| output.join(n)),
            );
            v.extend(MAY_WRITE.iter().map(|n| output.join("data").join(n)));
        }
    }
    v.retain(|p| p.is_file());
    v
}

/// Removes [`stale_files`] (and an earlier bag's data/ once empty); returns what it
/// removed, relative to the output folder.
///
/// # Errors
/// A file that cannot be removed, named with the fix.
pub(super) fn remove_stale(
    output: &Path,
    bag_root: Option<&Path>,
    written: &[&str],
) -> Result<Vec<String>> {
    let base = bag_root.unwrap_or(output);
    let mut removed = Vec::new();
    for f in stale_files(output, bag_root, written) {
        std::fs::remove_file(&f)
            .map_err(|e| Error::Refused(e.to_string()))
            .with_context(|| format!(
                "{}: cannot remove this file of the earlier run, which this run does not write again; remove it by hand, or its folder mixes two runs",
                f.display()
            ))?;
        let shown = f.strip_prefix(base).unwrap_or(&f);
        removed.push(shown.display().to_string());
    }
    if bag_root.is_none() {
        let _ = std::fs::remove_dir(output.join("data"));
    }
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_files_a_report_writes_and_this_run_does_not_are_stale() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        for n in ["report.pdf", "report.html", "notes.txt", "bagit.txt"] {
            std::fs::write(d.join(n), "x").unwrap();
        }
        std::fs::create_dir(d.join("data")).unwrap();
        std::fs::write(d.join("data/summary.json"), "{}").unwrap();
        let mut stale: Vec<String> = stale_files(d, None, &["report.html", "manifest.json"])
            .iter()
            .map(|p| p.strip_prefix(d).unwrap().display().to_string())
            .collect();
        stale.sort();
        assert_eq!(stale, ["bagit.txt", "data/summary.json", "report.pdf"]);
        let removed = remove_stale(d, None, &["report.html"]).unwrap();
        assert_eq!(removed.len(), 3);
        assert!(d.join("notes.txt").is_file() && d.join("report.html").is_file());
        assert!(!d.join("data").exists());
    }
}
