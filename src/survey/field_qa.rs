//! QA against validated reference items (paper §3.2, Fig. 12): one-to-one matching of
//! the used detections to truth, each item's predicted detectability for its own class,
//! and field recall versus prediction.
//!
//! A reference item outside the raster's data extent is reported apart and takes no
//! part in matching, recall or the fit, exactly as detections outside it take no part in
//! the estimates (issue 10, item 7): the survey could not have found it.

use std::collections::BTreeMap;

use serde::Serialize;

use crate::geometry::items::{Item, Zone};
use crate::geometry::join::ZoneIndex;
use crate::survey::matching::{match_detections, Detection, MatchParams, MatchReport, TruthItem};
use crate::survey::qa::{field_recall, FieldRecallQa, QaItem, QaParams};
use crate::survey::sample::point_value;
use crate::survey::site::{Layers, SiteAnalysis, Status};

/// Whether a reference item takes part in QA.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TruthStatus {
    /// On the raster: matched, counted in recall and the fit.
    Used,
    /// Outside the raster's data extent: reported, never matched or counted.
    OutsideRaster,
}

/// One reference item with what QA found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthResult {
    /// The item as read.
    pub item: Item,
    /// Used, or outside the raster.
    pub status: TruthStatus,
    /// The class whose band predicted it.
    pub class_used: String,
    /// Whether its class was in the model.
    pub class_known: bool,
    /// Predicted detectability at its location (None outside the raster or on nodata).
    pub predicted: Option<f64>,
    /// Foliar cover above its class's height at its location, percent.
    pub fcover_pct: Option<f64>,
    /// Hv at its location, metres.
    pub hv_m: Option<f64>,
    /// The median Hv of the eight cells around its cell, metres: the vegetation it lies
    /// in, which a field calibration may use besides the prediction (its own cell's Hv
    /// is raised by the item itself).
    pub hv_around_m: Option<f64>,
    /// Whether a used detection matched it.
    pub found: bool,
    /// The id of the detection that matched it.
    pub detection: Option<String>,
    /// The id of the first zone (in the zones' order) its centre lies in; `None`
    /// outside every zone. A field calibration reads it to tell how far zones depart
    /// from their site ([`crate::field::zone_spread`]).
    pub zone: Option<String>,
}

/// Observed recall in a band of foliar cover (for the recall-vs-cover plot).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoverBin {
    /// Lower edge, percent.
    pub lower_pct: f64,
    /// Upper edge, percent.
    pub upper_pct: f64,
    /// Items in the band.
    pub count: usize,
    /// Share found, 0–1.
    pub recall: f64,
}

/// The QA results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QaResult {
    /// Matching parameters.
    pub match_params: MatchParams,
    /// Matching counts, per class and overall (indices refer to used detections and truth items).
    pub matching: MatchReport,
    /// Every reference item, in the order given (the readers' canonical order).
    pub truth: Vec<TruthResult>,
    /// Field recall versus prediction and calibration.
    pub field: FieldRecallQa,
    /// Observed recall by 10 % bands of cover.
    pub cover_bins: Vec<CoverBin>,
    /// Reference items of classes the model does not know → count (predicted with the reference class).
    pub unknown_classes: BTreeMap<String, usize>,
    /// Reference items outside the raster's data extent (not matched, not in recall).
    pub outside_raster: usize,
    /// For each detection of the analysis (its order), the id of the truth item it matched.
    pub detection_truth: Vec<Option<String>>,
}

/// Runs QA for the used detections of `analysis` against `truth`; `zones` are the
/// report's zones, in its order (each reference item records the first it lies in).
pub fn field_qa(
    layers: &Layers,
    analysis: &SiteAnalysis,
    truth: &[Item],
    zones: &[Zone],
    match_params: &MatchParams,
    qa_params: &QaParams,
) -> QaResult {
    let index = ZoneIndex::new(zones);
    let used: Vec<usize> = (0..analysis.detections.len())
        .filter(|&i| analysis.detections[i].status == Status::Used)
        .collect();
    let on_raster: Vec<usize> = (0..truth.len())
        .filter(|&k| {
            let (x, y) = truth[k].footprint.centre();
            layers.grid.holds(x, y)
        })
        .collect();
    let matching = match_on_raster(analysis, &used, truth, &on_raster, match_params);
    let mut unknown_classes = BTreeMap::new();
    let results: Vec<TruthResult> = truth
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let matched = matching.truth_detection[k].map(|d| used[d]);
            let mut r = truth_result(layers, analysis, t, matched);
            let (x, y) = t.footprint.centre();
            r.zone = index.zones_at(x, y).first().map(|&z| zones[z].id.clone());
            if !r.class_known {
                *unknown_classes
                    .entry(t.class.clone().unwrap_or_else(|| "(none)".into()))
                    .or_default() += 1;
            }
            r
        })
        .collect();
    let qa_items: Vec<QaItem> = results
        .iter()
        .filter(|r| r.status == TruthStatus::Used)
        .map(|r| QaItem {
            predicted: r.predicted.unwrap_or(f64::NAN),
            found: r.found,
        })
        .collect();
    let field = field_recall(&qa_items, qa_params);
    let mut detection_truth = vec![None; analysis.detections.len()];
    for (j, &i) in used.iter().enumerate() {
        detection_truth[i] = matching.detection_truth[j].map(|t| truth[t].id.clone());
    }
    QaResult {
        outside_raster: truth.len() - on_raster.len(),
        match_params: *match_params,
        matching,
        cover_bins: cover_bins(&results),
        truth: results,
        field,
        unknown_classes,
        detection_truth,
    }
}

/// The used detections (`used`, indices into the analysis's) matched one to one to the
/// reference items on the raster (`on_raster`, indices into `truth`); the report's
/// indices refer to used detections and to all of `truth`.
fn match_on_raster(
    analysis: &SiteAnalysis,
    used: &[usize],
    truth: &[Item],
    on_raster: &[usize],
    match_params: &MatchParams,
) -> MatchReport {
    let dets: Vec<Detection> = used
        .iter()
        .map(|&i| {
            let d = &analysis.detections[i].item;
            Detection {
                class: d.class.clone().unwrap_or_default(),
                score: d.score.unwrap_or(1.0),
                footprint: d.footprint,
            }
        })
        .collect();
    let items: Vec<TruthItem> = on_raster
        .iter()
        .map(|&k| TruthItem {
            class: truth[k].class.clone().unwrap_or_default(),
            footprint: truth[k].footprint,
        })
        .collect();
    let mut matching = match_detections(&dets, &items, match_params);
    // Indices into the items on the raster, back to indices into all the truth.
    let mut truth_detection = vec![None; truth.len()];
    for (j, &k) in on_raster.iter().enumerate() {
        truth_detection[k] = matching.truth_detection[j];
    }
    for m in &mut matching.matches {
        m.truth = on_raster[m.truth];
    }
    for t in matching.detection_truth.iter_mut().flatten() {
        *t = on_raster[*t];
    }
    matching.truth_detection = truth_detection;
    matching
}

/// A reference item with the map's values at it and the detection that matched it
/// (`matched`, an index into the analysis's detections).
fn truth_result(
    layers: &Layers,
    analysis: &SiteAnalysis,
    t: &Item,
    matched: Option<usize>,
) -> TruthResult {
    let (li, known) = layers.layer_for(t.class.as_deref());
    let layer = &layers.classes[li];
    let (x, y) = t.footprint.centre();
    let status = if layers.grid.holds(x, y) {
        TruthStatus::Used
    } else {
        TruthStatus::OutsideRaster
    };
    let at = |band: Option<ndarray::ArrayView2<f32>>| {
        band.and_then(|b| point_value(layers.grid, b, x, y))
            .map(f64::from)
    };
    TruthResult {
        item: t.clone(),
        status,
        class_used: layer.class.name.clone(),
        class_known: known,
        predicted: point_value(layers.grid, layer.detectability, x, y).map(f64::from),
        fcover_pct: at(layer.fcover),
        hv_m: at(layers.hv),
        hv_around_m: at(layers.hv_around),
        found: matched.is_some(),
        detection: matched.map(|d| analysis.detections[d].item.id.clone()),
        zone: None,
    }
}

/// Observed recall by 10 % bands of cover, for bands holding at least one item.
fn cover_bins(results: &[TruthResult]) -> Vec<CoverBin> {
    let mut bins = [(0usize, 0usize); 10];
    for r in results.iter().filter(|r| r.status == TruthStatus::Used) {
        if let Some(f) = r.fcover_pct.filter(|f| f.is_finite()) {
            let b = ((f / 10.0).floor() as usize).min(9);
            bins[b].0 += 1;
            bins[b].1 += r.found as usize;
        }
    }
    bins.iter()
        .enumerate()
        .filter(|(_, (n, _))| *n > 0)
        .map(|(i, &(n, found))| CoverBin {
            lower_pct: 10.0 * i as f64,
            upper_pct: 10.0 * (i + 1) as f64,
            count: n,
            recall: found as f64 / n as f64,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::grid::Grid;
    use crate::geometry::items::{grid_zones, Footprint};
    use crate::model::{ObjectClass, RecallCurve};
    use crate::survey::remaining::{Hyper, RankBy};
    use crate::survey::site::{analyse, ClassLayer, SiteParams};
    use crate::survey::zone::EstimateParams;

    #[test]
    fn truth_items_are_predicted_matched_and_binned() {
        let g = Grid {
            width: 2,
            height: 1,
            geotransform: [0.0, 1.0, 0.0, 1.0, 0.0, -1.0],
            crs_wkt: String::new(),
            partial_px: None,
            metres_per_unit: 1.0,
        };
        let det = ndarray::arr2(&[[0.9f32, 0.2]]);
        let cover = ndarray::arr2(&[[5.0f32, 55.0]]);
        let layers = Layers {
            grid: &g,
            classes: vec![ClassLayer {
                class: ObjectClass {
                    name: "A".into(),
                    height_m: 0.02,
                    curve: RecallCurve::PAPER,
                },
                detectability: det.view(),
                fcover: Some(cover.view()),
            }],
            reference: 0,
            hv: None,
            hv_around: None,
            field: None,
        };
        let pt = |id: &str, class: &str, x: f64, score: Option<f64>| Item {
            id: id.into(),
            class: Some(class.into()),
            score,
            footprint: Footprint::Point { x, y: 0.5 },
            feature: 1,
        };
        let dets = vec![pt("d1", "A", 0.3, Some(0.9)), pt("d2", "A", 1.6, Some(0.1))];
        let truth = vec![pt("t1", "A", 0.35, None), pt("t2", "Z", 1.5, None)];
        let params = SiteParams {
            min_score: 0.25,
            estimate: EstimateParams::default(),
            rank_by: RankBy::RemainingPerHa,
            density: Hyper::EmpiricalBayes(Default::default()),
            calibration: crate::survey::site::CalibrationSource::MapAsIs,
        };
        let zones = grid_zones((0.0, 0.0, 2.0, 1.0), 1.0);
        let a = analyse(&layers, &dets, &zones, &params).unwrap();
        let q = field_qa(
            &layers,
            &a,
            &truth,
            &zones,
            &MatchParams::default(),
            &QaParams {
                window: 2,
                n_bins: 10,
            },
        );
        // d2 scores below 0.25 so it cannot find t2.
        assert_eq!(q.truth[0].detection.as_deref(), Some("d1"));
        assert!(!q.truth[1].found);
        assert_eq!(q.truth[0].predicted, Some(0.9f32 as f64));
        assert_eq!(q.truth[1].predicted, Some(0.2f32 as f64));
        assert_eq!(q.unknown_classes.get("Z"), Some(&1));
        assert_eq!(q.detection_truth, vec![Some("t1".to_string()), None]);
        // t1 at x 0.35 lies in the first cell, t2 at x 1.5 in the second.
        assert_eq!(
            (q.truth[0].zone.as_deref(), q.truth[1].zone.as_deref()),
            (Some(zones[0].id.as_str()), Some(zones[1].id.as_str()))
        );
        assert_eq!(q.matching.overall.true_positives, 1);
        assert_eq!(q.matching.overall.false_negatives, 1);
        assert_eq!(q.cover_bins.len(), 2);
        assert_eq!(
            (q.cover_bins[0].lower_pct, q.cover_bins[0].recall),
            (0.0, 1.0)
        );
        assert_eq!(
            (q.cover_bins[1].lower_pct, q.cover_bins[1].recall),
            (50.0, 0.0)
        );
    }
}
