//! Point-in-polygon for polygons of any size: the edges in an R-tree, and a ray cast to
//! the east that looks only at the edges the ray can meet. Points on a boundary count as
//! inside, as `geo`'s `Intersects` has it; orientation tests use robust predicates.
//!
//! # Runtime
//! Building is O(v log v) for v vertices; a query is O(log v + k) for the k edges whose
//! bounding boxes meet the ray (a few for ordinary shapes), where testing every edge
//! would cost O(v).

use geo::kernels::{Kernel, Orientation, RobustKernel};
use geo::Coord;
use rstar::primitives::{GeomWithData, Line};
use rstar::{RTree, AABB};

/// The rings of one or more polygons, indexed for point queries.
pub struct RingIndex {
    edges: RTree<GeomWithData<Line<[f64; 2]>, usize>>,
    polygons: usize,
    xmax: f64,
}

impl RingIndex {
    /// Indexes `polygons` (each: exterior ring, then holes; rings closed or not).
    pub fn new(polygons: &[Vec<Vec<(f64, f64)>>]) -> Self {
        let mut edges = Vec::new();
        let mut xmax = f64::NEG_INFINITY;
        for (k, p) in polygons.iter().enumerate() {
            for ring in p {
                let n = ring.len();
                for i in 0..n {
                    let (a, b) = (ring[i], ring[(i + 1) % n]);
                    if a != b {
                        xmax = xmax.max(a.0).max(b.0);
                        edges.push(GeomWithData::new(Line::new([a.0, a.1], [b.0, b.1]), k));
                    }
                }
            }
        }
        RingIndex {
            edges: RTree::bulk_load(edges),
            polygons: polygons.len(),
            xmax,
        }
    }

    /// Whether (x, y) lies inside or on the boundary of any of the polygons.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        if !(x.is_finite() && y.is_finite()) || x > self.xmax {
            return false;
        }
        let p = Coord { x, y };
        let ray = AABB::from_corners([x, y], [self.xmax, y]);
        let mut odd = vec![false; self.polygons];
        for e in self.edges.locate_in_envelope_intersecting(&ray) {
            let (a, b) = (to_coord(e.geom().from), to_coord(e.geom().to));
            let turn = RobustKernel::orient2d(a, b, p);
            if turn == Orientation::Collinear
                && a.x.min(b.x) <= x
                && x <= a.x.max(b.x)
                && a.y.min(b.y) <= y
                && y <= a.y.max(b.y)
            {
                return true;
            }
            // Half-open rule: an edge counts when it spans y with one end strictly above.
            if (a.y > y) != (b.y > y) {
                let upward = b.y > a.y;
                let east = if upward {
                    turn == Orientation::CounterClockwise
                } else {
                    turn == Orientation::Clockwise
                };
                if east {
                    odd[e.data] = !odd[e.data];
                }
            }
        }
        odd.into_iter().any(|o| o)
    }
}

fn to_coord(p: [f64; 2]) -> Coord<f64> {
    Coord { x: p[0], y: p[1] }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_with_a_hole_and_a_second_part() {
        let sq = |x0: f64, y0: f64, s: f64| {
            vec![
                (x0, y0),
                (x0 + s, y0),
                (x0 + s, y0 + s),
                (x0, y0 + s),
                (x0, y0),
            ]
        };
        let idx = RingIndex::new(&[
            vec![sq(0.0, 0.0, 10.0), sq(4.0, 4.0, 2.0)],
            vec![sq(20.0, 0.0, 1.0)],
        ]);
        assert!(idx.contains(1.0, 1.0));
        assert!(!idx.contains(5.0, 5.0), "in the hole");
        assert!(idx.contains(4.0, 5.0), "on the hole's edge");
        assert!(idx.contains(10.0, 10.0), "a corner");
        assert!(idx.contains(0.0, 5.0) && idx.contains(5.0, 0.0), "edges");
        assert!(idx.contains(20.5, 0.5));
        assert!(!idx.contains(15.0, 0.5) && !idx.contains(-1.0, 5.0) && !idx.contains(5.0, 10.5));
        assert!(!idx.contains(f64::NAN, 1.0));
    }
}
