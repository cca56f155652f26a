//! `clearsight calibrate --field DIR … | --field-table CSV` as a library call: a
//! [`FieldCalibrationRequest`] in; the map calibrated against field truth pooled over
//! sites ([`super::pool`]); the base model with a `[field_calibration]` table written
//! out, and with a plot path the calibration's page ([`FieldOutputs`]).

use std::path::PathBuf;

use crate::error::{refuse, Context, Result};
use crate::field::calibration::{fit_calibration_with, FitOptions};
use crate::field::pool::{self, Pooled};
use crate::field::precision::fit_precision;
use crate::field::validate::HeldOut;
use crate::field::zone_spread::{zone_spread, MIN_ZONES};
use crate::field::{Data, FieldCalibration};
use crate::io::atomic::write_all_atomic;
use crate::io::targets::check_targets;
use crate::model::RecallModel;
use crate::progress::{counted, Progress};
use crate::report::field_page::{field_page, FieldPageInput, PageItem};
use crate::survey::calibrated::{FieldModel, DRAW_SEED};

pub use super::request::{FieldCalibrationRequest, FieldTruth, MIN_DRAWS};

/// What a field calibration fitted and wrote.
#[derive(Debug, Clone)]
pub struct FieldOutputs {
    /// The calibration, as the model file keeps it (its warnings among it).
    pub calibration: FieldCalibration,
    /// Each site left out in turn, estimated from the others (none with one site).
    pub held_out: Vec<HeldOut>,
    /// The files written: the model, then the page if asked for.
    pub written: Vec<PathBuf>,
}

/// Pools the request's field truth, fits the calibration and writes the model (and
/// page). Progress: the reports read, then the folds fitted.
///
/// # Errors
/// Too few draws; outputs that exist (without `force`) or would replace an input;
/// unreadable, tampered or truthless folders, mismatched models, a bad table, data no
/// calibration fits; nothing is written then.
pub fn run(r: &FieldCalibrationRequest, progress: &mut dyn Progress) -> Result<FieldOutputs> {
    if r.draws < MIN_DRAWS {
        refuse!("--draws {}: give at least {MIN_DRAWS}", r.draws);
    }
    check(r)?;
    let base = r.model.as_deref().map(RecallModel::from_file).transpose()?;
    let pooled = match &r.truth {
        FieldTruth::Table(t) => pool::from_table(t, base)?,
        FieldTruth::Reports(dirs) => pool::from_reports(dirs, base, progress)?,
    };
    let classes: Vec<String> = pooled.base.classes.iter().map(|c| c.name.clone()).collect();
    let data = Data::new(pooled.units.clone(), classes.len());
    let folds = FitOptions::folds(&data, &classes);
    let fitted = counted(progress, "folds fitted", folds, |fold_done| {
        let opts = FitOptions {
            refits: r.refits,
            draws: r.draws,
            seed: DRAW_SEED,
            fold_done,
        };
        fit_calibration_with(&data, &classes, &opts)
    })
    .context("fitting the field calibration")?;
    let mut cal = finished(fitted.calibration, &pooled)?;
    with_zone_spread(&mut cal, &pooled, classes.len());
    let model = RecallModel {
        field_calibration: Some(cal.clone()),
        ..pooled.base.clone()
    };
    let text = model.to_checked_toml(None, &r.output)?;
    let mut files = vec![(r.output.clone(), text)];
    if let Some(p) = &r.plot {
        let page = page(&cal, &pooled, &data, &fitted.held_out, r.draws)?;
        files.push((p.clone(), crate::text::visible(&page)));
    }
    write_all_atomic(&files)?;
    Ok(FieldOutputs {
        calibration: cal,
        held_out: fitted.held_out,
        written: r.outputs(),
    })
}

/// The outputs may be written: none replaces an input, none exists (unless `force`).
fn check(r: &FieldCalibrationRequest) -> Result<()> {
    let inputs = r.inputs();
    let inputs: Vec<(&str, &std::path::Path)> =
        inputs.iter().map(|(o, p)| (*o, p.as_path())).collect();
    let outputs = r.outputs();
    let outputs: Vec<&std::path::Path> = outputs.iter().map(PathBuf::as_path).collect();
    check_targets(&inputs, &outputs, r.force)
}

/// The fitted calibration with what the pooling noted, the evidence it rests on, the
/// map settings it corrects and the detections' precision.
///
/// # Errors
/// A precision that cannot be fitted (no detection matched a reference item).
fn finished(mut cal: FieldCalibration, pooled: &Pooled) -> Result<FieldCalibration> {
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
    Ok(cal)
}

/// The calibration with the spread of its zones' departures from their site's curve,
/// when the QA reports record zones enough to tell it ([`zone_spread`]), or a warning
/// (also when its fits fail: the calibration itself stands without it).
fn with_zone_spread(cal: &mut FieldCalibration, pooled: &Pooled, n_classes: usize) {
    match zone_spread(cal.method, &pooled.units, &pooled.zones, n_classes) {
        Err(e) => cal.warnings.push(format!(
            "the spread between zones could not be fitted ({e}): a report's zones are taken to follow their site's curve exactly"
        )),
        Ok(Some(s)) => {
            cal.tau_zone = s.tau;
            cal.tau_zone_from = s.zones;
            cal.formula
                .push_str(" + v_zone, v_zone ~ N(0, tau_zone^2)");
        }
        Ok(None) => cal.warnings.push(format!(
            "the QA data do not tell zones apart (fewer than {MIN_ZONES} zones, or fewer than two sites with two zones or more, in reports that record each reference item's zone): a report's zones are taken to follow their site's curve exactly"
        )),
    }
}

/// The calibration's page: every unit's prediction beside its calibrated probability
/// and outcome, the held-out check.
fn page(
    cal: &FieldCalibration,
    pooled: &Pooled,
    data: &Data,
    held_out: &[HeldOut],
    draws: usize,
) -> Result<String> {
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
        site_names: pooled.bundles.iter().map(|b| b.site.clone()).collect(),
        held_out,
    })?)
}
