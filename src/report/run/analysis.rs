//! The site's analysis from what was read: which calibration weighs the finds, the
//! layers of each class, the figures per zone, the field QA against the truth, and
//! every warning in the order the report shows them.

use ndarray::Array2;

use crate::error::Context;
use crate::field::FieldCalibration;
use crate::geometry::items::Item;
use crate::report::map::MAX_MARKERS;
use crate::survey::calibrated::FieldModel;
use crate::survey::field_qa::{field_qa, QaResult, TruthStatus};
use crate::survey::matching::MatchParams;
use crate::survey::qa::QaParams;
use crate::survey::remaining::Hyper;
use crate::survey::site::{
    analyse, CalibrationSource, ClassLayer, Layers, SiteAnalysis, SiteParams,
};
use crate::survey::zone::EstimateParams;
use crate::terrain::surroundings::neighbour_median;
use crate::{Error, Result};

use super::inputs::Inputs;
use super::layers::ClassBands;
use super::request::{ReportRequest, Weighing};
use super::{placement, settings, warnings};

/// Which calibration weighs the finds, and what choosing it noted.
pub(super) struct Calibration {
    /// Where it comes from.
    pub source: CalibrationSource,
    /// The paper's Table 1 fitted, when that is the calibration.
    table1: Option<FieldCalibration>,
    /// Warnings of map settings other than the calibration's.
    pub notes: Vec<String>,
    /// Hv around each cell, when the raster has Hv.
    pub hv_around: Option<Array2<f32>>,
}

/// Chooses the calibration: the model's own, else the paper's Table 1, or none with
/// [`Weighing::MapAsIs`].
///
/// # Errors
/// Map settings other than the calibration's (unless allowed); a calibration that
/// uses Hv on a raster without it.
pub(super) fn calibration(req: &ReportRequest, inputs: &Inputs) -> Result<Calibration> {
    let notes = settings::check_calibration(
        &inputs.model,
        req.model.as_deref(),
        &inputs.map_settings,
        req.allow_calibration_mismatch,
    )?;
    let hv = inputs.bands.iter().find(|b| b.description == "hv_m");
    let own = inputs.model.field_calibration.as_ref();
    let source = match (own, req.weighing) {
        (_, Weighing::MapAsIs) => CalibrationSource::MapAsIs,
        (Some(_), Weighing::Calibrated) => CalibrationSource::Field,
        (None, Weighing::Calibrated) => CalibrationSource::Table1,
    };
    let table1 = match source {
        CalibrationSource::Table1 => Some(
            crate::field::table1::calibration(&inputs.model.default_class, hv.is_some())
                .map_err(|e| Error::Refused(e.to_string()))
                .context("fitting the default calibration to the paper's Table 1")?,
        ),
        _ => None,
    };
    let own_used = own.filter(|_| source == CalibrationSource::Field);
    if own_used.is_some() && hv.is_none() && own_used.is_some_and(|c| c.method.uses_hv()) {
        return Err(Error::Refused("the model's field calibration uses Hv, but the detectability raster has no hv_m band: make the raster with `clearsight detectability`, or give the DSM with --dsm".into()));
    }
    Ok(Calibration {
        source,
        table1,
        notes,
        hv_around: hv.map(|b| neighbour_median(b.values.view())),
    })
}

/// The field model of the chosen calibration, with `draws` draws.
pub(super) fn field_model<'c>(
    inputs: &'c Inputs,
    cal: &'c Calibration,
    draws: usize,
) -> Option<FieldModel<'c>> {
    let own = match cal.source {
        CalibrationSource::Field => inputs.model.field_calibration.as_ref(),
        _ => None,
    };
    own.or(cal.table1.as_ref())
        .map(|c| FieldModel::new(c, draws))
}

/// The layers of each class in `classes`, the reference class's first among equals.
pub(super) fn layers<'a>(
    inputs: &'a Inputs,
    classes: &ClassBands,
    cal: &'a Calibration,
    field: Option<&'a FieldModel<'a>>,
) -> Layers<'a> {
    let reference = classes
        .iter()
        .position(|(c, _, _)| c.name == inputs.model.default_class)
        .unwrap_or(0);
    let hv = inputs.bands.iter().find(|b| b.description == "hv_m");
    Layers {
        grid: &inputs.grid,
        classes: classes
            .iter()
            .map(|(c, d, f)| ClassLayer {
                class: c.clone(),
                detectability: inputs.bands[*d].values.view(),
                fcover: f.map(|i| inputs.bands[i].values.view()),
            })
            .collect(),
        reference,
        hv: hv.map(|b| b.values.view()),
        hv_around: cal.hv_around.as_ref().map(|a| a.view()),
        field,
    }
}

/// The site's figures, the field QA and every warning.
pub(super) struct Analysed {
    /// Per zone, per detection, for the site.
    pub analysis: SiteAnalysis,
    /// The field QA, with a truth.
    pub qa: Option<QaResult>,
    /// The parameters of the analysis.
    pub params: SiteParams,
    /// Every warning, in the order the report shows them.
    pub warnings: Vec<String>,
}

/// Analyses the site on `layers` and checks the detections against the truth.
///
/// # Errors
/// Zones or detections that miss the raster (said where they lie); `--window 0`.
pub(super) fn analyse_site(
    req: &ReportRequest,
    inputs: &Inputs,
    layers: &Layers,
    cal: &Calibration,
    band_notes: Vec<String>,
) -> Result<Analysed> {
    let params = SiteParams {
        min_score: req.min_score,
        estimate: EstimateParams {
            min_detectability: req.min_detectability,
            ..Default::default()
        },
        rank_by: req.rank_by,
        density: match req.density_prior {
            None => Hyper::EmpiricalBayes(Default::default()),
            Some(d) => Hyper::Given(d),
        },
        calibration: cal.source,
    };
    let analysis = analyse(layers, &inputs.detections, &inputs.zones, &params)
        .map_err(|e| placement::explain(e, req, &inputs.grid, &inputs.zones, &inputs.detections))?;
    let reference_name = layers.classes[layers.reference].class.name.clone();
    let mut warnings = inputs.warnings.clone();
    warnings.extend(band_notes);
    let places = placement::where_outside(&analysis, &inputs.zones, &inputs.grid);
    warnings.extend(warnings::analysis_warnings(
        &analysis,
        &reference_name,
        &params,
        places,
    ));
    if let Some(c) = &inputs.model.field_calibration {
        warnings.extend(c.warnings.iter().map(|w| format!("field calibration: {w}")));
    }
    warnings.extend(cal.notes.iter().cloned());
    warnings.extend(markers_note(&inputs.detections, inputs.truth.as_deref()));
    let qa = match &inputs.truth {
        Some(t) => Some(qa(req, inputs, layers, &analysis, t, &mut warnings)?),
        None => None,
    };
    Ok(Analysed {
        analysis,
        qa,
        params,
        warnings,
    })
}

/// The note that the map thins its markers, when it must.
fn markers_note(detections: &[Item], truth: Option<&[Item]>) -> Option<String> {
    let markers = detections.len() + truth.map_or(0, <[Item]>::len);
    (markers > MAX_MARKERS).then(|| format!(
        "the map draws an evenly spaced {} of {markers} markers so that it stays readable; every detection is in detections.geojson and counted in the figures",
        markers.div_ceil(markers.div_ceil(MAX_MARKERS))
    ))
}

/// The field QA of the detections against the truth `t`, its warnings added.
fn qa(
    req: &ReportRequest,
    inputs: &Inputs,
    layers: &Layers,
    analysis: &SiteAnalysis,
    t: &[Item],
    warnings: &mut Vec<String>,
) -> Result<QaResult> {
    if req.window == 0 {
        return Err(Error::Refused(
            "--window 0: give the number of reference items per rolling window, e.g. 30".into(),
        ));
    }
    let mp = MatchParams {
        tolerance_m: req.match_distance.metres(),
        metres_per_unit: inputs.grid.metres_per_unit,
        ..Default::default()
    };
    let qp = QaParams {
        window: req.window,
        n_bins: 10,
    };
    let q = field_qa(layers, analysis, t, &inputs.zones, &mp, &qp);
    if q.outside_raster > 0 {
        warnings.push(format!("{} reference items lie outside the raster and are left out of matching and recall (listed with status outside_raster in truth.geojson)", q.outside_raster));
    }
    if analysis.outside.is_some() {
        warnings.extend(outside_zones_note(&q));
    }
    let reference_name = &layers.classes[layers.reference].class.name;
    for (class, n) in &q.unknown_classes {
        warnings.push(format!("{n} reference items of class '{class}', which the model does not know, are predicted with the {reference_name} detectability"));
    }
    if q.field.rolling.is_none() {
        warnings.push(format!("only {} reference items with a prediction: fewer than the rolling window of {}, so no rolling curve", q.field.n_items, req.window));
    }
    Ok(q)
}

/// The note of reference items outside every zone, if any are.
fn outside_zones_note(q: &QaResult) -> Option<String> {
    let (mut all, mut missed) = (0, 0);
    for t in q.truth.iter().filter(|t| t.status == TruthStatus::Used) {
        if t.zone.is_none() {
            all += 1;
            missed += usize::from(!t.found);
        }
    }
    (all > 0).then(|| format!("{all} reference items lie outside every zone ({missed} of them missed): they are in the 'outside zones' row and the site's figures, not in any zone's"))
}
