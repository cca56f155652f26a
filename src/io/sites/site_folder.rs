//! A finished report folder as a programme reads it: its manifest verified first (a
//! changed file refuses the folder), then summary.json's site figures and QA items and
//! zones.geojson's zones, reprojected to WGS84 when the report kept its own CRS.

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::io::evidence::manifest::{manifest_path, verify, Manifest, Status};
use crate::io::evidence::provenance::sha256_file;
use crate::io::vector::{spatial_ref, wgs84, Reprojector};
use crate::programme::zones::ZoneFigures;
use crate::survey::qa::QaItem;
use crate::survey::remaining::{DensityGamma, EvidenceRecord, ZoneEvidence};

/// Why a folder cannot join a programme.
#[derive(Debug, thiserror::Error)]
pub enum FolderError {
    /// No report's manifest and summary.
    #[error("{dir}: not a report folder ({why}); give folders `clearsight report` wrote")]
    NotAReport {
        /// The folder as given.
        dir: PathBuf,
        /// What is missing.
        why: String,
    },
    /// Files differ from the manifest: the bundle changed after it was written.
    #[error("{dir}: {files} differ from its manifest or are missing, so its figures cannot be trusted; re-run its report, or leave it out with --exclude-failing")]
    Tampered {
        /// The folder as given.
        dir: PathBuf,
        /// The files, with what is wrong.
        files: String,
    },
    /// A file of the bundle cannot be read as a report's.
    #[error("{dir}: {file}: {problem}")]
    Unreadable {
        /// The folder as given.
        dir: PathBuf,
        /// The file.
        file: String,
        /// What is wrong.
        problem: String,
    },
}

impl FolderError {
    /// The folder as given.
    pub fn dir(&self) -> &Path {
        match self {
            FolderError::NotAReport { dir, .. }
            | FolderError::Tampered { dir, .. }
            | FolderError::Unreadable { dir, .. } => dir,
        }
    }
}

/// One zone of a site: its figures, its WGS84 geometry and every property its report
/// wrote.
#[derive(Debug, Clone)]
pub struct SiteZone {
    /// The figures a programme ranks by.
    pub figures: ZoneFigures,
    /// GeoJSON geometry, WGS84 longitude/latitude.
    pub geometry: Value,
    /// The report's properties of the zone.
    pub properties: Map<String, Value>,
}

/// The whole-site figures of a report.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteTotals {
    /// Area of the site's zones' union, m² (the report's "whole site").
    pub area_m2: Option<f64>,
    /// Detections counted.
    pub n_found: Option<u64>,
    /// Mean detectability of the reference class.
    pub mean_detectability: Option<f64>,
    /// Expected items remaining over the site (calibrated when the model has a field
    /// calibration, else per area).
    pub remaining: Option<f64>,
}

/// A verified report folder.
#[derive(Debug, Clone)]
pub struct SiteFolder {
    /// The folder as given.
    pub given: PathBuf,
    /// The folder holding the manifest and the outputs (`data/` of a bag).
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    /// The manifest's path.
    pub manifest_path: PathBuf,
    /// SHA-256 of the manifest file: the whole bundle's fingerprint.
    pub manifest_sha256: String,
    /// The site's name in its report (the folder's name when the report gave none).
    pub site: String,
    /// The recall model the report used and its field calibration, as its summary
    /// records them: two sites compare like for like only when these are equal.
    pub model: Value,
    /// The model's detector description.
    pub detector: String,
    /// Whole-site figures.
    pub totals: SiteTotals,
    /// Every zone.
    pub zones: Vec<SiteZone>,
    /// The truth items QA scored (`None`: the report had no truth).
    pub qa: Option<Vec<QaItem>>,
    /// The report's own warnings.
    pub warnings: Vec<String>,
    /// What its density fit read of each zone (summary.json `remaining_model.evidence`),
    /// for a programme to pool; `None` for a report that does not record it.
    pub density_evidence: Option<Vec<ZoneEvidence>>,
    /// The density distribution its figures used, and whether it was `given` (by
    /// `--density-prior`) or fitted to the site (`empirical_bayes`).
    pub density: Option<(String, DensityGamma)>,
}

/// The report folders among `paths`: each path that holds a manifest; for a
/// `clearsight batch` output, the folder of every site its plan lists (a site that
/// failed or never ran is kept, so that reading it names what is missing); and for
/// another folder without a manifest, its sub-folders that hold a report, sorted by
/// name. A path that is none of these is kept, so that reading it names what is wrong.
pub fn report_folders(paths: &[PathBuf]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for p in paths {
        if !p.is_dir() || manifest_path(p).is_file() {
            out.push(p.clone());
            continue;
        }
        if let Some(sites) = batch_sites(p) {
            out.extend(sites.iter().map(|n| p.join(n)));
            continue;
        }
        let mut subs: Vec<PathBuf> = std::fs::read_dir(p)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.path())
            .filter(|s| {
                let m = manifest_path(s);
                s.is_dir()
                    && !s
                        .file_name()
                        .is_some_and(|n| n.to_string_lossy().starts_with('.'))
                    && m.is_file()
                    && m.with_file_name("report.html").is_file()
            })
            .collect();
        subs.sort();
        if subs.is_empty() {
            out.push(p.clone());
        } else {
            out.extend(subs);
        }
    }
    out
}

/// The site names of a batch output's plan (`.batch/plan.json`), when it has one.
fn batch_sites(dir: &Path) -> Option<Vec<String>> {
    let plan: Value =
        serde_json::from_slice(&std::fs::read(dir.join(".batch/plan.json")).ok()?).ok()?;
    plan["sites"]
        .as_array()?
        .iter()
        .map(|n| n.as_str().map(str::to_string))
        .collect()
}

/// Reads and verifies one report folder.
///
/// # Errors
/// [`FolderError`]: not a report, changed after it was written, or unreadable.
pub fn read_site_folder(given: &Path) -> Result<SiteFolder, FolderError> {
    let not_report = |why: &str| FolderError::NotAReport {
        dir: given.to_path_buf(),
        why: why.to_string(),
    };
    let mpath = manifest_path(given);
    if !mpath.is_file() {
        return Err(not_report("no manifest.json"));
    }
    let manifest = verified(given)?;
    let dir = mpath
        .parent()
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let unreadable = |file: &str, problem: String| FolderError::Unreadable {
        dir: given.to_path_buf(),
        file: file.to_string(),
        problem,
    };
    let read_json = |name: &str| -> Result<Value, FolderError> {
        let bytes = std::fs::read(dir.join(name)).map_err(|e| unreadable(name, e.to_string()))?;
        serde_json::from_slice(&bytes).map_err(|e| unreadable(name, format!("not JSON: {e}")))
    };
    let summary = read_json("summary.json")?;
    if summary["tool"] != "clearsight"
        || !summary["zones"].is_array()
        || !summary["site_figures"].is_object()
    {
        return Err(not_report("summary.json is not a report's summary"));
    }
    let zones =
        site_zones(&read_json("zones.geojson")?).map_err(|p| unreadable("zones.geojson", p))?;
    let manifest_sha256 =
        sha256_file(&mpath).map_err(|e| unreadable("manifest.json", e.to_string()))?;
    let folder_name = given.file_name().map_or_else(
        || given.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let site = summary["site"]
        .as_str()
        .filter(|s| !s.trim().is_empty())
        .map_or(folder_name, str::to_string);
    let qa = qa_items(&summary).map_err(|p| unreadable("summary.json", p))?;
    let density_evidence = density_evidence(&summary).map_err(|p| unreadable("summary.json", p))?;
    Ok(SiteFolder {
        given: given.to_path_buf(),
        dir,
        manifest,
        manifest_path: mpath,
        manifest_sha256,
        site,
        detector: summary["model"]["detector"]
            .as_str()
            .unwrap_or("unnamed detector")
            .to_string(),
        model: serde_json::Value::Object(
            [
                ("model".to_string(), summary["model"].clone()),
                (
                    "field_calibration".to_string(),
                    summary["field_calibration"].clone(),
                ),
            ]
            .into_iter()
            .collect(),
        ),
        totals: site_totals(&summary),
        zones,
        qa,
        warnings: summary["warnings"]
            .as_array()
            .map(|w| {
                w.iter()
                    .filter_map(|s| s.as_str().map(str::to_string))
                    .collect()
            })
            .unwrap_or_default(),
        density_evidence,
        density: density_used(&summary),
    })
}

/// summary.json's density distribution and where it came from, when it records them.
fn density_used(summary: &Value) -> Option<(String, DensityGamma)> {
    let model = &summary["remaining_model"];
    let g = serde_json::from_value(model["density"].clone()).ok()?;
    Some((model["density_source"].as_str()?.to_string(), g))
}

/// summary.json's `remaining_model.evidence`, checked zone by zone.
fn density_evidence(summary: &Value) -> Result<Option<Vec<ZoneEvidence>>, String> {
    let v = &summary["remaining_model"]["evidence"];
    if v.is_null() {
        return Ok(None);
    }
    let records: Vec<EvidenceRecord> = serde_json::from_value(v.clone())
        .map_err(|e| format!("remaining_model.evidence: {e}; re-run its report"))?;
    records
        .iter()
        .enumerate()
        .map(|(i, r)| {
            r.to_evidence()
                .map_err(|e| format!("remaining_model.evidence[{i}]: {e}; re-run its report"))
        })
        .collect::<Result<Vec<_>, _>>()
        .map(Some)
}

/// The folder's manifest, once it lists a report's outputs and every file it lists is
/// as it was written.
///
/// # Errors
/// [`FolderError`]: an unreadable manifest, one without a report's outputs, files
/// missing or changed.
fn verified(given: &Path) -> Result<Manifest, FolderError> {
    let v = verify(given, false).map_err(|e| FolderError::Unreadable {
        dir: given.to_path_buf(),
        file: "manifest.json".into(),
        problem: e.to_string(),
    })?;
    for needed in ["summary.json", "zones.geojson"] {
        if !v.manifest.outputs.iter().any(|o| o.path == needed) {
            return Err(FolderError::NotAReport {
                dir: given.to_path_buf(),
                why: format!("its manifest lists no {needed}"),
            });
        }
    }
    let bad: Vec<String> = v
        .checks
        .iter()
        .filter(|c| c.status != Status::Ok)
        .map(|c| {
            let what = match &c.status {
                Status::Missing => "missing",
                Status::Differs { .. } => "changed",
                _ => "unreadable",
            };
            format!("{} ({what})", c.entry.path)
        })
        .collect();
    if !bad.is_empty() {
        return Err(FolderError::Tampered {
            dir: given.to_path_buf(),
            files: bad.join(", "),
        });
    }
    Ok(v.manifest)
}

/// The site's figures a summary.json records.
fn site_totals(summary: &Value) -> SiteTotals {
    let est = &summary["site_figures"]["estimate"];
    let remaining = est["calibrated"]["expected_undetected"]
        .as_f64()
        .or_else(|| est["per_area_expected_undetected"].as_f64());
    SiteTotals {
        area_m2: est["area_m2"].as_f64(),
        n_found: est["n_found"].as_u64(),
        mean_detectability: est["mean_detectability"].as_f64(),
        remaining,
    }
}

/// The truth items a report's QA used (status `used`, with a prediction).
fn qa_items(summary: &Value) -> Result<Option<Vec<QaItem>>, String> {
    let qa = &summary["qa"];
    if qa.is_null() {
        return Ok(None);
    }
    let Some(truth) = qa["truth"].as_array() else {
        return Err("qa.truth: missing".into());
    };
    let mut items = Vec::with_capacity(truth.len());
    for (i, t) in truth.iter().enumerate() {
        if t["status"] != "used" {
            continue;
        }
        let Some(found) = t["found"].as_bool() else {
            return Err(format!("qa.truth[{i}].found: expected true or false"));
        };
        if let Some(predicted) = t["predicted"].as_f64() {
            items.push(QaItem { predicted, found });
        }
    }
    Ok(Some(items))
}

/// The zones of a report's zones.geojson, in WGS84.
fn site_zones(fc: &Value) -> Result<Vec<SiteZone>, String> {
    let Some(features) = fc["features"].as_array() else {
        return Err("no features array: not a FeatureCollection".into());
    };
    let reproject = match fc["crs"]["properties"]["name"].as_str() {
        None => None,
        Some(name) => {
            let from = spatial_ref(name, "zones.geojson crs").map_err(|e| e.to_string())?;
            let to = wgs84().map_err(|e| e.to_string())?;
            Some(Reprojector::new(&from, &to).map_err(|e| e.to_string())?)
        }
    };
    let mut out = Vec::with_capacity(features.len());
    for (i, f) in features.iter().enumerate() {
        let Some(props) = f["properties"].as_object() else {
            return Err(format!("feature {i}: no properties"));
        };
        let figures =
            ZoneFigures::from_properties(props).map_err(|e| format!("feature {i}: {e}"))?;
        let mut geometry = f["geometry"].clone();
        if let Some(r) = &reproject {
            reproject_coordinates(&mut geometry["coordinates"], r)
                .map_err(|e| format!("feature {i}: {e}"))?;
        }
        out.push(SiteZone {
            figures,
            geometry,
            properties: props.clone(),
        });
    }
    Ok(out)
}

/// Reprojects every `[x, y]` position in nested GeoJSON coordinate arrays, in one call.
fn reproject_coordinates(c: &mut Value, r: &Reprojector) -> crate::error::Result<()> {
    fn positions<'a>(c: &'a mut Value, out: &mut Vec<&'a mut Vec<Value>>) {
        if let Some(arr) = c.as_array_mut() {
            if arr.len() >= 2 && arr[0].is_number() && arr[1].is_number() {
                out.push(arr);
            } else {
                arr.iter_mut().for_each(|v| positions(v, out));
            }
        }
    }
    let mut at = Vec::new();
    positions(c, &mut at);
    let pts: Vec<(f64, f64)> = at
        .iter()
        .map(|p| {
            (
                p[0].as_f64().unwrap_or(f64::NAN),
                p[1].as_f64().unwrap_or(f64::NAN),
            )
        })
        .collect();
    for (p, q) in at.into_iter().zip(r.points(&pts)?) {
        p[0] = Value::from(q.0);
        p[1] = Value::from(q.1);
    }
    Ok(())
}
