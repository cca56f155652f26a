//! Detector outputs in pixel space (YOLO label files per image tile, COCO results per
//! image id) to georeferenced boxes: the pure parts. Each box goes through its image's
//! geotransform to world coordinates; duplicates where tiles overlap are merged
//! ([`merge`]). The files themselves are read in [`crate::io::vector::detector_output`].

pub mod coco;
pub mod merge;
pub mod yolo;

use std::collections::BTreeMap;

use serde::Serialize;

/// The default intersection-over-smaller threshold for merging seam duplicates.
pub const DEFAULT_MIN_IOS: f64 = 0.5;

/// A pixel box `(left, top, right, bottom)` through a north-up geotransform to world
/// `(west, south, east, north)`.
pub fn pixel_box_to_world(gt: &[f64; 6], px: (f64, f64, f64, f64)) -> (f64, f64, f64, f64) {
    let x = |c: f64| gt[0] + c * gt[1];
    let y = |r: f64| gt[3] + r * gt[5];
    let (xa, xb) = (x(px.0), x(px.2));
    let (ya, yb) = (y(px.1), y(px.3));
    (xa.min(xb), ya.min(yb), xa.max(xb), ya.max(yb))
}

/// What an import read and did.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ImportStats {
    /// `yolo` or `coco`.
    pub format: String,
    /// Images (tiles) found.
    pub images: usize,
    /// Images with at least one box.
    pub images_with_boxes: usize,
    /// Boxes read.
    pub boxes: usize,
    /// Boxes merged into another at a seam (so `detections = boxes − merged`).
    pub merged: usize,
    /// Detections written.
    pub detections: usize,
    /// The IoS threshold used, or `None` when merging was off.
    pub min_ios: Option<f64>,
    /// Detections per class.
    pub per_class: BTreeMap<String, usize>,
    /// Boxes read without a confidence (a YOLO label line of five fields, a COCO
    /// result without `score`).
    pub boxes_without_score: usize,
}

impl ImportStats {
    /// The warning for boxes without a confidence, in the detector format's words;
    /// `None` when every box has one.
    pub fn score_warning(&self) -> Option<String> {
        let n = self.boxes_without_score;
        if n == 0 {
            return None;
        }
        let (what, fix) = match self.format.as_str() {
            "yolo" => (
                "YOLO label lines have no confidence (five fields, `class cx cy w h`, without the sixth)",
                "export labels with their confidences (Ultralytics: `save_txt=True save_conf=True`)",
            ),
            _ => (
                "COCO results have no `score`",
                "export the results with their scores",
            ),
        };
        Some(format!(
            "{n} of {} {what}; they are kept whatever --min-score says: {fix}",
            self.boxes
        ))
    }

    /// One line for a person.
    pub fn sentence(&self) -> String {
        let merge = match self.min_ios {
            Some(t) => format!(
                "{} duplicates at tile seams merged (same class, intersection over the smaller box ≥ {t})",
                self.merged
            ),
            None => "seam merging off".to_string(),
        };
        format!(
            "{} {} boxes from {} images ({} with boxes): {merge}, {} detections",
            self.boxes,
            self.format.to_uppercase(),
            self.images,
            self.images_with_boxes,
            self.detections
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pixel_boxes_go_through_the_geotransform() {
        // 2 cm pixels, origin (1000, 2000).
        let gt = [1000.0, 0.02, 0.0, 2000.0, 0.0, -0.02];
        let w = pixel_box_to_world(&gt, (10.0, 20.0, 30.0, 50.0));
        let want = (1000.2, 1999.0, 1000.6, 1999.6);
        for (a, b) in [(w.0, want.0), (w.1, want.1), (w.2, want.2), (w.3, want.3)] {
            assert!((a - b).abs() < 1e-9, "{w:?} vs {want:?}");
        }
    }
}
