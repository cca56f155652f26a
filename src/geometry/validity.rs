//! Whether a zone's polygons are valid (OGC simple features), in time that scales to
//! millions of vertices.
//!
//! Zones of up to [`SMALL_ZONE_VERTICES`] vertices go through `geo`'s full `Validation`.
//! Its self-intersection test compares every edge with every other, O(v²): minutes for
//! a zone of 10⁵ vertices. Larger zones get a sweep instead: edges sorted by their west
//! end, each compared only with the edges that overlap it in x (O(v log v) for ordinary
//! shapes), plus a containment test of each hole through [`RingIndex`]. The sweep is a
//! little stricter than OGC: rings of a large zone may not touch each other at all.

use geo::line_intersection::{line_intersection, LineIntersection};
use geo::{Coord, Line, Validation};

use crate::geometry::items::Zone;
use crate::geometry::ring_index::RingIndex;

/// Zones with at most this many vertices are checked by `geo`'s `Validation`.
pub const SMALL_ZONE_VERTICES: usize = 2_000;

/// Checks a zone's polygons; `Err` says what is wrong.
///
/// # Errors
/// A description of the first problem found: too few points, a self-intersection, rings
/// that cross or touch, a hole outside its exterior, a non-finite coordinate.
pub fn check_zone(zone: &Zone) -> Result<(), String> {
    let vertices: usize = zone.polygons.iter().flatten().map(Vec::len).sum();
    if vertices <= SMALL_ZONE_VERTICES {
        return zone.to_geo().check_validation().map_err(|e| e.to_string());
    }
    let mut segments = Vec::with_capacity(vertices);
    for (p, poly) in zone.polygons.iter().enumerate() {
        for (r, ring) in poly.iter().enumerate() {
            let ring = dedup(ring);
            if ring.iter().any(|c| !(c.x.is_finite() && c.y.is_finite())) {
                return Err(format!(
                    "polygon {} ring {r} has a non-finite coordinate",
                    p + 1
                ));
            }
            if ring.len() < 4 || ring.first() != ring.last() {
                return Err(format!(
                    "polygon {} ring {r} has fewer than 4 distinct closed positions",
                    p + 1
                ));
            }
            let n = ring.len() - 1;
            for i in 0..n {
                segments.push(Segment {
                    line: Line::new(ring[i], ring[i + 1]),
                    ring: (p, r),
                    index: i,
                    ring_len: n,
                });
            }
        }
        holes_inside(p, poly)?;
    }
    if let Some((a, b)) = first_crossing(segments) {
        return Err(if a.ring == b.ring {
            format!(
                "polygon {} ring {} intersects itself near ({}, {})",
                a.ring.0 + 1,
                a.ring.1,
                a.line.start.x,
                a.line.start.y
            )
        } else {
            format!(
                "rings cross or touch near ({}, {}) (polygon {} ring {} and polygon {} ring {})",
                a.line.start.x,
                a.line.start.y,
                a.ring.0 + 1,
                a.ring.1,
                b.ring.0 + 1,
                b.ring.1
            )
        });
    }
    Ok(())
}

#[derive(Clone, Copy)]
struct Segment {
    line: Line<f64>,
    ring: (usize, usize),
    index: usize,
    ring_len: usize,
}

impl Segment {
    fn x_range(&self) -> (f64, f64) {
        let (a, b) = (self.line.start.x, self.line.end.x);
        (a.min(b), a.max(b))
    }

    /// Whether `o` follows or precedes this segment in the same ring.
    fn adjacent(&self, o: &Segment) -> bool {
        if self.ring != o.ring {
            return false;
        }
        let (i, j, n) = (self.index, o.index, self.ring_len);
        (i + 1) % n == j || (j + 1) % n == i
    }
}

fn dedup(ring: &[(f64, f64)]) -> Vec<Coord<f64>> {
    let mut out: Vec<Coord<f64>> = Vec::with_capacity(ring.len());
    for &(x, y) in ring {
        let c = Coord { x, y };
        if out.last() != Some(&c) {
            out.push(c);
        }
    }
    out
}

/// Each hole's vertices lie in (or on) the exterior.
fn holes_inside(p: usize, poly: &[Vec<(f64, f64)>]) -> Result<(), String> {
    if poly.len() < 2 {
        return Ok(());
    }
    let exterior = RingIndex::new(&[vec![poly[0].clone()]]);
    for (h, hole) in poly.iter().enumerate().skip(1) {
        if let Some(&(x, y)) = hole.iter().find(|&&(x, y)| !exterior.contains(x, y)) {
            return Err(format!(
                "polygon {} hole {h} lies outside its exterior ring, at ({x}, {y})",
                p + 1
            ));
        }
    }
    Ok(())
}

/// The first pair of segments that meet other than at a shared vertex of neighbours.
fn first_crossing(mut segs: Vec<Segment>) -> Option<(Segment, Segment)> {
    segs.sort_by(|a, b| a.x_range().0.total_cmp(&b.x_range().0));
    for (i, a) in segs.iter().enumerate() {
        let east = a.x_range().1;
        for b in segs[i + 1..].iter().take_while(|b| b.x_range().0 <= east) {
            let Some(hit) = line_intersection(a.line, b.line) else {
                continue;
            };
            let benign = a.adjacent(b)
                && matches!(hit, LineIntersection::SinglePoint { intersection, .. }
                    if [a.line.start, a.line.end].contains(&intersection)
                        && [b.line.start, b.line.end].contains(&intersection));
            if !benign {
                return Some((*a, *b));
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(n: usize, r: f64, cx: f64) -> Vec<(f64, f64)> {
        let mut v: Vec<(f64, f64)> = (0..n)
            .map(|k| {
                let a = k as f64 / n as f64 * std::f64::consts::TAU;
                (cx + r * a.cos(), r * a.sin())
            })
            .collect();
        v.push(v[0]);
        v
    }

    fn zone(polygons: Vec<Vec<Vec<(f64, f64)>>>) -> Zone {
        Zone {
            id: "z".into(),
            name: "z".into(),
            polygons,
        }
    }

    #[test]
    fn large_valid_and_invalid_zones() {
        let big = circle(50_000, 100.0, 0.0);
        let hole = circle(3_000, 10.0, 0.0);
        let other = circle(3_000, 10.0, 300.0);
        assert_eq!(
            check_zone(&zone(vec![vec![big.clone(), hole.clone()], vec![other]])),
            Ok(())
        );
        // A bow tie: swap two vertices.
        let mut bow = big.clone();
        bow.swap(10, 25_000);
        assert!(check_zone(&zone(vec![vec![bow]]))
            .unwrap_err()
            .contains("itself"));
        let outside = circle(3_000, 10.0, 150.0);
        assert!(check_zone(&zone(vec![vec![big.clone(), outside]]))
            .unwrap_err()
            .contains("outside"));
        let crossing = circle(3_000, 10.0, 95.0);
        assert!(check_zone(&zone(vec![vec![big.clone(), crossing]])).is_err());
        let overlapping = circle(3_000, 10.0, 105.0);
        assert!(check_zone(&zone(vec![vec![big], vec![overlapping]])).is_err());
    }
}
