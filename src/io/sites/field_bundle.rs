//! Reading a report folder as field truth for a calibration: its manifest verified
//! first, then its summary (site, model, date), its truth layer (each reference item's
//! class, prediction, Hv and whether it was found), its detections (score, and
//! whether each matched a reference item) and the settings its map was made with.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{Error, Result};
use crate::field::settings::MapSettings;
use crate::io::evidence::manifest::verify;
use crate::io::evidence::provenance::sha256_file;
use crate::model::{ObjectClass, RecallCurve, RecallModel};

/// One reference item as a report's truth layer gives it.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthRow {
    /// The class whose band predicted it.
    pub class: String,
    /// Predicted detectability, 0–1.
    pub predicted: f64,
    /// The median Hv of the cells around the item, metres (NaN when the raster had no
    /// Hv band).
    pub hv_m: f64,
    /// Whether a detection matched it.
    pub found: bool,
    /// The zone it is counted in (`outside` for the ground outside every zone); `None`
    /// for a report that does not record it.
    pub zone: Option<String>,
}

/// A report folder read as field truth.
#[derive(Debug, Clone)]
pub struct FieldBundle {
    /// The folder.
    pub path: PathBuf,
    /// Site name from summary.json.
    pub site: String,
    /// When the report was made.
    pub generated: String,
    /// SHA-256 of manifest.json.
    pub manifest_sha256: String,
    /// The model the report used (without any field calibration of its own).
    pub model: RecallModel,
    /// Items on the raster with a prediction.
    pub items: Vec<TruthRow>,
    /// Items on the raster without a prediction (nodata cells): left out.
    pub without_prediction: usize,
    /// Every used detection: its score and whether it matched a reference item.
    pub detections: Vec<(Option<f64>, bool)>,
    /// The settings of the report's map (summary.json's `raster` and `model`); `None`
    /// for a report that does not record its cell side.
    pub settings: Option<MapSettings>,
}

fn berr(path: &Path, message: impl Into<String>) -> Error {
    Error::Manifest {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn read_json(path: &Path) -> Result<Value> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|e| berr(path, format!("not JSON ({e})")))
}

/// The model a summary.json records.
fn model_of(summary: &Value, path: &Path) -> Result<RecallModel> {
    let m = &summary["model"];
    let bad = || {
        berr(path, "has no readable 'model' (detector and classes): is it a clearsight report's summary.json?")
    };
    let classes = m["classes"]
        .as_array()
        .ok_or_else(bad)?
        .iter()
        .map(|c| {
            Some(ObjectClass {
                name: c["name"].as_str()?.to_string(),
                height_m: c["height_m"].as_f64()?,
                curve: RecallCurve {
                    k: c["curve"]["k"].as_f64()?,
                    x0: c["curve"]["x0"].as_f64()?,
                },
            })
        })
        .collect::<Option<Vec<_>>>()
        .ok_or_else(bad)?;
    Ok(RecallModel {
        detector: m["detector"].as_str().ok_or_else(bad)?.to_string(),
        default_class: m["default_class"].as_str().ok_or_else(bad)?.to_string(),
        classes,
        field_calibration: None,
    })
}

/// Reads a report folder made with `--truth`.
///
/// # Errors
/// [`Error::Manifest`] naming the folder when the manifest fails (a file changed or
/// missing), the report has no truth, or its files are not a clearsight report's.
pub fn read_bundle(dir: &Path) -> Result<FieldBundle> {
    check_intact(dir)?;
    let summary_path = dir.join("summary.json");
    let summary = read_json(&summary_path)?;
    if summary["qa"].is_null() {
        return Err(berr(
            dir,
            "the report was made without --truth: it holds no reference items to calibrate on; rerun it with --truth",
        ));
    }
    let (items, without_prediction) = truth_rows(&dir.join("truth.geojson"))?;
    let detections = used_detections(&dir.join("detections.geojson"))?;
    let model = model_of(&summary, &summary_path)?;
    let raster = &summary["raster"];
    let settings = raster["cell_m"].as_f64().map(|cell| {
        MapSettings::new(
            cell,
            raster["sigma_m"].as_f64(),
            raster["min_valid_frac"].as_f64(),
            &model,
        )
    });
    Ok(FieldBundle {
        detections,
        settings,
        path: dir.to_path_buf(),
        site: summary["site"]
            .as_str()
            .unwrap_or("unnamed site")
            .to_string(),
        generated: summary["generated"].as_str().unwrap_or("").to_string(),
        manifest_sha256: sha256_file(&dir.join("manifest.json"))?,
        model,
        items,
        without_prediction,
    })
}

/// The folder has a manifest and every file it lists is as the report wrote it.
///
/// # Errors
/// [`Error::Manifest`] naming the folder and the files changed or missing.
fn check_intact(dir: &Path) -> Result<()> {
    if !dir.join("manifest.json").is_file() {
        return Err(berr(
            dir,
            "no manifest.json: give a folder written by `clearsight report --truth`",
        ));
    }
    let v = verify(dir, false)?;
    if v.is_intact() {
        return Ok(());
    }
    let bad: Vec<&str> = v
        .checks
        .iter()
        .filter(|c| c.status != crate::io::evidence::manifest::Status::Ok)
        .map(|c| c.entry.path.as_str())
        .collect();
    Err(berr(
        dir,
        format!(
            "the manifest check fails ({} changed or missing): the bundle is not the one the report wrote, so it cannot be evidence; see `clearsight verify {}`",
            bad.join(", "),
            dir.display()
        ),
    ))
}

/// The used reference items of a report's truth layer that have a prediction, and how
/// many have none.
///
/// # Errors
/// [`Error::Manifest`] for a layer that is not a clearsight truth layer.
fn truth_rows(truth_path: &Path) -> Result<(Vec<TruthRow>, usize)> {
    let truth = read_json(truth_path)?;
    let features = truth["features"]
        .as_array()
        .ok_or_else(|| berr(truth_path, "has no 'features' array"))?;
    let mut items = Vec::new();
    let mut without_prediction = 0;
    for (i, f) in features.iter().enumerate() {
        let p = &f["properties"];
        if p["status"].as_str().is_some_and(|s| s != "used") {
            continue;
        }
        let Some(predicted) = p["predicted_detectability"].as_f64() else {
            without_prediction += 1;
            continue;
        };
        let (Some(class), Some(found)) = (p["class_used"].as_str(), p["found"].as_bool()) else {
            return Err(berr(
                truth_path,
                format!(
                    "feature {}: no class_used or found property; is it a clearsight truth layer?",
                    i + 1
                ),
            ));
        };
        items.push(TruthRow {
            class: class.to_string(),
            predicted,
            hv_m: p["hv_around_m"].as_f64().unwrap_or(f64::NAN),
            found,
            zone: p["zone"].as_str().map(str::to_string),
        });
    }
    Ok((items, without_prediction))
}

/// Every used detection of a report's detections layer: its score, and whether it
/// matched a reference item.
fn used_detections(det_path: &Path) -> Result<Vec<(Option<f64>, bool)>> {
    let dets = read_json(det_path)?;
    Ok(dets["features"]
        .as_array()
        .ok_or_else(|| berr(det_path, "has no 'features' array"))?
        .iter()
        .map(|f| &f["properties"])
        .filter(|p| p["status"] == "used")
        .map(|p| (p["score"].as_f64(), !p["matched_truth"].is_null()))
        .collect())
}
