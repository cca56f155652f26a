//! The spatial join of points to zones through an R-tree (`rstar`): candidates by
//! bounding box, then an exact polygon test on each candidate's own edge index.
//!
//! # Runtime
//! Building is O(V log V) for V vertices in all; a query is O(log z + k·log v) for k
//! candidate zones of v vertices, so joining n points costs about n log V, not n × z × v:
//! a million detections in a zone of a million vertices take seconds.

use rstar::primitives::{GeomWithData, Rectangle};
use rstar::RTree;

use crate::geometry::items::Zone;
use crate::geometry::ring_index::RingIndex;

/// Zones indexed for point queries.
pub struct ZoneIndex {
    tree: RTree<GeomWithData<Rectangle<[f64; 2]>, usize>>,
    shapes: Vec<RingIndex>,
}

impl ZoneIndex {
    /// Indexes `zones` (positions in the slice are the ids returned by queries).
    pub fn new(zones: &[Zone]) -> Self {
        let boxes = zones
            .iter()
            .enumerate()
            .filter(|(_, z)| z.bbox().0.is_finite())
            .map(|(i, z)| {
                let (a, b, c, d) = z.bbox();
                GeomWithData::new(Rectangle::from_corners([a, b], [c, d]), i)
            })
            .collect();
        ZoneIndex {
            tree: RTree::bulk_load(boxes),
            shapes: zones.iter().map(|z| RingIndex::new(&z.polygons)).collect(),
        }
    }

    /// Indices of the zones a point lies in, ascending; membership is half-open on the
    /// boundary ([`crate::geometry::ring_index`]), so a point on an edge two zones share is in one
    /// of them.
    pub fn zones_at(&self, x: f64, y: f64) -> Vec<usize> {
        let mut hits: Vec<usize> = self
            .tree
            .locate_all_at_point(&[x, y])
            .map(|g| g.data)
            .filter(|&i| self.shapes[i].contains(x, y))
            .collect();
        hits.sort_unstable();
        hits
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::items::grid_zones;
    use geo::{Contains, Point};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Half-open membership, independently: strict containment of the point moved a
    /// little east and a very little south.
    fn brute(zones: &[Zone], x: f64, y: f64) -> Vec<usize> {
        let moved = Point::new(x + 1e-6, y - 1e-12);
        zones
            .iter()
            .enumerate()
            .filter(|(_, z)| z.to_geo().contains(&moved))
            .map(|(i, _)| i)
            .collect()
    }

    #[test]
    fn index_agrees_with_brute_force() {
        let mut zones = grid_zones((0.0, 0.0, 50.0, 30.0), 7.0);
        // An L-shaped zone over the grid, with a hole.
        zones.push(Zone {
            id: "L".into(),
            name: "L".into(),
            polygons: vec![vec![
                vec![
                    (1.0, 1.0),
                    (20.0, 1.0),
                    (20.0, 5.0),
                    (5.0, 5.0),
                    (5.0, 25.0),
                    (1.0, 25.0),
                    (1.0, 1.0),
                ],
                vec![(2.0, 2.0), (3.0, 2.0), (3.0, 3.0), (2.0, 3.0), (2.0, 2.0)],
            ]],
        });
        let idx = ZoneIndex::new(&zones);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..400 {
            let x = rng.random_range(-1.0..51.0);
            let y = rng.random_range(-1.0..31.0);
            assert_eq!(idx.zones_at(x, y), brute(&zones, x, y), "({x}, {y})");
        }
        // Issue 10, item 5: corners and edges of the 7 m grid are in one grid zone each.
        let grid = zones.len() - 1;
        for (x, y) in [
            (7.0, 23.0),
            (14.0, 16.0),
            (7.0, 20.0),
            (10.0, 23.0),
            (0.0, 30.0),
        ] {
            let hits: Vec<usize> = idx
                .zones_at(x, y)
                .into_iter()
                .filter(|&z| z < grid)
                .collect();
            assert_eq!(hits.len(), 1, "({x}, {y}): {hits:?}");
            assert_eq!(hits, brute(&zones[..grid], x, y));
        }
        let l = zones.len() - 1;
        assert!(
            idx.zones_at(2.5, 2.5).iter().all(|&z| z != l),
            "a point in the hole is not in the zone"
        );
        assert!(idx.zones_at(3.5, 3.5).contains(&l));
        assert!(idx.zones_at(-5.0, -5.0).is_empty());
    }
}
