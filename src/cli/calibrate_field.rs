//! `clearsight calibrate --field DIR … | --field-table CSV`: the map calibrated against
//! field truth, pooled over sites; writes the base model with a `[field_calibration]`
//! table, and with `--plot` the calibration's page.

use clearsight::field::form::log_hv_ratio;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clearsight::field::calibration::{fit_calibration_with, FitOptions};
use clearsight::field::precision::fit_precision;
use clearsight::field::refit::Refits;
use clearsight::field::validate::HeldOut;
use clearsight::field::{Data, FieldCalibration, Unit};
use clearsight::io::sites::field_bundle::{read_bundle, FieldBundle};
use clearsight::io::sites::field_table::{read_field_table, row_classes};
use clearsight::io::targets::check_targets;
use clearsight::model::RecallModel;
use clearsight::report::field_page::{field_page, FieldPageInput, PageItem};
use clearsight::survey::calibrated::{FieldModel, DRAW_SEED};
use rayon::prelude::*;

use super::calibrate::{write_all, Args};
use crate::clearsight_cli::how::How;
use crate::clearsight_cli::progress::bar;

/// The pooled data, ready to fit.
struct Pooled {
    base: RecallModel,
    units: Vec<Unit>,
    /// Used detections of the QA sites: (score, matched a reference item).
    detections: Vec<(Option<f64>, bool)>,
    site_names: Vec<String>,
    bundles: Vec<clearsight::field::calibration::BundleRef>,
    notes: Vec<String>,
    title: String,
    /// The QA reports' map settings, when they record them and agree.
    settings: Option<clearsight::field::settings::MapSettings>,
}

/// Runs a field calibration.
///
/// # Errors
/// Unreadable, tampered or truthless folders, mismatched models, a bad table, data no
/// calibration fits; nothing is written then.
pub fn run(a: &Args, how: How) -> anyhow::Result<()> {
    if a.draws < 1000 {
        bail!("--draws {}: give at least 1000", a.draws);
    }
    let mut inputs: Vec<(&str, &Path)> = Vec::new();
    let owned: Vec<PathBuf> = a
        .field
        .iter()
        .flat_map(|d| ["manifest.json", "summary.json", "truth.geojson"].map(|f| d.join(f)))
        .collect();
    inputs.extend(owned.iter().map(|p| ("--field", p.as_path())));
    inputs.extend(a.field_table.as_deref().map(|p| ("--field-table", p)));
    inputs.extend(a.model.as_deref().map(|p| ("--model", p)));
    let outputs: Vec<&Path> = std::iter::once(a.output.as_path())
        .chain(a.plot.as_deref())
        .collect();
    check_targets(&inputs, &outputs, how.force)?;
    let base = a.model.as_deref().map(RecallModel::from_file).transpose()?;
    let pooled = match &a.field_table {
        Some(t) => from_table(t, base)?,
        None => from_bundles(&a.field, base, how.quiet)?,
    };
    let classes: Vec<String> = pooled.base.classes.iter().map(|c| c.name.clone()).collect();
    let data = Data::new(pooled.units.clone(), classes.len());
    let pb = bar(
        FitOptions::folds(&data, &classes),
        "folds fitted",
        how.quiet,
    );
    let fold_done = || pb.inc(1);
    let opts = FitOptions {
        refits: if a.exact_refits {
            Refits::Exact
        } else {
            Refits::OneStep
        },
        draws: a.draws,
        seed: DRAW_SEED,
        fold_done: &fold_done,
    };
    let fitted =
        fit_calibration_with(&data, &classes, &opts).context("fitting the field calibration")?;
    pb.finish_and_clear();
    let (mut cal, held_out) = (fitted.calibration, fitted.held_out);
    cal.warnings.extend(pooled.notes.iter().cloned());
    cal.bundles = pooled.bundles.clone();
    cal.settings = pooled.settings.clone();
    if !pooled.detections.is_empty() {
        cal.precision =
            fit_precision(&pooled.detections).context("fitting the detections' precision")?;
        if cal.precision.is_none() {
            cal.warnings.push("every used detection on the QA sites matched a reference item: no false positives are modelled".into());
        }
    }
    let model = RecallModel {
        field_calibration: Some(cal),
        ..pooled.base.clone()
    };
    let text = model.to_toml(None);
    RecallModel::from_toml_str(&text, &a.output.display().to_string())
        .context("the model file written would not read back")?;
    let cal = model.field_calibration.as_ref().expect("just set");
    let mut files = vec![(a.output.clone(), text)];
    if let Some(p) = &a.plot {
        let page = page(cal, &pooled, &data, &held_out, a.draws)?;
        files.push((p.clone(), clearsight::text::visible(&page)));
    }
    write_all(&files)?;
    print_summary(a, cal, &pooled, &held_out, how.quiet);
    Ok(())
}

/// The units of report folders, after checking that they share one model.
fn from_bundles(
    dirs: &[PathBuf],
    base: Option<RecallModel>,
    quiet: bool,
) -> anyhow::Result<Pooled> {
    let pb = bar(dirs.len() as u64, "sites read", quiet);
    let read: Vec<anyhow::Result<FieldBundle>> = dirs
        .par_iter()
        .map(|d| {
            let b = read_bundle(d).with_context(|| format!("--field {}", d.display()));
            pb.inc(1);
            b
        })
        .collect();
    pb.finish_and_clear();
    let (bundles, base) = checked_bundles(dirs, read, base)?;
    let settings = pooled_settings(&bundles)?;
    let (units, notes) = units_of(&bundles, &base)?;
    Ok(Pooled {
        title: bundles
            .iter()
            .map(|b| b.site.clone())
            .collect::<Vec<_>>()
            .join(", "),
        site_names: bundles.iter().map(|b| b.site.clone()).collect(),
        bundles: bundles
            .iter()
            .map(|b| clearsight::field::calibration::BundleRef {
                site: b.site.clone(),
                path: b.path.display().to_string(),
                manifest_sha256: b.manifest_sha256.clone(),
                generated: b.generated.clone(),
                items: b.items.len(),
                found: b.items.iter().filter(|t| t.found).count(),
            })
            .collect(),
        detections: bundles
            .iter()
            .flat_map(|b| b.detections.iter().copied())
            .collect(),
        base,
        units,
        notes,
        settings,
    })
}

/// The bundles read, each given once, each with reference items, all of one model
/// (`base`, or the first bundle's); with that model.
///
/// # Errors
/// A bundle unreadable or given twice, without items, or of another model.
fn checked_bundles(
    dirs: &[PathBuf],
    read: Vec<anyhow::Result<FieldBundle>>,
    base: Option<RecallModel>,
) -> anyhow::Result<(Vec<FieldBundle>, RecallModel)> {
    let mut bundles: Vec<FieldBundle> = Vec::new();
    for (d, b) in dirs.iter().zip(read) {
        let b = b?;
        if let Some(o) = bundles
            .iter()
            .find(|o| o.manifest_sha256 == b.manifest_sha256)
        {
            bail!(
                "--field {} is the same bundle as --field {} (one manifest): give each site once",
                d.display(),
                o.path.display()
            );
        }
        if b.items.is_empty() {
            bail!("--field {}: no reference item on the raster has a predicted detectability; it cannot calibrate anything", d.display());
        }
        bundles.push(b);
    }
    let base = match base {
        Some(m) => m.base(),
        None => bundles[0].model.clone(),
    };
    for b in &bundles {
        if b.model.classes != base.classes || b.model.detector != base.detector {
            bail!(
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
fn units_of(
    bundles: &[FieldBundle],
    base: &RecallModel,
) -> anyhow::Result<(Vec<Unit>, Vec<String>)> {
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
                bail!("--field {}: a reference item is predicted with class '{}', which the model does not have", b.path.display(), t.class);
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

/// The map settings the QA reports share; refused when they differ (the calibration
/// would correct no one map), none when one does not record them.
fn pooled_settings(
    bundles: &[FieldBundle],
) -> anyhow::Result<Option<clearsight::field::settings::MapSettings>> {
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
            bail!(
                "--field {}: its map was made with other settings than that of --field {} ({}); pool only reports made with the same settings",
                b.path.display(),
                bundles[0].path.display(),
                shifts.join("; ").replace("in the calibration", "there")
            );
        }
    }
    Ok(first.into_iter().next())
}

/// The units of an aggregated field table: one site per row.
fn from_table(path: &Path, base: Option<RecallModel>) -> anyhow::Result<Pooled> {
    let rows = read_field_table(path)?;
    let base = base.map_or_else(RecallModel::default, |m| m.base());
    let classes = row_classes(path, &rows, &base)?;
    let sha = clearsight::io::evidence::provenance::sha256_file(path)?;
    Ok(Pooled {
        title: path
            .file_name()
            .map_or("field table".into(), |n| n.to_string_lossy().into_owned()),
        site_names: rows.iter().map(|r| r.name.clone()).collect(),
        units: rows
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let c = classes[i];
                let height = base.classes[c].height_m;
                Unit::aggregated(i, c, r.predicted, r.hv_m, height, r.found, r.present)
            })
            .collect(),
        bundles: rows
            .iter()
            .map(|r| clearsight::field::calibration::BundleRef {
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

fn page(
    cal: &FieldCalibration,
    pooled: &Pooled,
    data: &Data,
    held_out: &[HeldOut],
    draws: usize,
) -> anyhow::Result<String> {
    let model = FieldModel::new(cal, draws);
    let items = data
        .units
        .iter()
        .map(|u| PageItem {
            site: u.site,
            class: u.class,
            predicted: u.predicted,
            calibrated: model.mean_probability(u.predicted, u.log_hv_ratio, u.class),
            found: u.found as u32,
            present: u.present as u32,
        })
        .collect();
    Ok(field_page(&FieldPageInput {
        title: pooled.title.clone(),
        detector: pooled.base.detector.clone(),
        calibration: cal,
        items,
        site_names: pooled.site_names.clone(),
        held_out,
    })?)
}

fn print_summary(a: &Args, cal: &FieldCalibration, p: &Pooled, held_out: &[HeldOut], quiet: bool) {
    outln!(
        "field calibration: {} sites, {} reference items, {} found",
        cal.sites,
        cal.items,
        cal.found
    );
    for s in &cal.selection {
        outln!(
            "  {:<15} held-out log-likelihood {}",
            s.form.name(),
            s.held_out_log_likelihood
                .map_or("—".into(), |l| format!("{l:.1}"))
        );
    }
    outln!("chosen: {}: {}", cal.method.name(), cal.reason);
    for (i, name) in cal.parameters.iter().enumerate() {
        outln!(
            "  {name} = {:.4} ± {:.4}",
            cal.coefficients[i],
            cal.covariance[i][i].max(0.0).sqrt()
        );
    }
    outln!(
        "  tau = {:.3} (95 % {:.3}–{:.3}), spread between sites on the logit scale",
        cal.tau,
        cal.tau_ci95[0],
        cal.tau_ci95[1]
    );
    if let Some(pr) = &cal.precision {
        outln!(
            "false positives: {} of {} used detections matched a reference item; P(real) = expit({:.3} + {:.3} (score − 0.5))",
            pr.real, pr.detections, pr.coefficients[0], pr.coefficients[1]
        );
    }
    if !held_out.is_empty() {
        outln!("each site left out in turn (calibrated on the others):");
        for h in held_out {
            outln!(
                "  {:<24} found {:>4} of {:>4}: expected {:>7.1}, 95 % {}–{} {}",
                p.site_names.get(h.site).map_or("?", String::as_str),
                h.found,
                h.present,
                h.expected,
                h.interval_95[0],
                h.interval_95[1],
                if h.covered { "holds" } else { "MISSES" }
            );
        }
        outln!(
            "  the interval holds the count at {} of {} sites",
            held_out.iter().filter(|h| h.covered).count(),
            held_out.len()
        );
    }
    if !quiet {
        eprintln!("wrote {}", a.output.display());
        if let Some(p) = &a.plot {
            eprintln!("wrote {}", p.display());
        }
    }
    super::print_warnings(&cal.warnings, quiet, None);
}
