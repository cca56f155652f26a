//! One-to-one matching of detections to ground-truth items, and the counts that follow:
//! true and false positives, false negatives, recall and precision, overall and per class
//! (issue 3, "QA when --truth is given").
//!
//! Matching locates objects and ignores class by default: a detection labelled with the
//! wrong class still found the item, and the mislabel is counted as a class confusion.
//! Per class, a truth item's class decides where it counts as found (TP) or missed (FN);
//! a detection's own class decides where it counts as matched or false (FP).

use std::collections::BTreeMap;

use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{RTree, AABB};
use serde::Serialize;

pub use crate::geometry::items::Footprint;

/// One detector output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Detection {
    /// Class label as the detector gave it.
    pub class: String,
    /// Confidence score; higher is matched first (NaN last).
    pub score: f64,
    /// The detection's box (or point).
    pub footprint: Footprint,
}

/// One validated reference item.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TruthItem {
    /// Class of the item.
    pub class: String,
    /// The item's point, or its box.
    pub footprint: Footprint,
}

/// Matching rules, with defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MatchParams {
    /// Least IoU for a box detection to match a box truth item (0.5).
    pub iou_threshold: f64,
    /// Greatest centre-to-centre distance for a match, metres (0.5 m).
    pub tolerance_m: f64,
    /// When true a detection can only match an item of its own class (false).
    pub class_must_agree: bool,
    /// Ground metres per unit of the coordinates (1 unless the CRS is in feet or Web
    /// Mercator: [`crate::geometry::grid::Grid::metres_per_unit`]).
    pub metres_per_unit: f64,
}

impl Default for MatchParams {
    fn default() -> Self {
        MatchParams {
            iou_threshold: 0.5,
            tolerance_m: 0.5,
            class_must_agree: false,
            metres_per_unit: 1.0,
        }
    }
}

/// Which rule admitted a match (the first that holds, in this order).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum MatchRule {
    /// Box detection and box truth with IoU at or above the threshold.
    Iou,
    /// The detection's box contains the item's point (a box item's centre).
    Covers,
    /// Centres within the tolerance.
    Distance,
}

/// One matched pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Match {
    /// Index into the detections.
    pub detection: usize,
    /// Index into the truth items.
    pub truth: usize,
    /// The rule that admitted it.
    pub rule: MatchRule,
    /// IoU of the two boxes (0 unless both are boxes).
    pub iou: f64,
    /// Centre-to-centre distance, metres.
    pub distance_m: f64,
}

/// TP / FP / FN with recall and precision.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Counts {
    /// Truth items found.
    pub true_positives: usize,
    /// Detections matched to an item (equals `true_positives` overall).
    pub matched_detections: usize,
    /// Detections matched to nothing.
    pub false_positives: usize,
    /// Truth items not found.
    pub false_negatives: usize,
    /// `TP / (TP + FN)`; `None` with no truth items.
    pub recall: Option<f64>,
    /// `matched / (matched + FP)`; `None` with no detections.
    pub precision: Option<f64>,
}

/// Matched pairs whose classes differ, by class pair.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ClassConfusion {
    /// The truth item's class.
    pub truth_class: String,
    /// The detection's class.
    pub detection_class: String,
    /// Pairs.
    pub count: usize,
}

/// The outcome of [`match_detections`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MatchReport {
    /// Matched pairs, in matching order (descending score).
    pub matches: Vec<Match>,
    /// Per detection, the truth item it matched.
    pub detection_truth: Vec<Option<usize>>,
    /// Per truth item, the detection that matched it.
    pub truth_detection: Vec<Option<usize>>,
    /// All classes together.
    pub overall: Counts,
    /// By class: TP and FN under the truth class, matched and FP under the detection's.
    pub per_class: BTreeMap<String, Counts>,
    /// Matched pairs with differing classes, sorted by class names.
    pub confusions: Vec<ClassConfusion>,
}

type Indexed = GeomWithData<Rectangle<[f64; 2]>, usize>;

/// Matches detections to truth items one to one, greedily by descending score (ties by
/// position). A detection may match an unmatched item when its box covers the item's
/// point, or both are boxes with IoU ≥ `iou_threshold`, or their centres are within
/// `tolerance_m`; of the candidates it takes the one with the highest IoU, then the
/// nearest, then the first. Items or detections with a non-finite coordinate never
/// match (they count as FN / FP).
///
/// # Runtime
/// O((d + t) log t) for d detections and t items, plus the candidates each detection's
/// search window returns (an R-tree over the items).
pub fn match_detections(
    detections: &[Detection],
    truth: &[TruthItem],
    params: &MatchParams,
) -> MatchReport {
    let tol = if params.tolerance_m.is_finite() {
        params.tolerance_m.max(0.0)
    } else {
        0.0
    };
    let mpu = if params.metres_per_unit.is_finite() && params.metres_per_unit > 0.0 {
        params.metres_per_unit
    } else {
        1.0
    };
    let tree: RTree<Indexed> = RTree::bulk_load(
        truth
            .iter()
            .enumerate()
            .filter(|(_, t)| t.footprint.is_finite())
            .map(|(i, t)| {
                let [lo, hi] = t.footprint.bounds();
                GeomWithData::new(Rectangle::from_corners(lo, hi), i)
            })
            .collect(),
    );
    let mut truth_detection = vec![None; truth.len()];
    let mut detection_truth = vec![None; detections.len()];
    let mut matches = Vec::new();
    for di in score_order(detections) {
        let det = &detections[di];
        if !det.footprint.is_finite() {
            continue;
        }
        let best = tree
            .locate_in_envelope_intersecting(&search_window(&det.footprint, tol / mpu))
            .map(|g| g.data)
            .filter(|&ti| truth_detection[ti].is_none())
            .filter(|&ti| !params.class_must_agree || truth[ti].class == det.class)
            .filter_map(|ti| admit(det, &truth[ti], ti, di, params.iou_threshold, tol, mpu))
            .min_by(|a, b| {
                b.iou
                    .total_cmp(&a.iou)
                    .then(a.distance_m.total_cmp(&b.distance_m))
                    .then(a.truth.cmp(&b.truth))
            });
        if let Some(m) = best {
            truth_detection[m.truth] = Some(di);
            detection_truth[di] = Some(m.truth);
            matches.push(m);
        }
    }
    let (overall, per_class, confusions) = tally(detections, truth, &matches);
    MatchReport {
        matches,
        detection_truth,
        truth_detection,
        overall,
        per_class,
        confusions,
    }
}

/// Detection indices by descending score, NaN scores last, ties by position.
fn score_order(detections: &[Detection]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..detections.len()).collect();
    let score = |i: usize| Some(detections[i].score).filter(|s| !s.is_nan());
    order.sort_by(|&a, &b| match (score(a), score(b)) {
        (Some(x), Some(y)) => y.total_cmp(&x).then(a.cmp(&b)),
        (x, y) => y.is_some().cmp(&x.is_some()).then(a.cmp(&b)),
    });
    order
}

/// The detection's box grown to include the square of side 2·tol around its centre.
fn search_window(f: &Footprint, tol: f64) -> AABB<[f64; 2]> {
    let [lo, hi] = f.bounds();
    let c = centre(f);
    AABB::from_corners(
        [lo[0].min(c[0] - tol), lo[1].min(c[1] - tol)],
        [hi[0].max(c[0] + tol), hi[1].max(c[1] + tol)],
    )
}

/// The match of `det` to `item`, if a rule admits it.
fn admit(
    det: &Detection,
    item: &TruthItem,
    ti: usize,
    di: usize,
    iou_min: f64,
    tol: f64,
    mpu: f64,
) -> Option<Match> {
    let (a, b) = (det.footprint, item.footprint);
    let iou = if a.is_box() && b.is_box() {
        iou(&a, &b)
    } else {
        0.0
    };
    let (ca, cb) = (centre(&a), centre(&b));
    let distance_m = (ca[0] - cb[0]).hypot(ca[1] - cb[1]) * mpu;
    let [lo, hi] = a.bounds();
    let covers = a.is_box() && (lo[0]..=hi[0]).contains(&cb[0]) && (lo[1]..=hi[1]).contains(&cb[1]);
    let rule = if a.is_box() && b.is_box() && iou >= iou_min {
        MatchRule::Iou
    } else if covers {
        MatchRule::Covers
    } else if distance_m <= tol {
        MatchRule::Distance
    } else {
        return None;
    };
    Some(Match {
        detection: di,
        truth: ti,
        rule,
        iou,
        distance_m,
    })
}

/// Intersection over union of two boxes; 0 when either has no area.
pub fn iou(a: &Footprint, b: &Footprint) -> f64 {
    let ([alo, ahi], [blo, bhi]) = (a.bounds(), b.bounds());
    let w = (ahi[0].min(bhi[0]) - alo[0].max(blo[0])).max(0.0);
    let h = (ahi[1].min(bhi[1]) - alo[1].max(blo[1])).max(0.0);
    let inter = w * h;
    let area = |lo: [f64; 2], hi: [f64; 2]| (hi[0] - lo[0]) * (hi[1] - lo[1]);
    let union = area(alo, ahi) + area(blo, bhi) - inter;
    if union > 0.0 {
        inter / union
    } else {
        0.0
    }
}

/// Overall and per-class counts and the class confusions of a set of matches.
fn tally(
    detections: &[Detection],
    truth: &[TruthItem],
    matches: &[Match],
) -> (Counts, BTreeMap<String, Counts>, Vec<ClassConfusion>) {
    let mut per_class: BTreeMap<String, Counts> = BTreeMap::new();
    let mut truth_found = vec![false; truth.len()];
    let mut det_matched = vec![false; detections.len()];
    let mut confusions: BTreeMap<(String, String), usize> = BTreeMap::new();
    for m in matches {
        truth_found[m.truth] = true;
        det_matched[m.detection] = true;
        let (tc, dc) = (&truth[m.truth].class, &detections[m.detection].class);
        if tc != dc {
            *confusions.entry((tc.clone(), dc.clone())).or_default() += 1;
        }
    }
    for (t, &found) in truth.iter().zip(&truth_found) {
        let c = per_class.entry(t.class.clone()).or_default();
        if found {
            c.true_positives += 1
        } else {
            c.false_negatives += 1
        }
    }
    for (d, &matched) in detections.iter().zip(&det_matched) {
        let c = per_class.entry(d.class.clone()).or_default();
        if matched {
            c.matched_detections += 1
        } else {
            c.false_positives += 1
        }
    }
    let mut overall = Counts::default();
    for c in per_class.values_mut() {
        overall.true_positives += c.true_positives;
        overall.matched_detections += c.matched_detections;
        overall.false_positives += c.false_positives;
        overall.false_negatives += c.false_negatives;
        finish(c);
    }
    finish(&mut overall);
    let confusions = confusions
        .into_iter()
        .map(|((truth_class, detection_class), count)| ClassConfusion {
            truth_class,
            detection_class,
            count,
        })
        .collect();
    (overall, per_class, confusions)
}

/// Fills in recall and precision from the counts.
fn finish(c: &mut Counts) {
    let ratio = |num: usize, den: usize| (den > 0).then(|| num as f64 / den as f64);
    c.recall = ratio(c.true_positives, c.true_positives + c.false_negatives);
    c.precision = ratio(
        c.matched_detections,
        c.matched_detections + c.false_positives,
    );
}

#[cfg(test)]
mod tests;

/// The point, or the box's centre, as `[x, y]`.
fn centre(f: &Footprint) -> [f64; 2] {
    let (x, y) = f.centre();
    [x, y]
}
