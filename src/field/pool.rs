//! The field truth of a calibration pooled over its sites: report folders read and
//! checked to share one model and one set of map settings, or an aggregated table's
//! rows, as calibration [`Unit`]s with what the page and the model file record of each
//! site.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{refuse, Context, Result};
use crate::field::calibration::BundleRef;
use crate::field::form::log_hv_ratio;
use crate::field::settings::MapSettings;
use crate::field::Unit;
use crate::io::evidence::provenance::sha256_file;
use crate::io::sites::field_bundle::{read_bundle, FieldBundle};
use crate::io::sites::field_table::{read_field_table, row_classes};
use crate::model::RecallModel;
use crate::progress::{counted, Progress};

/// The pooled data, ready to fit.
#[derive(Debug, Clone)]
pub struct Pooled {
    /// The model calibrated (without a field calibration of its own).
    pub base: RecallModel,
    /// Every reference item (or table row) as a unit.
    pub units: Vec<Unit>,
    /// For each unit, the QA zone it lies in, numbered across all sites (a site's
    /// ground outside every zone is a zone of its own); `None` where the report does
    /// not record it, and for table rows.
    pub zones: Vec<Option<usize>>,
    /// Used detections of the QA sites: (score, matched a reference item).
    pub detections: Vec<(Option<f64>, bool)>,
    /// What the model file records of each site's evidence.
    pub bundles: Vec<BundleRef>,
    /// Notes for the calibration's warnings: items left out, what a table cannot say.
    pub notes: Vec<String>,
    /// The page's title.
    pub title: String,
    /// The QA reports' map settings, when they record them and agree.
    pub settings: Option<MapSettings>,
}

/// The units of report folders, after checking that they share one model (`base`, or
/// the first folder's) and one set of map settings; the folders are read in parallel.
///
/// # Errors
/// A folder unreadable, tampered, given twice, without reference items, of another
/// model or made with other settings.
pub fn from_reports(
    dirs: &[PathBuf],
    base: Option<RecallModel>,
    progress: &mut dyn Progress,
) -> Result<Pooled> {
    let read: Vec<Result<FieldBundle>> =
        counted(progress, "sites read", dirs.len() as u64, |tick| {
            dirs.par_iter()
                .map(|d| {
                    let b = read_bundle(d).with_context(|| format!("--field {}", d.display()));
                    tick();
                    b
                })
                .collect()
        });
    let (bundles, base) = checked_bundles(dirs, read, base)?;
    let settings = pooled_settings(&bundles)?;
    let (units, notes) = units_of(&bundles, &base)?;
    let zones = zones_of(&bundles);
    Ok(Pooled {
        title: bundles
            .iter()
            .map(|b| b.site.clone())
            .collect::<Vec<_>>()
            .join(", "),
        bundles: bundles.iter().map(bundle_ref).collect(),
        detections: bundles
            .iter()
            .flat_map(|b| b.detections.iter().copied())
            .collect(),
        base,
        units,
        zones,
        notes,
        settings,
    })
}

/// What the model file records of a report folder.
fn bundle_ref(b: &FieldBundle) -> BundleRef {
    BundleRef {
        site: b.site.clone(),
        path: b.path.display().to_string(),
        manifest_sha256: b.manifest_sha256.clone(),
        generated: b.generated.clone(),
        items: b.items.len(),
        found: b.items.iter().filter(|t| t.found).count(),
    }
}

/// The bundles read, each given once, each with reference items, all of one model
/// (`base`, or the first bundle's); with that model.
///
/// # Errors
/// A bundle unreadable or given twice, without items, or of another model.
fn checked_bundles(
    dirs: &[PathBuf],
    read: Vec<Result<FieldBundle>>,
    base: Option<RecallModel>,
) -> Result<(Vec<FieldBundle>, RecallModel)> {
    let mut bundles: Vec<FieldBundle> = Vec::new();
    for (d, b) in dirs.iter().zip(read) {
        let b = b?;
        if let Some(o) = bundles
            .iter()
            .find(|o| o.manifest_sha256 == b.manifest_sha256)
        {
            refuse!(
                "--field {} is the same bundle as --field {} (one manifest): give each site once",
                d.display(),
                o.path.display()
            );
        }
        if b.items.is_empty() {
            refuse!("--field {}: no reference item on the raster has a predicted detectability; it cannot calibrate anything", d.display());
        }
        bundles.push(b);
    }
    let base = match base {
        Some(m) => m.base(),
        None => bundles[0].model.clone(),
    };
    for b in &bundles {
        if b.model.classes != base.classes || b.model.detector != base.detector {
            refuse!(
                "--field {}: the report was made with another model ({}: {}) than {} ({}: {}); pool only reports of one detector and one set of classes and curves",
                b.path.display(),
                b.model.detector,
                class_list(&b.model),
                if bundles[0].path == b.path { "--model" } else { "the first folder" },
                base.detector,
                class_list(&base)
            );
        }
    }
    Ok((bundles, base))
}

/// The reference items of every bundle as calibration units, with notes on the items
/// left out.
///
/// # Errors
/// An item of a class the model does not have.
fn units_of(bundles: &[FieldBundle], base: &RecallModel) -> Result<(Vec<Unit>, Vec<String>)> {
    let mut notes = Vec::new();
    let mut units = Vec::new();
    for (s, b) in bundles.iter().enumerate() {
        if b.without_prediction > 0 {
            notes.push(format!(
                "{}: {} reference items on nodata cells have no prediction and are left out",
                b.site, b.without_prediction
            ));
        }
        for t in &b.items {
            let Some(class) = base.classes.iter().position(|c| c.name == t.class) else {
                refuse!("--field {}: a reference item is predicted with class '{}', which the model does not have", b.path.display(), t.class);
            };
            units.push(Unit {
                site: s,
                class,
                predicted: t.predicted,
                log_hv_ratio: log_hv_ratio(t.hv_m, base.classes[class].height_m),
                found: t.found as u8 as f64,
                present: 1.0,
            });
        }
    }
    Ok((units, notes))
}

/// The QA zone of each item of `bundles` (in [`units_of`]'s order), numbered across the
/// sites in the order first met.
fn zones_of(bundles: &[FieldBundle]) -> Vec<Option<usize>> {
    let mut ids: std::collections::HashMap<(usize, &str), usize> = Default::default();
    let mut out = Vec::new();
    for (s, b) in bundles.iter().enumerate() {
        for t in &b.items {
            out.push(t.zone.as_deref().map(|z| {
                let next = ids.len();
                *ids.entry((s, z)).or_insert(next)
            }));
        }
    }
    out
}

/// The map settings the QA reports share; refused when they differ (the calibration
/// would correct no one map), none when one does not record them.
fn pooled_settings(bundles: &[FieldBundle]) -> Result<Option<MapSettings>> {
    let Some(first) = bundles
        .iter()
        .map(|b| b.settings.clone())
        .collect::<Option<Vec<_>>>()
    else {
        return Ok(None);
    };
    for (b, s) in bundles.iter().zip(&first).skip(1) {
        let shifts = first[0].shifts(s);
        if !shifts.is_empty() {
            refuse!(
                "--field {}: its map was made with other settings than that of --field {} ({}); pool only reports made with the same settings",
                b.path.display(),
                bundles[0].path.display(),
                shifts.join("; ").replace("in the calibration", "there")
            );
        }
    }
    Ok(first.into_iter().next())
}

/// The units of an aggregated field table: one site per row, calibrating `base` (or
/// the paper's model).
///
/// # Errors
/// An unreadable or invalid table, a row of a class the model does not have.
pub fn from_table(path: &Path, base: Option<RecallModel>) -> Result<Pooled> {
    let rows = read_field_table(path)?;
    let base = base.map_or_else(RecallModel::default, |m| m.base());
    let classes = row_classes(path, &rows, &base)?;
    let sha = sha256_file(path)?;
    Ok(Pooled {
        title: path
            .file_name()
            .map_or("field table".into(), |n| n.to_string_lossy().into_owned()),
        units: rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let c = classes[i];
                let height = base.classes[c].height_m;
                Unit::aggregated(i, c, r.predicted, r.hv_m, height, r.found, r.present)
            })
            .collect(),
        zones: vec![None; rows.len()],
        bundles: rows
            .iter()
            .map(|r| BundleRef {
                site: r.name.clone(),
                path: format!("{} line {}", path.display(), r.line),
                manifest_sha256: sha.clone(),
                generated: String::new(),
                items: r.present as usize,
                found: r.found as usize,
            })
            .collect(),
        notes: vec![format!(
            "fitted on aggregated rows of {}: each row's mean prediction stands for all its items, and each row counts as one site; a table says nothing of false positives",
            path.display()
        )],
        detections: vec![],
        base,
        settings: None,
    })
}

/// A model's classes in a sentence: name, height and curve of each.
fn class_list(m: &RecallModel) -> String {
    m.classes
        .iter()
        .map(|c| {
            format!(
                "{} {} m k={} x0={}",
                c.name, c.height_m, c.curve.k, c.curve.x0
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}
