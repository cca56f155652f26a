//! Which raster band serves which model class: from `--band`, or matched by the bands'
//! `CLASS` metadata or their `detectability_<H>cm` names.

use anyhow::bail;
use clearsight::io::raster::BandData;
use clearsight::model::{ObjectClass, RecallCurve, RecallModel};
use clearsight::units::cm_label;

use super::{Args, Inputs};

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
    })
}

/// For each model class: (class, detectability band index, fcover band index).
pub(super) type ClassBands = Vec<(ObjectClass, usize, Option<usize>)>;

/// The bands of each model class, and a note for classes the raster lacks.
pub(super) fn class_layers(a: &Args, inp: &Inputs) -> anyhow::Result<(ClassBands, Vec<String>)> {
    let raster = a
        .detectability
        .clone()
        .unwrap_or_else(|| a.output.join("detectability.tif"));
    if let Some(n) = a.band {
        if n == 0 || n > inp.bands.len() {
            bail!(
                "--band {n}: {} has {} band(s)",
                raster.display(),
                inp.bands.len()
            );
        }
        let b = &inp.bands[n - 1];
        let max = b
            .values
            .iter()
            .filter(|v| !v.is_nan())
            .fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        let min = b
            .values
            .iter()
            .filter(|v| !v.is_nan())
            .fold(f32::INFINITY, |m, &v| m.min(v));
        if max > 1.0 + 1e-6 || min < -1e-6 {
            bail!("{} band {n} ('{}') holds values from {min} to {max}, not detectability in 0–1: choose a detectability band with --band", raster.display(), b.description);
        }
        let reference = inp
            .model
            .class(&inp.model.default_class)
            .cloned()
            .unwrap_or_else(|| inp.model.classes[0].clone());
        return Ok((vec![(reference, n - 1, None)], vec![]));
    }
    let find = |prefix: &str, c: &ObjectClass| {
        let by_class = inp.bands.iter().position(|b| {
            b.description.starts_with(prefix) && b.meta("CLASS") == Some(c.name.as_str())
        });
        by_class.or_else(|| {
            inp.bands
                .iter()
                .position(|b| b.description == format!("{prefix}{}", cm_label(c.height_m)))
        })
    };
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for c in &inp.model.classes {
        match find("detectability_", c) {
            Some(d) => out.push((c.clone(), d, find("fcover_pct_", c))),
            None => missing.push(format!("{} ({})", c.name, cm_label(c.height_m))),
        }
    }
    if out.is_empty() {
        let names: Vec<&str> = inp.bands.iter().map(|b| b.description.as_str()).collect();
        bail!(
            "{}: no detectability band for any model class ({}); its bands are [{}]. Make it with `clearsight detectability --model` using the same model, or pick a band with --band",
            raster.display(),
            missing.join(", "),
            names.join(", ")
        );
    }
    let notes = if missing.is_empty() {
        vec![]
    } else {
        vec![format!(
            "{} has no detectability band for {}; detections of those classes use the reference class",
            raster.display(),
            missing.join(", ")
        )]
    };
    Ok((out, notes))
}
