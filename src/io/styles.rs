//! Styles beside the data: a `.qml` next to a GeoTIFF (QGIS loads `NAME.qml` with
//! `NAME.tif`), and a QGIS project zipped as a `.qgz`. Both are staged, to be committed
//! with the rest of a run's outputs.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::atomic::{stage, PendingFile};
use crate::style::Style;

/// Where QGIS looks for a file's default style: the same name with `.qml` for its
/// extension (`detectability.tif` → `detectability.qml`).
pub fn sidecar_path(data: &Path) -> PathBuf {
    data.with_extension("qml")
}

/// Stages the `.qml` sidecar of `data` holding `style`.
///
/// # Errors
/// When the sidecar cannot be written.
pub fn stage_sidecar(data: &Path, style: &Style) -> Result<PendingFile> {
    stage(&sidecar_path(data), style.qml().as_bytes())
}

/// A QGIS project as a `.qgz`: a zip holding the project XML as `NAME.qgs` (`NAME` the
/// `.qgz`'s own), deflated, with a fixed time so that the same project gives the same
/// bytes.
///
/// # Errors
/// [`Error::Write`] when the zip cannot be made (only on allocation failure).
pub fn qgz_bytes(target: &Path, qgs: &str) -> Result<Vec<u8>> {
    let werr = |e: &dyn std::fmt::Display| Error::Write {
        path: target.to_path_buf(),
        message: format!("zipping the project: {e}"),
    };
    let stem = target
        .file_stem()
        .map_or_else(|| "project".into(), |s| s.to_string_lossy().into_owned());
    let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    zip.start_file(format!("{stem}.qgs"), options)
        .map_err(|e| werr(&e))?;
    zip.write_all(qgs.as_bytes()).map_err(|e| werr(&e))?;
    let cursor = zip.finish().map_err(|e| werr(&e))?;
    Ok(cursor.into_inner())
}

/// Stages the project `qgs` as the `.qgz` at `target`.
///
/// # Errors
/// When it cannot be zipped or written.
pub fn stage_qgz(target: &Path, qgs: &str) -> Result<PendingFile> {
    stage(target, &qgz_bytes(target, qgs)?)
}

/// A data source as the project names it: relative to the project's folder
/// (`./report.gpkg`, `../site/ortho.tif`), else absolute when no relative path leads
/// there (another drive).
pub fn project_relative(project_dir: &Path, data: &Path) -> String {
    let abs = |p: &Path| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    let (dir, data) = (abs(project_dir), abs(data));
    match pathdiff::diff_paths(&data, &dir) {
        Some(rel) if !rel.starts_with("..") => format!("./{}", rel.to_string_lossy()),
        Some(rel) => rel.to_string_lossy().into_owned(),
        None => data.to_string_lossy().into_owned(),
    }
    .replace('\\', "/")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sidecars_take_the_data_name() {
        assert_eq!(
            sidecar_path(Path::new("out/site.v2.tif")),
            Path::new("out/site.v2.qml")
        );
        assert_eq!(
            sidecar_path(Path::new("forecast.tif")),
            Path::new("forecast.qml")
        );
    }

    #[test]
    fn the_project_zip_holds_the_project_and_is_repeatable() {
        let target = Path::new("out/report.qgz");
        let a = qgz_bytes(target, "<qgis/>").unwrap();
        assert_eq!(a, qgz_bytes(target, "<qgis/>").unwrap());
        let mut z = zip::ZipArchive::new(std::io::Cursor::new(a)).unwrap();
        assert_eq!(z.len(), 1);
        let mut f = z.by_index(0).unwrap();
        assert_eq!(f.name(), "report.qgs");
        let mut text = String::new();
        std::io::Read::read_to_string(&mut f, &mut text).unwrap();
        assert_eq!(text, "<qgis/>");
    }

    #[test]
    fn sources_are_relative_to_the_project() {
        assert_eq!(
            project_relative(Path::new("/a/out"), Path::new("/a/out/report.gpkg")),
            "./report.gpkg"
        );
        assert_eq!(
            project_relative(Path::new("/a/out"), Path::new("/a/site/ortho.tif")),
            "../site/ortho.tif"
        );
    }
}
