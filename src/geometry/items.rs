//! What the reporter works on: detections, ground-truth items and zones, already in the
//! detectability raster's CRS (metres).

use serde::Serialize;

/// Where an item is: a point, or an axis-aligned box (a detector's bounding box).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Footprint {
    /// A point.
    Point {
        /// Easting.
        x: f64,
        /// Northing.
        y: f64,
    },
    /// A box.
    Box {
        /// West edge.
        xmin: f64,
        /// South edge.
        ymin: f64,
        /// East edge.
        xmax: f64,
        /// North edge.
        ymax: f64,
    },
}

impl Footprint {
    /// The centre.
    pub fn centre(&self) -> (f64, f64) {
        match *self {
            Footprint::Point { x, y } => (x, y),
            Footprint::Box {
                xmin,
                ymin,
                xmax,
                ymax,
            } => (0.5 * (xmin + xmax), 0.5 * (ymin + ymax)),
        }
    }

    /// `[[xmin, ymin], [xmax, ymax]]`, ordered whatever the corners' order.
    pub fn bounds(&self) -> [[f64; 2]; 2] {
        let (a, b, c, d) = self.bbox();
        [[a.min(c), b.min(d)], [a.max(c), b.max(d)]]
    }

    /// Whether every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.bounds().iter().flatten().all(|v| v.is_finite())
    }

    /// Whether this is a box.
    pub fn is_box(&self) -> bool {
        matches!(self, Footprint::Box { .. })
    }

    /// The bounding box `(xmin, ymin, xmax, ymax)` (degenerate for a point).
    pub fn bbox(&self) -> (f64, f64, f64, f64) {
        match *self {
            Footprint::Point { x, y } => (x, y, x, y),
            Footprint::Box {
                xmin,
                ymin,
                xmax,
                ymax,
            } => (xmin, ymin, xmax, ymax),
        }
    }
}

/// A detection or a ground-truth item.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Item {
    /// Identifier: the feature's `id` property, else its 1-based position in the file.
    pub id: String,
    /// Class label, if given.
    pub class: Option<String>,
    /// Confidence 0–1, if given.
    pub score: Option<f64>,
    /// Location in the raster's CRS.
    pub footprint: Footprint,
    /// 1-based position in the input file, for messages only: never written out, so
    /// that no output depends on the file's order.
    #[serde(skip)]
    pub feature: usize,
}

impl Item {
    /// A total order on items that depends only on what an item is (its footprint,
    /// class, score and id), never on where it stood in its file: the readers sort items
    /// by it, so that every figure, tie-break and output order is the same under any
    /// permutation of the input (issue 10, item 6). Points come before boxes; then the
    /// footprint's coordinates (west, south, east, north), the class, the score and the id.
    pub fn canonical_cmp(&self, other: &Item) -> std::cmp::Ordering {
        let key = |i: &Item| {
            let (a, b, c, d) = i.footprint.bbox();
            (i.footprint.is_box(), [a, b, c, d])
        };
        let ((ba, ca), (bb, cb)) = (key(self), key(other));
        ba.cmp(&bb)
            .then_with(|| {
                ca.iter()
                    .zip(&cb)
                    .map(|(x, y)| x.total_cmp(y))
                    .find(|o| o.is_ne())
                    .unwrap_or(std::cmp::Ordering::Equal)
            })
            .then_with(|| self.class.cmp(&other.class))
            .then_with(|| {
                let s = |i: &Item| i.score.unwrap_or(f64::NEG_INFINITY);
                s(self).total_cmp(&s(other))
            })
            .then_with(|| self.id.cmp(&other.id))
    }
}

/// Sorts items into their canonical order ([`Item::canonical_cmp`]).
pub fn sort_canonical(items: &mut [Item]) {
    items.sort_by(Item::canonical_cmp);
}

/// The id the outputs give the ground outside every zone (its row in summary.json, the
/// `zone` of a reference item there): no zone of the input may take it.
pub const OUTSIDE_ZONE_ID: &str = "outside";

/// The id of the whole site's row in summary.json: no zone of the input may take it.
pub const WHOLE_SITE_ID: &str = "site";

/// A named zone: one or more polygons (each an exterior ring and holes), raster CRS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Zone {
    /// Identifier.
    pub id: String,
    /// Display name.
    pub name: String,
    /// Polygons: `polygons[k][0]` is the exterior ring, the rest are holes; rings closed.
    pub polygons: Vec<Vec<Vec<(f64, f64)>>>,
}

impl Zone {
    /// Bounding box of all rings.
    pub fn bbox(&self) -> (f64, f64, f64, f64) {
        let mut b = (
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        );
        for p in self.polygons.iter().flatten().flatten() {
            b = (b.0.min(p.0), b.1.min(p.1), b.2.max(p.0), b.3.max(p.1));
        }
        b
    }

    /// As a `geo` MultiPolygon (for containment, area and validity).
    pub fn to_geo(&self) -> geo::MultiPolygon<f64> {
        let ring = |r: &Vec<(f64, f64)>| geo::LineString::from(r.clone());
        geo::MultiPolygon(
            self.polygons
                .iter()
                .map(|p| geo::Polygon::new(ring(&p[0]), p[1..].iter().map(ring).collect()))
                .collect(),
        )
    }
}

/// Square zones of `size_m` covering the extent `(xmin, ymin, xmax, ymax)` from its
/// north-west corner, named by row letter and column number (`A1`, `A2`, … `B1` …).
pub fn grid_zones(extent: (f64, f64, f64, f64), size_m: f64) -> Vec<Zone> {
    let (xmin, ymin, xmax, ymax) = extent;
    let cols = ((xmax - xmin) / size_m).ceil().max(1.0) as usize;
    let rows = ((ymax - ymin) / size_m).ceil().max(1.0) as usize;
    // Each grid line is computed once, so neighbours share their edges bit for bit and
    // half-open membership gives every point of the extent to exactly one zone.
    let xs: Vec<f64> = (0..=cols)
        .map(|c| (xmin + c as f64 * size_m).min(xmax))
        .collect();
    let ys: Vec<f64> = (0..=rows)
        .map(|r| (ymax - r as f64 * size_m).max(ymin))
        .collect();
    let mut zones = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            let (x0, x1, y1, y0) = (xs[c], xs[c + 1], ys[r], ys[r + 1]);
            let name = format!("{}{}", row_label(r), c + 1);
            zones.push(Zone {
                id: name.clone(),
                name,
                polygons: vec![vec![vec![(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]]],
            });
        }
    }
    zones
}

/// Spreadsheet-style row labels: A … Z, AA, AB, …
fn row_label(mut r: usize) -> String {
    let mut s = Vec::new();
    loop {
        s.push(b'A' + (r % 26) as u8);
        if r < 26 {
            break;
        }
        r = r / 26 - 1;
    }
    s.reverse();
    String::from_utf8(s).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_covers_the_extent() {
        let z = grid_zones((0.0, 0.0, 25.0, 12.0), 10.0);
        assert_eq!(z.len(), 3 * 2);
        assert_eq!(z[0].name, "A1");
        assert_eq!(z[5].name, "B3");
        assert_eq!(z[2].bbox(), (20.0, 2.0, 25.0, 12.0));
        assert_eq!(z[5].bbox(), (20.0, 0.0, 25.0, 2.0));
        assert_eq!(row_label(25), "Z");
        assert_eq!(row_label(26), "AA");
        assert_eq!(row_label(27), "AB");
    }

    #[test]
    fn centre_and_bbox() {
        let b = Footprint::Box {
            xmin: 0.0,
            ymin: 2.0,
            xmax: 4.0,
            ymax: 6.0,
        };
        assert_eq!(b.centre(), (2.0, 4.0));
        assert_eq!(
            Footprint::Point { x: 1.0, y: 2.0 }.bbox(),
            (1.0, 2.0, 1.0, 2.0)
        );
    }
}
