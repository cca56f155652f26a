//! Point-in-polygon for polygons of any size: the edges in an R-tree, and a ray cast to
//! the east that looks only at the edges the ray can meet; orientation tests use robust
//! predicates.
//!
//! Membership is half-open, so that the zones of a partition (polygons that share
//! edges) never both claim a point on the edge between them (issue 10, item 5): a point
//! on a boundary belongs to the polygon that lies east of it, or north of it on an east–
//! west edge, exactly as the raster's pixels do (`x` in `[left, right)`, `y` in
//! `(bottom, top]`). For an axis-aligned rectangle that is `xmin ≤ x < xmax` and
//! `ymin < y ≤ ymax`.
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

    /// Whether (x, y) lies in any of the polygons, half-open on the boundary (see the
    /// module docs): of the polygons of a partition, exactly one holds any point inside
    /// their union.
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
            // An edge counts when it spans y, its lower end strictly below y and its
            // upper end at or above it, and passes strictly east of the point (a point
            // on the edge itself is not east of it).
            if (a.y >= y) != (b.y >= y) {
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
        // Half-open: west and north edges belong to the polygon, east and south do not
        // (the hole's east edge is the polygon's west edge there).
        assert!(
            !idx.contains(4.0, 5.0),
            "on the hole's west edge: the hole's"
        );
        assert!(idx.contains(6.0, 5.0), "on the hole's east edge");
        assert!(
            idx.contains(0.0, 5.0) && idx.contains(5.0, 10.0),
            "west and north edges"
        );
        assert!(
            !idx.contains(10.0, 5.0) && !idx.contains(5.0, 0.0),
            "east and south edges"
        );
        assert!(idx.contains(0.0, 10.0), "north-west corner");
        assert!(
            !idx.contains(10.0, 10.0) && !idx.contains(0.0, 0.0),
            "other corners"
        );
        assert!(idx.contains(20.5, 0.5));
        assert!(!idx.contains(15.0, 0.5) && !idx.contains(-1.0, 5.0) && !idx.contains(5.0, 10.5));
        assert!(!idx.contains(f64::NAN, 1.0));
    }

    /// A partition of the square [0, 12]² into a 3 × 3 grid of squares whose inner
    /// vertices are moved by up to `jitter`: shared edges are slanted, shared vertices
    /// identical. Returns the cells and the inner vertices.
    fn jittered_partition(seed: u64, jitter: f64) -> (Vec<RingIndex>, Vec<(f64, f64)>) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut v = [[(0.0, 0.0); 4]; 4];
        let mut inner_vertices = Vec::new();
        for (j, row) in v.iter_mut().enumerate() {
            for (i, p) in row.iter_mut().enumerate() {
                let inner = |k: usize| k > 0 && k < 3;
                let mut shift = || rng.random_range(-1.0..=1.0) * jitter;
                let dx = if inner(i) { shift() } else { 0.0 };
                let dy = if inner(j) { shift() } else { 0.0 };
                *p = (4.0 * i as f64 + dx, 4.0 * j as f64 + dy);
                if inner(i) && inner(j) {
                    inner_vertices.push(*p);
                }
            }
        }
        let mut cells = Vec::new();
        for j in 0..3 {
            for i in 0..3 {
                let ring = vec![v[j][i], v[j][i + 1], v[j + 1][i + 1], v[j + 1][i], v[j][i]];
                cells.push(RingIndex::new(&[vec![ring]]));
            }
        }
        (cells, inner_vertices)
    }

    #[test]
    fn a_partition_claims_every_point_once() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for seed in 0..20 {
            // Seed 0: an unjittered grid, whose shared edges hold exact grid points.
            let jitter = if seed == 0 { 0.0 } else { 1.0 };
            let (cells, vertices) = jittered_partition(seed, jitter);
            let mut points: Vec<(f64, f64)> = (0..300)
                .map(|_| (rng.random_range(0.01..11.99), rng.random_range(0.01..11.99)))
                .collect();
            points.extend(vertices);
            if seed == 0 {
                for k in 1..24 {
                    let t = k as f64 / 2.0;
                    points.extend([(4.0, t), (8.0, t), (t, 4.0), (t, 8.0)]);
                }
            }
            for (x, y) in points {
                let n = cells.iter().filter(|c| c.contains(x, y)).count();
                assert_eq!(n, 1, "seed {seed}: ({x}, {y}) is in {n} cells");
            }
        }
    }
}
