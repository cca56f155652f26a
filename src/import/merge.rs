//! Merging the duplicates that overlapping image tiles make at their seams: one mine
//! seen in two tiles is one detection, not two (else it counts twice in n and Σ 1/p).
//!
//! The rule is greedy non-maximum merging, as SAHI does for sliced inference, made
//! transitive: boxes are taken best first (score, then larger area, then position, so
//! the result does not depend on the input's order); each box not yet taken seeds a
//! cluster, which grows until no box is left that joins it. A box of the same class
//! joins a cluster when its overlap, measured as intersection over the *smaller* box
//! (IoS), is at least the threshold with one of the cluster's boxes from another image,
//! or with the union of those boxes. IoS rather than IoU because a box cut by a tile's
//! edge is a small part of the whole box seen in the next tile: its IoU is small, its
//! IoS is 1. Growing the cluster, not comparing with its seed alone, matters where
//! clipped views score higher than the whole box, as real detectors' do: at a corner
//! of four tiles, two clipped views of one mine may overlap each other little while
//! each lies inside the whole box, and all three are one detection whichever was
//! taken first. Boxes linked by a chain of such overlaps are therefore always one
//! detection, whatever their scores and order. The merged detection keeps the best
//! score and the union of the boxes (the whole object, whichever tile saw it whole).
//! Only boxes from different images merge: two boxes in one tile are the detector's
//! own call (two mines close together), not a seam's duplicate, and a box is never
//! measured against its own image's boxes. Candidates come from an R-tree.

use rstar::{RTree, RTreeObject, AABB};

/// A detector's box in world coordinates (the tiles' CRS).
#[derive(Debug, Clone, PartialEq)]
pub struct GeoBox {
    /// West, south, east, north edges.
    pub bbox: (f64, f64, f64, f64),
    /// Class name.
    pub class: String,
    /// Confidence, when the detector wrote one.
    pub score: Option<f64>,
    /// The image (tile) it came from.
    pub image: String,
}

impl GeoBox {
    fn area(&self) -> f64 {
        let (a, b, c, d) = self.bbox;
        (c - a).max(0.0) * (d - b).max(0.0)
    }
}

/// One detection after merging.
#[derive(Debug, Clone, PartialEq)]
pub struct MergedBox {
    /// The union of the merged boxes.
    pub bbox: (f64, f64, f64, f64),
    /// Class name.
    pub class: String,
    /// The best score among the merged boxes.
    pub score: Option<f64>,
    /// The images the merged boxes came from, sorted, each once.
    pub images: Vec<String>,
    /// How many other boxes were merged into this one.
    pub merged: usize,
}

/// Intersection over the smaller box's area; 0 for boxes of no area.
pub fn ios(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> f64 {
    let w = (a.2.min(b.2) - a.0.max(b.0)).max(0.0);
    let h = (a.3.min(b.3) - a.1.max(b.1)).max(0.0);
    let area = |r: (f64, f64, f64, f64)| (r.2 - r.0).max(0.0) * (r.3 - r.1).max(0.0);
    let smaller = area(a).min(area(b));
    if smaller > 0.0 {
        w * h / smaller
    } else {
        0.0
    }
}

struct Indexed(usize, AABB<[f64; 2]>);

impl RTreeObject for Indexed {
    type Envelope = AABB<[f64; 2]>;
    fn envelope(&self) -> Self::Envelope {
        self.1
    }
}

/// The smallest box holding both.
fn hull(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> (f64, f64, f64, f64) {
    (a.0.min(b.0), a.1.min(b.1), a.2.max(b.2), a.3.max(b.3))
}

fn envelope(b: (f64, f64, f64, f64)) -> AABB<[f64; 2]> {
    AABB::from_corners([b.0, b.1], [b.2, b.3])
}

/// Whether box `j` joins the cluster `members`: IoS ≥ `min_ios` with one of the
/// members from another image, or with the union of those members.
fn joins(boxes: &[GeoBox], members: &[usize], j: usize, min_ios: f64) -> bool {
    let g = &boxes[j];
    let mut others: Option<(f64, f64, f64, f64)> = None;
    for m in members.iter().map(|&m| &boxes[m]) {
        if m.image == g.image {
            continue;
        }
        if ios(m.bbox, g.bbox) >= min_ios {
            return true;
        }
        others = Some(others.map_or(m.bbox, |u| hull(u, m.bbox)));
    }
    others.is_some_and(|u| ios(u, g.bbox) >= min_ios)
}

/// Merges seam duplicates: clusters of boxes of the same class linked by IoS ≥
/// `min_ios` (see the module's rule). The output is in the order the clusters were
/// seeded (best first).
pub fn merge_seams(boxes: &[GeoBox], min_ios: f64) -> Vec<MergedBox> {
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (&boxes[i], &boxes[j]);
        let s = |g: &GeoBox| g.score.unwrap_or(f64::NEG_INFINITY);
        s(b).total_cmp(&s(a))
            .then(b.area().total_cmp(&a.area()))
            .then_with(|| {
                let (p, q) = (a.bbox, b.bbox);
                [p.0, p.1, p.2, p.3]
                    .iter()
                    .zip([q.0, q.1, q.2, q.3].iter())
                    .map(|(x, y)| x.total_cmp(y))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .then_with(|| a.class.cmp(&b.class))
            .then_with(|| a.image.cmp(&b.image))
    });
    let mut rank = vec![0; boxes.len()];
    for (r, &i) in order.iter().enumerate() {
        rank[i] = r;
    }
    let tree = RTree::bulk_load(
        boxes
            .iter()
            .enumerate()
            .map(|(i, g)| Indexed(i, envelope(g.bbox)))
            .collect(),
    );
    let mut taken = vec![false; boxes.len()];
    let mut out = Vec::new();
    for &i in &order {
        if taken[i] {
            continue;
        }
        taken[i] = true;
        let g = &boxes[i];
        let mut members = vec![i];
        let mut bbox = g.bbox;
        // Grow until no box joins: every box that can join overlaps the union so far.
        loop {
            let mut candidates: Vec<usize> = tree
                .locate_in_envelope_intersecting(&envelope(bbox))
                .map(|o| o.0)
                .filter(|&j| !taken[j] && boxes[j].class == g.class)
                .collect();
            candidates.sort_unstable_by_key(|&j| rank[j]);
            let before = members.len();
            for j in candidates {
                if joins(boxes, &members, j, min_ios) {
                    taken[j] = true;
                    members.push(j);
                    bbox = hull(bbox, boxes[j].bbox);
                }
            }
            if members.len() == before {
                break;
            }
        }
        let mut images: Vec<String> = members.iter().map(|&m| boxes[m].image.clone()).collect();
        images.sort();
        images.dedup();
        out.push(MergedBox {
            bbox,
            class: g.class.clone(),
            score: g.score,
            images,
            merged: members.len() - 1,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn gb(bbox: (f64, f64, f64, f64), class: &str, score: f64, image: &str) -> GeoBox {
        GeoBox {
            bbox,
            class: class.into(),
            score: Some(score),
            image: image.into(),
        }
    }

    #[test]
    fn ios_of_a_box_cut_by_a_seam_is_one() {
        let whole = (0.0, 0.0, 2.0, 1.0);
        let cut = (1.5, 0.0, 2.0, 1.0);
        assert_eq!(ios(whole, cut), 1.0);
        // IoU would be 0.25: the reason for IoS.
        assert!((ios((0.0, 0.0, 2.0, 2.0), (1.0, 1.0, 3.0, 3.0)) - 0.25).abs() < 1e-12);
        assert_eq!(ios((0.0, 0.0, 1.0, 1.0), (2.0, 2.0, 3.0, 3.0)), 0.0);
        assert_eq!(ios((0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 1.0, 1.0)), 0.0);
    }

    #[test]
    fn a_seam_duplicate_merges_into_the_whole_box_with_the_best_score() {
        let boxes = vec![
            gb((1.8, 0.0, 2.0, 0.3), "PMN-2", 0.9, "t2"),
            gb((1.7, 0.0, 2.0, 0.3), "PMN-2", 0.8, "t1"),
            gb((1.75, 0.0, 1.95, 0.3), "PMA-2", 0.7, "t1"), // another class: kept
            gb((5.0, 5.0, 5.2, 5.2), "PMN-2", 0.6, "t3"),
        ];
        let m = merge_seams(&boxes, 0.5);
        assert_eq!(m.len(), 3);
        assert_eq!(m[0].bbox, (1.7, 0.0, 2.0, 0.3));
        assert_eq!(m[0].score, Some(0.9));
        assert_eq!(m[0].merged, 1);
        assert_eq!(m[0].images, vec!["t1".to_string(), "t2".to_string()]);
        assert_eq!(m.iter().map(|b| b.merged).sum::<usize>(), 1);
    }

    #[test]
    fn two_boxes_of_one_tile_are_never_merged() {
        let a = gb((0.0, 0.0, 1.0, 1.0), "x", 0.9, "t1");
        let b = gb((0.2, 0.2, 0.4, 0.4), "x", 0.8, "t1"); // inside a: IoS 1
        assert_eq!(merge_seams(&[a.clone(), b.clone()], 0.5).len(), 2);
        let c = gb((0.2, 0.2, 0.4, 0.4), "x", 0.8, "t2");
        assert_eq!(merge_seams(&[a, c], 0.5).len(), 1);
    }

    #[test]
    fn below_the_threshold_two_boxes_stay_two() {
        let a = gb((0.0, 0.0, 1.0, 1.0), "x", 0.9, "a");
        let b = gb((0.6, 0.0, 1.6, 1.0), "x", 0.8, "b"); // IoS 0.4
        assert_eq!(merge_seams(&[a.clone(), b.clone()], 0.5).len(), 2);
        assert_eq!(merge_seams(&[a, b], 0.4).len(), 1);
    }

    /// The rule without the R-tree: every box not yet taken is tried against the
    /// cluster until none joins.
    /// A cluster: its boxes' indices, sorted, and their union.
    type Cluster = (Vec<usize>, (f64, f64, f64, f64));

    fn brute_force(boxes: &[GeoBox], min_ios: f64) -> Vec<Cluster> {
        // The scores are all different: best first is the whole order.
        let mut order: Vec<usize> = (0..boxes.len()).collect();
        order.sort_by(|&i, &j| {
            let s = |k: usize| boxes[k].score.unwrap();
            s(j).total_cmp(&s(i))
        });
        let mut taken = vec![false; boxes.len()];
        let mut out = Vec::new();
        for &i in &order {
            if taken[i] {
                continue;
            }
            taken[i] = true;
            let mut members = vec![i];
            loop {
                let before = members.len();
                for &j in &order {
                    if !taken[j]
                        && boxes[j].class == boxes[i].class
                        && joins(boxes, &members, j, min_ios)
                    {
                        taken[j] = true;
                        members.push(j);
                    }
                }
                if members.len() == before {
                    break;
                }
            }
            let bbox = members.iter().map(|&m| boxes[m].bbox).reduce(hull).unwrap();
            members.sort_unstable();
            out.push((members, bbox));
        }
        out
    }

    /// Random boxes, several overlapping, scores all different.
    fn random_boxes(seed: u64, n: usize) -> Vec<GeoBox> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|k| {
                let (x, y) = (rng.random_range(0.0..10.0), rng.random_range(0.0..10.0));
                let (w, h) = (rng.random_range(0.1..0.6), rng.random_range(0.1..0.6));
                let class = if rng.random::<bool>() { "a" } else { "b" };
                gb(
                    (x, y, x + w, y + h),
                    class,
                    rng.random_range(0.0..1.0),
                    &format!("i{}", k % 40),
                )
            })
            .collect()
    }

    /// The R-tree finds what a scan of every box finds, on random boxes in any order.
    #[test]
    fn the_r_tree_finds_what_a_scan_of_every_box_finds() {
        for seed in 0..5 {
            let boxes = random_boxes(seed, 400);
            let fast = merge_seams(&boxes, 0.5);
            let slow = brute_force(&boxes, 0.5);
            assert_eq!(fast.len(), slow.len(), "seed {seed}");
            for (f, (members, bbox)) in fast.iter().zip(&slow) {
                assert_eq!(f.bbox, *bbox, "seed {seed}");
                assert_eq!(f.merged, members.len() - 1, "seed {seed}");
                let best = members
                    .iter()
                    .map(|&m| boxes[m].score.unwrap())
                    .fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(f.score, Some(best), "seed {seed}");
            }
            // Chains of overlaps do occur in these scenes: the rule is exercised.
            assert!(slow.iter().any(|(m, _)| m.len() >= 3), "seed {seed}");
            let mut reversed = boxes.clone();
            reversed.reverse();
            assert_eq!(merge_seams(&reversed, 0.5), fast, "seed {seed}");
        }
    }

    /// One mine at the corner of four tiles, labelled in three of them: whole in one
    /// tile, cut by the seams in the other two, the cut views scored higher than the
    /// whole box (as real detectors score them). The two cut views overlap each other
    /// with IoS 0.4 only, so a merge that compares each box with its seed alone keeps
    /// two detections.
    #[test]
    fn a_mine_in_three_tiles_at_a_four_tile_corner_is_one_detection() {
        let whole = gb((9.8, 9.8, 10.2, 10.2), "PFM-1", 0.6, "t1");
        let right = gb((10.04, 9.8, 10.2, 10.2), "PFM-1", 0.9, "t2");
        let top = gb((9.8, 10.04, 10.2, 10.2), "PFM-1", 0.85, "t3");
        // By hand: right and top meet in 0.16 × 0.16 = 0.0256 m², each is 0.064 m².
        assert!((ios(right.bbox, top.bbox) - 0.4).abs() < 1e-9);
        assert_eq!(ios(whole.bbox, right.bbox), 1.0);
        assert_eq!(ios(whole.bbox, top.bbox), 1.0);
        let boxes = [whole.clone(), right, top];
        let m = merge_seams(&boxes, 0.5);
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!(m[0].bbox, whole.bbox);
        assert_eq!(m[0].score, Some(0.9));
        assert_eq!(m[0].merged, 2);
        assert_eq!(m[0].images, vec!["t1", "t2", "t3"]);
        // A second mine beside it, in the top tile alone, stays its own.
        let mut more = boxes.to_vec();
        more.push(gb((10.5, 10.5, 10.7, 10.7), "PFM-1", 0.95, "t3"));
        assert_eq!(merge_seams(&more, 0.5).len(), 2);
    }

    /// A cluster's union, not any one of its boxes, can be what a box overlaps: two
    /// views offset diagonally span a box whose corner a third view fills.
    #[test]
    fn a_box_joins_a_cluster_through_the_union_of_its_boxes() {
        let a = gb((0.0, 0.0, 1.0, 1.0), "x", 0.9, "t1");
        let b = gb((0.5, 0.5, 1.5, 1.5), "x", 0.8, "t2");
        let corner = gb((1.0, 0.0, 1.5, 0.5), "x", 0.7, "t3");
        // By hand: a and b meet in 0.25 of either; the corner touches neither.
        assert_eq!(ios(a.bbox, b.bbox), 0.25);
        assert_eq!(ios(a.bbox, corner.bbox), 0.0);
        assert_eq!(ios(b.bbox, corner.bbox), 0.0);
        let boxes = [a, b, corner];
        assert_eq!(merge_seams(&boxes, 0.3).len(), 3);
        let m = merge_seams(&boxes, 0.25);
        assert_eq!(m.len(), 1, "{m:?}");
        assert_eq!(m[0].bbox, (0.0, 0.0, 1.5, 1.5));
        assert_eq!(m[0].merged, 2);
    }

    /// Boxes of one mine seen in many tiles, each linked to an earlier one by IoS ≥ 0.5
    /// (a chain, not a star: a box may overlap most of the others little).
    fn chain() -> impl Strategy<Value = Vec<(f64, f64, f64, f64)>> {
        let step = (
            0usize..1000,
            (0.3f64..1.0, 0.3f64..1.0),
            (0.0f64..1.0, 0.0f64..1.0),
            0.0f64..1.5,
            0usize..4,
        );
        proptest::collection::vec(step, 1..12).prop_map(|steps| {
            let mut boxes = vec![(0.0, 0.0, 1.0, 1.0)];
            for (pick, (fw, fh), (fx, fy), grow, side) in steps {
                let p: (f64, f64, f64, f64) = boxes[pick % boxes.len()];
                let (w, h) = (p.2 - p.0, p.3 - p.1);
                // A part of p, then pushed out of it on one side.
                let (pw, ph) = (w * fw, h * fh);
                let (x0, y0) = (p.0 + (w - pw) * fx, p.1 + (h - ph) * fy);
                let part = (x0, y0, x0 + pw, y0 + ph);
                let mut b = part;
                let d = grow * pw.min(ph);
                match side {
                    0 => b.0 -= d,
                    1 => b.1 -= d,
                    2 => b.2 += d,
                    _ => b.3 += d,
                }
                // Pushed too far for the threshold: the part alone (IoS 1 with p).
                boxes.push(if ios(p, b) >= 0.5 { b } else { part });
            }
            boxes
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 512,
            failure_persistence: None,
            rng_seed: proptest::test_runner::RngSeed::Fixed(30),
            ..ProptestConfig::default()
        })]
        #[test]
        fn a_chain_of_overlapping_boxes_is_one_detection_whatever_the_order_and_scores(
            (chain, scores, order) in chain().prop_flat_map(|c| {
                let n = c.len();
                (
                    Just(c),
                    proptest::collection::vec(0.0f64..1.0, n),
                    Just((0..n).collect::<Vec<usize>>()).prop_shuffle(),
                )
            })
        ) {
            // Each box links to an earlier one, checked apart from the construction.
            prop_assert!((1..chain.len()).all(|k| (0..k).any(|j| ios(chain[j], chain[k]) >= 0.5)));
            let boxes: Vec<GeoBox> = order
                .iter()
                .map(|&k| gb(chain[k], "PFM-1", scores[k], &format!("tile{k}")))
                .collect();
            let m = merge_seams(&boxes, 0.5);
            prop_assert_eq!(m.len(), 1);
            let (mut w, mut s, mut e, mut n) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for c in &chain {
                (w, s, e, n) = (w.min(c.0), s.min(c.1), e.max(c.2), n.max(c.3));
            }
            prop_assert_eq!(m[0].bbox, (w, s, e, n));
            prop_assert_eq!(m[0].merged, chain.len() - 1);
            prop_assert_eq!(m[0].images.len(), chain.len());
            let best = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            prop_assert_eq!(m[0].score, Some(best));
        }
    }
}
