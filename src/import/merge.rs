//! Merging the duplicates that overlapping image tiles make at their seams: one mine
//! seen in two tiles is one detection, not two (else it counts twice in n and Σ 1/p).
//!
//! The rule is greedy non-maximum merging, as SAHI does for sliced inference: boxes are
//! taken best first (score, then larger area, then position, so the result does not
//! depend on the input's order); each box not yet taken absorbs every other box of the
//! same class whose overlap with it, measured as intersection over the *smaller* box
//! (IoS), is at least the threshold. IoS rather than IoU because a box cut by a tile's
//! edge is a small part of the whole box seen in the next tile: its IoU is small, its
//! IoS is 1. The merged detection keeps the best score and the union of the boxes (the
//! whole object, whichever tile saw it whole). Only boxes from different images merge:
//! two boxes in one tile are the detector's own call (two mines close together), not
//! a seam's duplicate. Candidates come from an R-tree.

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

/// Merges seam duplicates: boxes of the same class with IoS ≥ `min_ios` (see the
/// module's rule). The output is in the order the boxes were taken (best first).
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
    let tree = RTree::bulk_load(
        boxes
            .iter()
            .enumerate()
            .map(|(i, g)| {
                let (a, b, c, d) = g.bbox;
                Indexed(i, AABB::from_corners([a, b], [c, d]))
            })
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
        let (a, b, c, d) = g.bbox;
        let mut group: Vec<usize> = tree
            .locate_in_envelope_intersecting(&AABB::from_corners([a, b], [c, d]))
            .map(|o| o.0)
            .filter(|&j| {
                !taken[j]
                    && boxes[j].image != g.image
                    && boxes[j].class == g.class
                    && ios(g.bbox, boxes[j].bbox) >= min_ios
            })
            .collect();
        group.sort_unstable();
        let mut bbox = g.bbox;
        let mut images = vec![g.image.clone()];
        for &j in &group {
            taken[j] = true;
            let o = boxes[j].bbox;
            bbox = (
                bbox.0.min(o.0),
                bbox.1.min(o.1),
                bbox.2.max(o.2),
                bbox.3.max(o.3),
            );
            images.push(boxes[j].image.clone());
        }
        images.sort();
        images.dedup();
        out.push(MergedBox {
            bbox,
            class: g.class.clone(),
            score: g.score,
            images,
            merged: group.len(),
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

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

    /// The brute-force rule (every pair, no index) gives the same result as the
    /// R-tree, on random boxes in any order.
    #[test]
    fn the_r_tree_finds_what_a_scan_of_every_pair_finds() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let boxes: Vec<GeoBox> = (0..300)
            .map(|k| {
                let (x, y) = (rng.random_range(0.0..10.0), rng.random_range(0.0..10.0));
                let (w, h) = (rng.random_range(0.1..0.6), rng.random_range(0.1..0.6));
                let class = if rng.random::<bool>() { "a" } else { "b" };
                gb(
                    (x, y, x + w, y + h),
                    class,
                    rng.random_range(0.0..1.0),
                    &format!("i{k}"),
                )
            })
            .collect();
        let fast = merge_seams(&boxes, 0.5);
        // Scan: same greedy order, every pair tested.
        let mut order: Vec<usize> = (0..boxes.len()).collect();
        order.sort_by(|&i, &j| boxes[j].score.unwrap().total_cmp(&boxes[i].score.unwrap()));
        let mut taken = vec![false; boxes.len()];
        let mut slow = Vec::new();
        for &i in &order {
            if taken[i] {
                continue;
            }
            taken[i] = true;
            let mut n = 0;
            for j in 0..boxes.len() {
                if !taken[j]
                    && boxes[j].image != boxes[i].image
                    && boxes[j].class == boxes[i].class
                    && ios(boxes[i].bbox, boxes[j].bbox) >= 0.5
                {
                    taken[j] = true;
                    n += 1;
                }
            }
            slow.push((boxes[i].image.clone(), n));
        }
        let fast: Vec<(String, usize)> = fast
            .iter()
            .map(|m| {
                (
                    boxes
                        .iter()
                        .find(|b| b.score == m.score)
                        .unwrap()
                        .image
                        .clone(),
                    m.merged,
                )
            })
            .collect();
        assert_eq!(fast, slow);
        let mut reversed = boxes.clone();
        reversed.reverse();
        assert_eq!(merge_seams(&reversed, 0.5), merge_seams(&boxes, 0.5));
    }
}
