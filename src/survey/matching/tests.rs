//! Tests of the detection–truth matching on hand-built scenes and against a brute-force
//! greedy matcher.

use super::*;
use proptest::prelude::*;

fn boxed(class: &str, score: f64, xmin: f64, ymin: f64, xmax: f64, ymax: f64) -> Detection {
    Detection {
        class: class.into(),
        score,
        footprint: Footprint::Box {
            xmin,
            ymin,
            xmax,
            ymax,
        },
    }
}

fn point(class: &str, x: f64, y: f64) -> TruthItem {
    TruthItem {
        class: class.into(),
        footprint: Footprint::Point { x, y },
    }
}

#[test]
fn two_detections_on_one_item_give_one_tp_and_one_fp() {
    let truth = [point("PFM-1", 1.0, 1.0)];
    let dets = [
        boxed("PFM-1", 0.6, 0.9, 0.9, 1.1, 1.1),
        boxed("PFM-1", 0.9, 0.8, 0.8, 1.2, 1.2),
    ];
    let r = match_detections(&dets, &truth, &MatchParams::default());
    assert_eq!(
        (
            r.overall.true_positives,
            r.overall.false_positives,
            r.overall.false_negatives
        ),
        (1, 1, 0)
    );
    // The higher score matches, whatever its position.
    assert_eq!(r.detection_truth, [None, Some(0)]);
    assert_eq!(r.truth_detection, [Some(1)]);
    assert_eq!(
        (r.overall.recall, r.overall.precision),
        (Some(1.0), Some(0.5))
    );
}

#[test]
fn a_box_over_two_items_finds_only_one() {
    let truth = [point("PFM-1", 0.2, 0.5), point("PFM-1", 0.55, 0.5)];
    let dets = [boxed("PFM-1", 0.9, 0.0, 0.0, 1.0, 1.0)];
    let r = match_detections(&dets, &truth, &MatchParams::default());
    assert_eq!(
        (r.overall.true_positives, r.overall.false_negatives),
        (1, 1)
    );
    // Both covered, neither a box: the nearer to the centre (0.5, 0.5) wins.
    assert_eq!(r.matches[0].truth, 1);
    assert_eq!(r.matches[0].rule, MatchRule::Covers);
    assert_eq!(r.overall.recall, Some(0.5));
}

#[test]
fn far_detections_are_false_positives() {
    let truth = [point("PFM-1", 0.0, 0.0)];
    let dets = [
        boxed("PFM-1", 0.9, 5.0, 5.0, 5.2, 5.2),
        boxed("PFM-1", 0.5, 0.6, -0.1, 0.8, 0.1),
    ];
    // The second box's centre is 0.7 m away: beyond the 0.5 m tolerance.
    let r = match_detections(&dets, &truth, &MatchParams::default());
    assert_eq!(
        (
            r.overall.true_positives,
            r.overall.false_positives,
            r.overall.false_negatives
        ),
        (0, 2, 1)
    );
    assert_eq!(
        (r.overall.recall, r.overall.precision),
        (Some(0.0), Some(0.0))
    );
    let wide = MatchParams {
        tolerance_m: 0.75,
        ..MatchParams::default()
    };
    let r = match_detections(&dets, &truth, &wide);
    assert_eq!(r.matches[0].rule, MatchRule::Distance);
    assert!((r.matches[0].distance_m - 0.7).abs() < 1e-12);
}

#[test]
fn greedy_order_by_score_decides() {
    // Detection A covers items X (nearer) and Y; detection B covers only X.
    let truth = [point("m", 1.0, 0.5), point("m", 0.2, 0.5)];
    let a = |s| boxed("m", s, 0.0, 0.0, 1.6, 1.0);
    let b = |s| boxed("m", s, 0.8, 0.0, 1.2, 1.0);
    let params = MatchParams {
        tolerance_m: 0.0,
        ..MatchParams::default()
    };
    // A first: it takes X, B is left with nothing.
    let r = match_detections(&[a(0.9), b(0.8)], &truth, &params);
    assert_eq!(
        (r.overall.true_positives, r.overall.false_positives),
        (1, 1)
    );
    assert_eq!(r.detection_truth, [Some(0), None]);
    // B first: it takes X and A falls back to Y.
    let r = match_detections(&[a(0.7), b(0.8)], &truth, &params);
    assert_eq!(
        (r.overall.true_positives, r.overall.false_positives),
        (2, 0)
    );
    assert_eq!(r.detection_truth, [Some(1), Some(0)]);
}

#[test]
fn box_truth_prefers_the_highest_iou() {
    let truth = [
        TruthItem {
            class: "m".into(),
            footprint: Footprint::Box {
                xmin: 0.0,
                ymin: 0.0,
                xmax: 1.0,
                ymax: 1.0,
            },
        },
        TruthItem {
            class: "m".into(),
            footprint: Footprint::Box {
                xmin: 0.5,
                ymin: 0.0,
                xmax: 1.5,
                ymax: 1.0,
            },
        },
    ];
    // Overlaps the second box by 0.8 (IoU 0.8 / 1.2) and the first by 0.3 (0.3 / 1.7).
    let r = match_detections(
        &[boxed("m", 0.9, 0.7, 0.0, 1.7, 1.0)],
        &truth,
        &MatchParams::default(),
    );
    assert_eq!(r.matches[0].truth, 1);
    assert_eq!(r.matches[0].rule, MatchRule::Iou);
    assert!((r.matches[0].iou - 0.8 / 1.2).abs() < 1e-12);
    let tb = truth[0].footprint;
    assert!((iou(&tb, &tb) - 1.0).abs() < 1e-15);
    assert_eq!(iou(&tb, &Footprint::Point { x: 0.5, y: 0.5 }), 0.0);
}

#[test]
fn classes_are_counted_and_confusions_reported() {
    let truth = [
        point("PFM-1", 0.0, 0.0),
        point("PMN-2", 3.0, 0.0),
        point("PMN-2", 6.0, 0.0),
    ];
    let dets = [
        boxed("PMN-2", 0.9, -0.1, -0.1, 0.1, 0.1), // finds the PFM-1 under the wrong label
        boxed("PMN-2", 0.8, 2.9, -0.1, 3.1, 0.1),  // finds a PMN-2
        boxed("PFM-1", 0.7, 9.0, 9.0, 9.1, 9.1),   // false
    ];
    let r = match_detections(&dets, &truth, &MatchParams::default());
    let pfm = r.per_class["PFM-1"];
    let pmn = r.per_class["PMN-2"];
    assert_eq!(
        (
            pfm.true_positives,
            pfm.false_negatives,
            pfm.matched_detections,
            pfm.false_positives
        ),
        (1, 0, 0, 1)
    );
    assert_eq!(
        (
            pmn.true_positives,
            pmn.false_negatives,
            pmn.matched_detections,
            pmn.false_positives
        ),
        (1, 1, 2, 0)
    );
    assert_eq!((pfm.recall, pfm.precision), (Some(1.0), Some(0.0)));
    assert_eq!((pmn.recall, pmn.precision), (Some(0.5), Some(1.0)));
    assert_eq!(
        r.confusions,
        [ClassConfusion {
            truth_class: "PFM-1".into(),
            detection_class: "PMN-2".into(),
            count: 1
        }]
    );
    let strict = MatchParams {
        class_must_agree: true,
        ..MatchParams::default()
    };
    let r = match_detections(&dets, &truth, &strict);
    assert_eq!(
        (r.overall.true_positives, r.overall.false_positives),
        (1, 2)
    );
    assert!(r.confusions.is_empty());
}

#[test]
fn empty_and_non_finite_inputs() {
    let r = match_detections(&[], &[], &MatchParams::default());
    assert_eq!((r.overall.recall, r.overall.precision), (None, None));
    let truth = [point("m", f64::NAN, 0.0), point("m", 0.0, 0.0)];
    let dets = [
        boxed("m", f64::NAN, -0.1, -0.1, 0.1, 0.1),
        boxed("m", 0.9, f64::INFINITY, 0.0, 1.0, 1.0),
    ];
    let r = match_detections(
        &dets,
        &truth,
        &MatchParams {
            tolerance_m: f64::NAN,
            ..MatchParams::default()
        },
    );
    // The NaN score matches last but still matches; the infinite box cannot.
    assert_eq!(r.detection_truth, [Some(1), None]);
    assert_eq!(
        (
            r.overall.true_positives,
            r.overall.false_positives,
            r.overall.false_negatives
        ),
        (1, 1, 1)
    );
}

/// Greedy matching by trying every (detection, item) pair, written from the rules.
fn brute_force(dets: &[Detection], truth: &[TruthItem], p: &MatchParams) -> Vec<Option<usize>> {
    let mut order: Vec<usize> = (0..dets.len()).collect();
    order.sort_by(|&a, &b| dets[b].score.total_cmp(&dets[a].score).then(a.cmp(&b)));
    let mut taken = vec![false; truth.len()];
    let mut out = vec![None; dets.len()];
    for d in order {
        let [lo, hi] = dets[d].footprint.bounds();
        let c: [f64; 2] = dets[d].footprint.centre().into();
        let mut best: Option<(f64, f64, usize)> = None;
        for (t, item) in truth.iter().enumerate() {
            let q: [f64; 2] = item.footprint.centre().into();
            let dist = ((c[0] - q[0]).powi(2) + (c[1] - q[1]).powi(2)).sqrt();
            let covers = lo[0] <= q[0] && q[0] <= hi[0] && lo[1] <= q[1] && q[1] <= hi[1];
            let i = if item.footprint.is_box() {
                iou(&dets[d].footprint, &item.footprint)
            } else {
                0.0
            };
            let ok = covers
                || (item.footprint.is_box() && i >= p.iou_threshold)
                || dist <= p.tolerance_m;
            let better = |b: &(f64, f64, usize)| i > b.0 || (i == b.0 && dist < b.1);
            if ok && !taken[t] && best.as_ref().is_none_or(better) {
                best = Some((i, dist, t));
            }
        }
        if let Some((_, _, t)) = best {
            taken[t] = true;
            out[d] = Some(t);
        }
    }
    out
}

fn scene() -> impl Strategy<Value = (Vec<Detection>, Vec<TruthItem>)> {
    let det = (
        0.0f64..10.0,
        0.0f64..10.0,
        0.05f64..1.5,
        0.05f64..1.5,
        0.0f64..1.0,
    )
        .prop_map(|(x, y, w, h, s)| boxed("m", s, x, y, x + w, y + h));
    let item = (
        0.0f64..10.0,
        0.0f64..10.0,
        proptest::option::of((0.05f64..1.0, 0.05f64..1.0)),
    )
        .prop_map(|(x, y, b)| {
            let footprint = match b {
                None => Footprint::Point { x, y },
                Some((w, h)) => Footprint::Box {
                    xmin: x,
                    ymin: y,
                    xmax: x + w,
                    ymax: y + h,
                },
            };
            TruthItem {
                class: "m".into(),
                footprint,
            }
        });
    (
        proptest::collection::vec(det, 0..25),
        proptest::collection::vec(item, 0..25),
    )
}

proptest! {
    #[test]
    fn counts_are_consistent_and_match_brute_force((dets, truth) in scene()) {
        let p = MatchParams { tolerance_m: 0.3, ..MatchParams::default() };
        let r = match_detections(&dets, &truth, &p);
        let o = r.overall;
        prop_assert_eq!(o.true_positives + o.false_negatives, truth.len());
        prop_assert_eq!(o.matched_detections + o.false_positives, dets.len());
        prop_assert_eq!(o.true_positives, o.matched_detections);
        for v in [o.recall, o.precision].into_iter().flatten() {
            prop_assert!((0.0..=1.0).contains(&v));
        }
        prop_assert_eq!(&r.detection_truth, &brute_force(&dets, &truth, &p));
    }
}
