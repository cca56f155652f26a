//! Which raster band serves which model class: from `--band`, or matched by the bands'
//! `CLASS` metadata or their `detectability_<H>cm` names.

use std::path::Path;

use crate::io::raster::BandData;
use crate::model::{ObjectClass, RecallCurve, RecallModel};
use crate::units::cm_label;
use crate::{Error, Result};

use super::request::ReportRequest;

/// Classes recorded in a detectability raster's band metadata (`CLASS`, `OBJECT_HEIGHT_M`,
/// `RECALL_K`, `RECALL_X0`), as a model.
pub(super) fn model_from_bands(bands: &[BandData]) -> Option<RecallModel> {
    let mut classes: Vec<ObjectClass> = Vec::new();
    for b in bands
        .iter()
        .filter(|b| b.description.starts_with("detectability_"))
    {
        let num = |k: &str| b.meta(k).and_then(|v| v.parse::<f64>().ok());
        let (Some(name), Some(h), Some(k), Some(x0)) = (
            b.meta("CLASS"),
            num("OBJECT_HEIGHT_M"),
            num("RECALL_K"),
            num("RECALL_X0"),
        ) else {
            continue;
        };
        if !classes.iter().any(|c| c.name == name) {
            classes.push(ObjectClass {
                name: name.to_string(),
                height_m: h,
                curve: RecallCurve { k, x0 },
            });
        }
    }
    let first = classes.first()?.name.clone();
    Some(RecallModel {
        detector: "from the raster's band metadata".into(),
        classes,
        default_class: first,
        field_calibration: None,
    })
}

/// For each model class: (class, detectability band index, fcover band index).
pub(super) type ClassBands = Vec<(ObjectClass, usize, Option<usize>)>;

/// The bands of each model class, and a note for classes the raster lacks.
///
/// A band made for another object height is refused; a band made with another recall
/// curve than the model's is recomputed from the raster's Fcover band with the model's
/// curve (and said so), or refused when the raster has no Fcover band: the figures never
/// come from a curve other than the one the report names (issue 10, item 8). The
/// recomputed bands are appended to `bands`.
pub(super) fn class_layers(
    req: &ReportRequest,
    output: &Path,
    model: &RecallModel,
    bands: &mut Vec<BandData>,
) -> Result<(ClassBands, Vec<String>)> {
    let raster = req
        .detectability()
        .map_or_else(|| output.join("detectability.tif"), Path::to_path_buf);
    if let Some(n) = req.band {
        return single_band(&raster, n, model, bands);
    }
    let find = |bands: &[BandData], prefix: &str, c: &ObjectClass| {
        let by_class = bands.iter().position(|b| {
            b.description.starts_with(prefix) && b.meta("CLASS") == Some(c.name.as_str())
        });
        by_class.or_else(|| {
            bands
                .iter()
                .position(|b| b.description == format!("{prefix}{}", cm_label(c.height_m)))
        })
    };
    let mut out = Vec::new();
    let mut missing = Vec::new();
    let mut notes = Vec::new();
    for c in &model.classes {
        let Some(d) = find(bands, "detectability_", c) else {
            missing.push(format!("{} ({})", c.name, cm_label(c.height_m)));
            continue;
        };
        let f = find(bands, "fcover_pct_", c);
        check_height(&raster, &bands[d], c)?;
        let d = match curve_of(&bands[d]) {
            Some(curve) if curve.same_as(&c.curve) => d,
            recorded => recompute(&raster, bands, (d, f), c, recorded, &mut notes)?,
        };
        out.push((c.clone(), d, f));
    }
    if out.is_empty() {
        let names: Vec<&str> = bands.iter().map(|b| b.description.as_str()).collect();
        return Err(Error::Refused(format!(
            "{}: no detectability band for any model class ({}); its bands are [{}]. Make it with `clearsight detectability --model` using the same model, or pick a band with --band",
            raster.display(),
            missing.join(", "),
            names.join(", ")
        )));
    }
    if !missing.is_empty() {
        notes.push(format!(
            "{} has no detectability band for {}; detections of those classes use the reference class",
            raster.display(),
            missing.join(", ")
        ));
    }
    Ok((out, notes))
}

/// The index of class `c`'s detectability recomputed from the Fcover band `f` with the
/// class's curve, band `d` having been made with `recorded` (appended to `bands`, the
/// note to `notes`).
///
/// # Errors
/// The raster has no Fcover band to recompute it from.
fn recompute(
    raster: &Path,
    bands: &mut Vec<BandData>,
    (d, f): (usize, Option<usize>),
    c: &ObjectClass,
    recorded: Option<RecallCurve>,
    notes: &mut Vec<String>,
) -> Result<usize> {
    let Some(f) = f else {
        return Err(Error::Refused(format!(
                "{} band {} ('{}') was made with {}, but the model gives class {} k = {}, x0 = {}, and the raster has no Fcover band to recompute it from: make the raster with this model (`clearsight detectability DSM --model MODEL.toml`) or give the DSM with --dsm",
                raster.display(),
                d + 1,
                bands[d].description,
                recorded.map_or("a recall curve it does not record".to_string(), |r| format!("k = {}, x0 = {}", r.k, r.x0)),
                c.name,
                c.curve.k,
                c.curve.x0
            )));
    };
    notes.push(format!(
            "{} band '{}' was made with {}; the detectability of class {} is recomputed from the raster's '{}' band with the model's curve (k = {}, x0 = {})",
            raster.display(),
            bands[d].description,
            recorded.map_or("an unrecorded recall curve".to_string(), |r| format!("k = {}, x0 = {}", r.k, r.x0)),
            c.name,
            bands[f].description,
            c.curve.k,
            c.curve.x0
        ));
    bands.push(recomputed(&bands[f], c));
    Ok(bands.len() - 1)
}

/// `--band N`: one band of 0–1 values serves every class.
fn single_band(
    raster: &Path,
    n: usize,
    model: &RecallModel,
    bands: &[BandData],
) -> Result<(ClassBands, Vec<String>)> {
    if n == 0 || n > bands.len() {
        return Err(Error::Refused(format!(
            "--band {n}: {} has {} band(s)",
            raster.display(),
            bands.len()
        )));
    }
    let b = &bands[n - 1];
    let valid = || b.values.iter().filter(|v| !v.is_nan());
    let max = valid().fold(f32::NEG_INFINITY, |m, &v| m.max(v));
    let min = valid().fold(f32::INFINITY, |m, &v| m.min(v));
    if max > 1.0 + 1e-6 || min < -1e-6 {
        return Err(Error::Refused(format!("{} band {n} ('{}') holds values from {min} to {max}, not detectability in 0–1: choose a detectability band with --band", raster.display(), b.description)));
    }
    let reference = model
        .class(&model.default_class)
        .cloned()
        .unwrap_or_else(|| model.classes[0].clone());
    Ok((vec![(reference, n - 1, None)], vec![]))
}

/// The recall curve a band's metadata records, if it records one.
fn curve_of(b: &BandData) -> Option<RecallCurve> {
    let num = |k: &str| b.meta(k).and_then(|v| v.parse::<f64>().ok());
    Some(RecallCurve {
        k: num("RECALL_K")?,
        x0: num("RECALL_X0")?,
    })
}

/// Refuses a band made for another object height than the class's.
fn check_height(raster: &Path, b: &BandData, c: &ObjectClass) -> Result<()> {
    let Some(h) = b
        .meta("OBJECT_HEIGHT_M")
        .and_then(|v| v.parse::<f64>().ok())
    else {
        return Ok(());
    };
    if (h - c.height_m).abs() > 1e-6 {
        return Err(Error::Refused(format!(
            "{} band '{}' is for objects {} tall, but the model's class {} is {} tall: its cover and detectability do not apply; make the raster with this model (`clearsight detectability DSM --model MODEL.toml`) or give the DSM with --dsm",
            raster.display(),
            b.description,
            cm_label(h),
            c.name,
            cm_label(c.height_m)
        )));
    }
    Ok(())
}

/// The class's detectability from an Fcover band, through the class's curve.
fn recomputed(fcover: &BandData, c: &ObjectClass) -> BandData {
    let mut metadata: Vec<(String, String)> = fcover
        .metadata
        .iter()
        .filter(|(k, _)| !matches!(k.as_str(), "RECALL_K" | "RECALL_X0" | "UNITS"))
        .cloned()
        .collect();
    metadata.push(("RECALL_K".into(), c.curve.k.to_string()));
    metadata.push(("RECALL_X0".into(), c.curve.x0.to_string()));
    BandData {
        grid: fcover.grid.clone(),
        values: fcover.values.mapv(|f| c.curve.recall_cell(f)),
        description: format!("detectability_{} (recomputed)", cm_label(c.height_m)),
        metadata,
    }
}
