//! Survey projects as photogrammetry tools leave them. An OpenDroneMap / WebODM project
//! (a task's folder, or WebODM's "all assets" download unpacked) keeps its DSM at
//! `odm_dem/dsm.tif` and its orthomosaic at `odm_orthophoto/odm_orthophoto.tif`;
//! [`odm_project`] finds both. A folder given where a raster file belongs gets
//! [`folder_hint`]: which file inside to give. Metashape and Pix4D export GeoTIFFs the
//! user names, with world files and a `.prj` that [`crate::io::raster`] reads.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// Where ODM writes the DSM, relative to the project folder.
pub const ODM_DSM: &str = "odm_dem/dsm.tif";
/// Where ODM writes the orthomosaic, relative to the project folder.
pub const ODM_ORTHO: &str = "odm_orthophoto/odm_orthophoto.tif";

/// The rasters of an ODM project.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OdmProject {
    /// The DSM (`odm_dem/dsm.tif`).
    pub dsm: PathBuf,
    /// The orthomosaic (`odm_orthophoto/odm_orthophoto.tif`), when the project has one.
    pub ortho: Option<PathBuf>,
}

/// The DSM and orthomosaic of the ODM / WebODM project at `dir`.
///
/// # Errors
/// [`Error::Missing`] for a folder that does not exist; [`Error::Parameter`] naming
/// what is missing and the fix: not a folder, or a project without a DSM (ODM makes one
/// only when asked, `--dsm`).
pub fn odm_project(dir: &Path) -> Result<OdmProject> {
    if !dir.exists() {
        return Err(Error::Missing {
            path: dir.to_path_buf(),
        });
    }
    let bad = |problem: String| Error::parameter("--odm", dir.display(), problem);
    if !dir.is_dir() {
        return Err(bad(
            "is a file; give the ODM / WebODM project folder (the one holding odm_dem/ and odm_orthophoto/)".into(),
        ));
    }
    let dsm = dir.join(ODM_DSM);
    if !dsm.is_file() {
        let why = if dir.join("odm_dem").is_dir() {
            "its odm_dem/ holds no dsm.tif: ODM writes the DSM only when asked; re-run the task with the `dsm` option (ODM: `--dsm`; WebODM: tick \"dsm\"), or give a DSM with --dsm FILE".to_string()
        } else {
            format!(
                "holds no {ODM_DSM}, so it is not an ODM / WebODM project (or not a finished one); {}",
                folder_hint(dir)
            )
        };
        return Err(bad(why));
    }
    let ortho = Some(dir.join(ODM_ORTHO)).filter(|p| p.is_file());
    Ok(OdmProject { dsm, ortho })
}

/// What to give instead of the folder `dir` where a raster belongs: an ODM project's
/// DSM, else the folder's rasters (those named like a DSM first), else that it holds
/// none.
pub fn folder_hint(dir: &Path) -> String {
    if dir.join(ODM_DSM).is_file() {
        return format!(
            "it is an OpenDroneMap / WebODM project: give its DSM, {} (`report --odm {}` takes the DSM and the orthomosaic at once)",
            dir.join(ODM_DSM).display(),
            dir.display()
        );
    }
    let mut rasters = rasters_in(dir);
    if rasters.is_empty() {
        return "it holds no raster (.tif, .tiff, .vrt, .img) here or one folder down: give the DSM file itself".into();
    }
    rasters.sort_by_key(|p| (!looks_like_dsm(p), p.clone()));
    let shown: Vec<String> = rasters
        .iter()
        .take(5)
        .map(|p| p.display().to_string())
        .collect();
    let more = match rasters.len() {
        n if n > 5 => format!(" and {} more", n - 5),
        _ => String::new(),
    };
    format!(
        "give one of the rasters in it, e.g. {}{more}",
        shown.join(", ")
    )
}

/// Whether a raster's file name says it is a surface model (`dsm`, `dem`, `dtm`).
fn looks_like_dsm(p: &Path) -> bool {
    let name = p
        .file_name()
        .map(|n| n.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    ["dsm", "dem", "dtm", "elevation", "height"]
        .iter()
        .any(|k| name.contains(k))
}

/// The raster files in `dir` and its sub-folders (one level), by extension.
fn rasters_in(dir: &Path) -> Vec<PathBuf> {
    let is_raster = |p: &Path| {
        p.is_file()
            && p.extension().is_some_and(|e| {
                let e = e.to_string_lossy().to_lowercase();
                ["tif", "tiff", "vrt", "img"].contains(&e.as_str())
            })
    };
    let entries = |d: &Path| -> Vec<PathBuf> {
        std::fs::read_dir(d)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                !p.file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'))
            })
            .collect()
    };
    let mut out = Vec::new();
    for p in entries(dir) {
        if p.is_dir() {
            out.extend(entries(&p).into_iter().filter(|q| is_raster(q)));
        } else if is_raster(&p) {
            out.push(p);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_odm_project_gives_its_dsm_and_orthomosaic() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        std::fs::create_dir_all(d.join("odm_dem")).unwrap();
        std::fs::create_dir_all(d.join("odm_orthophoto")).unwrap();
        let err = odm_project(d).unwrap_err().to_string();
        assert!(
            err.contains("holds no dsm.tif") && err.contains("dsm"),
            "{err}"
        );
        std::fs::write(d.join(ODM_DSM), "x").unwrap();
        let p = odm_project(d).unwrap();
        assert_eq!((p.dsm, p.ortho), (d.join(ODM_DSM), None));
        std::fs::write(d.join(ODM_ORTHO), "x").unwrap();
        assert_eq!(odm_project(d).unwrap().ortho, Some(d.join(ODM_ORTHO)));
        assert!(folder_hint(d).contains("odm_dem/dsm.tif"));
    }

    #[test]
    fn a_folder_hint_names_the_dsm_first() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        assert!(folder_hint(d).contains("holds no raster"));
        std::fs::create_dir(d.join("export")).unwrap();
        for n in ["export/ortho.tif", "export/site_DSM.tif", "notes.txt"] {
            std::fs::write(d.join(n), "x").unwrap();
        }
        let hint = folder_hint(d);
        let (dsm, ortho) = (hint.find("site_DSM.tif"), hint.find("ortho.tif"));
        assert!(dsm.is_some() && ortho.is_some() && dsm < ortho, "{hint}");
        assert!(!hint.contains("notes.txt"));
    }
}
