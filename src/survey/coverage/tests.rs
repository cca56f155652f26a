//! Tests of the pixel coverage against hand-computed areas and supersampling.

use super::*;
use crate::geometry::grid::Grid;
use ndarray::Array2;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A grid of 1 m pixels whose top-left corner is at (0, height).
fn unit_grid(width: usize, height: usize) -> Grid {
    Grid {
        width,
        height,
        geotransform: [0.0, 1.0, 0.0, height as f64, 0.0, -1.0],
        crs_wkt: String::new(),
        partial_px: None,
        metres_per_unit: 1.0,
    }
}

fn weight_map(grid: &Grid, parts: &[Polygon]) -> Array2<f64> {
    let mut m = Array2::zeros((grid.height, grid.width));
    for w in pixel_coverage(grid, parts).unwrap().weights {
        m[(w.row, w.col)] += w.area_m2;
    }
    m
}

/// Even-odd point-in-polygon over all rings.
fn inside(parts: &[Polygon], x: f64, y: f64) -> bool {
    let mut odd = false;
    for ring in parts
        .iter()
        .flat_map(|p| std::iter::once(&p.exterior).chain(&p.holes))
    {
        for i in 0..ring.len() {
            let (a, b) = (ring[i], ring[(i + 1) % ring.len()]);
            if (a[1] > y) != (b[1] > y) && x < a[0] + (y - a[1]) / (b[1] - a[1]) * (b[0] - a[0]) {
                odd = !odd;
            }
        }
    }
    odd
}

/// A star-shaped (hence simple) ring around `(cx, cy)` with radii in `[r_lo, r_hi]`:
/// vertex `i` at angle `(i + u)·τ/n`, u ∈ [0, 0.5), so consecutive vertices are less
/// than `1.5·τ/n` apart and every edge stays at least `r_lo·cos(0.75·τ/n)` from the
/// centre (the room left for a hole).
fn star(rng: &mut ChaCha8Rng, cx: f64, cy: f64, r_lo: f64, r_hi: f64, n: usize) -> Vec<[f64; 2]> {
    let step = std::f64::consts::TAU / n as f64;
    let angles: Vec<f64> = (0..n)
        .map(|i| (i as f64 + rng.random_range(0.0..0.5)) * step)
        .collect();
    angles
        .iter()
        .map(|a| {
            let r = rng.random_range(r_lo..r_hi);
            [cx + r * a.cos(), cy + r * a.sin()]
        })
        .collect()
}

#[test]
fn square_half_over_a_pixel_boundary() {
    let g = unit_grid(2, 1);
    let band = ndarray::array![[0.0f32, 1.0]];
    let sq = Polygon::rect(0.5, 0.25, 1.5, 0.75);
    let s = zone_stats(&g, band.view(), &[sq]).unwrap();
    let sum = s.summary.unwrap();
    assert!((sum.mean - 0.5).abs() < 1e-12);
    assert!((sum.std - 0.5).abs() < 1e-12);
    assert!((s.area_m2 - 0.5).abs() < 1e-12 && (s.valid_area_m2 - 0.5).abs() < 1e-12);
    assert_eq!(s.valid_fraction, Some(1.0));
}

#[test]
fn triangle_by_hand() {
    // Triangle (0,0), (2,0), (0,2) on a 2 × 2 grid: the bottom-left pixel is whole, its
    // right and upper neighbours are half covered, the top-right one not at all.
    let g = unit_grid(2, 2);
    let tri = Polygon::new(vec![[0.0, 0.0], [2.0, 0.0], [0.0, 2.0]], vec![]);
    let w = weight_map(&g, std::slice::from_ref(&tri));
    let expect = ndarray::array![[0.5, 0.0], [1.0, 0.5]];
    assert!((&w - &expect).iter().all(|d| d.abs() < 1e-12), "{w:?}");
    let band = ndarray::array![[3.0f32, 100.0], [1.0, 2.0]];
    let s = zone_stats(&g, band.view(), &[tri]).unwrap();
    assert!((s.summary.unwrap().mean - (1.0 + 0.5 * 2.0 + 0.5 * 3.0) / 2.0).abs() < 1e-12);
}

#[test]
fn hole_and_multipolygon_by_hand() {
    let g = unit_grid(4, 4);
    let hole = vec![[0.5, 0.5], [0.5, 1.5], [1.5, 1.5], [1.5, 0.5]];
    let poly = Polygon::new(Polygon::rect(0.0, 0.0, 2.0, 2.0).exterior, vec![hole]);
    let far = Polygon::rect(3.0, 3.0, 4.0, 4.0);
    let w = weight_map(&g, &[poly.clone(), far.clone()]);
    let expect = ndarray::array![
        [0.0, 0.0, 0.0, 1.0],
        [0.0, 0.0, 0.0, 0.0],
        [0.75, 0.75, 0.0, 0.0],
        [0.75, 0.75, 0.0, 0.0]
    ];
    assert!((&w - &expect).iter().all(|d| d.abs() < 1e-12), "{w:?}");
    assert!((poly.area_m2() - 3.0).abs() < 1e-12);
    // A hole given in the same orientation as its exterior still subtracts.
    let mut same = poly.clone();
    same.holes[0].reverse();
    assert_eq!(weight_map(&g, &[same]), weight_map(&g, &[poly]));
}

#[test]
fn nodata_and_outside_area_are_reported() {
    let g = unit_grid(2, 1);
    let band = ndarray::array![[f32::NAN, 4.0]];
    // 3 m² box: 1 m² on nodata, 1 m² on the valid pixel, 1 m² off the grid.
    let s = zone_stats(&g, band.view(), &[Polygon::rect(0.0, 0.0, 3.0, 1.0)]).unwrap();
    assert_eq!(s.summary.unwrap().mean, 4.0);
    assert!((s.area_m2 - 3.0).abs() < 1e-12 && (s.valid_area_m2 - 1.0).abs() < 1e-12);
    assert!((s.valid_fraction.unwrap() - 1.0 / 3.0).abs() < 1e-12);
    let off = zone_stats(&g, band.view(), &[Polygon::rect(10.0, 10.0, 11.0, 11.0)]).unwrap();
    assert_eq!((off.summary, off.valid_area_m2), (None, 0.0));
    let flat = zone_stats(&g, band.view(), &[Polygon::rect(0.5, 0.5, 0.5, 0.9)]).unwrap();
    assert_eq!((flat.summary, flat.valid_fraction), (None, None));
    assert!(zone_stats(&g, band.view(), &[]).unwrap().summary.is_none());
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let g = unit_grid(2, 2);
    let nan = Polygon::new(vec![[0.0, 0.0], [1.0, f64::NAN], [1.0, 1.0]], vec![]);
    let err = pixel_coverage(&g, &[Polygon::rect(0.0, 0.0, 1.0, 1.0), nan]).unwrap_err();
    assert_eq!(
        err,
        CoverageError::NonFinite {
            part: 1,
            ring: 0,
            vertex: 1
        }
    );
    let mut rotated = g.clone();
    rotated.geotransform[2] = 0.1;
    assert!(matches!(
        pixel_coverage(&rotated, &[]),
        Err(CoverageError::Grid { .. })
    ));
    let huge = Polygon::rect(-1e300, -1e300, 1e300, 1e300);
    let w = weight_map(&g, &[huge]);
    assert!(w.iter().all(|&v| (v - 1.0).abs() < 1e-12), "{w:?}");
}

#[test]
fn random_polygons_against_supersampling() {
    // Off-origin grid of 0.5 m pixels; star polygons with a star hole.
    let grid = Grid {
        width: 12,
        height: 10,
        geotransform: [500_000.0, 0.5, 0.0, 6_000_005.0, 0.0, -0.5],
        crs_wkt: String::new(),
        partial_px: None,
        metres_per_unit: 1.0,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n_sub = 64;
    for _ in 0..6 {
        let (cx, cy) = (
            rng.random_range(500_001.5..500_004.5),
            rng.random_range(6_000_001.5..6_000_003.5),
        );
        let outer = star(&mut rng, cx, cy, 0.8, 1.5, 9);
        let hole = star(&mut rng, cx, cy, 0.1, 0.6, 5);
        let parts = [Polygon::new(outer, vec![hole])];
        let w = weight_map(&grid, &parts);
        for ((r, c), &got) in w.indexed_iter() {
            let mut hits = 0;
            for i in 0..n_sub {
                for j in 0..n_sub {
                    let (x, y) = grid.to_world(
                        c as f64 + (j as f64 + 0.5) / n_sub as f64,
                        r as f64 + (i as f64 + 0.5) / n_sub as f64,
                    );
                    hits += inside(&parts, x, y) as usize;
                }
            }
            // Sampling error: a boundary of length ≤ 2 pixel sides per pixel, each
            // misclassifying at most one sample row of 1/n_sub.
            let reference = 0.25 * hits as f64 / (n_sub * n_sub) as f64;
            assert!(
                (got - reference).abs() <= 0.25 * 3.0 / n_sub as f64,
                "pixel ({r},{c}): {got} vs {reference}"
            );
        }
        let total = pixel_coverage(&grid, &parts).unwrap();
        assert!((total.in_grid_area_m2 - parts[0].area_m2()).abs() < 1e-9);
    }
}

#[test]
fn a_million_pixel_zone_is_covered_exactly() {
    // A 256-gon of radius 480 m on a 1000 × 1000 grid of 1 m pixels (≈ 7·10⁵ pixels).
    let grid = unit_grid(1000, 1000);
    let ring: Vec<[f64; 2]> = (0..256)
        .map(|i| {
            let a = i as f64 * std::f64::consts::TAU / 256.0;
            [500.0 + 480.0 * a.cos(), 500.0 + 480.0 * a.sin()]
        })
        .collect();
    let poly = Polygon::new(ring, vec![]);
    let cov = pixel_coverage(&grid, std::slice::from_ref(&poly)).unwrap();
    assert!((cov.in_grid_area_m2 - poly.area_m2()).abs() < 1e-6 * poly.area_m2());
    let full = cov
        .weights
        .iter()
        .filter(|w| w.area_m2 > 1.0 - 1e-9)
        .count();
    assert!(
        full > 700_000 && cov.weights.len() < full + 4 * 1000,
        "{}",
        cov.weights.len()
    );
}

proptest! {
    #[test]
    fn weights_sum_to_the_area_inside_the_grid(seed in 0u64..10_000, n in 4usize..12) {
        let grid = unit_grid(20, 20);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (cx, cy) = (rng.random_range(6.0..14.0), rng.random_range(6.0..14.0));
        let outer = star(&mut rng, cx, cy, 0.3, 5.5, n);
        let poly = Polygon::new(outer, vec![star(&mut rng, cx, cy, 0.02, 0.11, 4)]);
        let cov = pixel_coverage(&grid, std::slice::from_ref(&poly)).unwrap();
        prop_assert!((cov.in_grid_area_m2 - poly.area_m2()).abs() < 1e-9);
        prop_assert!((cov.area_m2 - poly.area_m2()).abs() < 1e-9);
        prop_assert!(cov.weights.iter().all(|w| w.area_m2 > 0.0 && w.area_m2 <= 1.0));
    }
}

/// Issue 10, item 4: on a grid whose last column and row are partial (a DSM that is not
/// a whole number of cells), each pixel's weight is the zone's area over the part of
/// the pixel that lies on the data, checked by supersampling.
#[test]
fn partial_edge_pixels_weigh_only_their_data() {
    let mut grid = unit_grid(4, 3);
    grid.partial_px = Some((3.25, 2.5));
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    for _ in 0..20 {
        let ring = star(&mut rng, 2.0, 1.5, 0.5, 2.5, 9);
        let parts = [Polygon::new(ring, vec![])];
        let w = weight_map(&grid, &parts);
        let n = 200;
        for row in 0..3 {
            for col in 0..4 {
                // Supersample the pixel, counting only points on the data: x < 3.25 and,
                // rows counted down from the top edge at y = 3, row < 2.5.
                let mut hits = 0;
                for j in 0..n {
                    for i in 0..n {
                        let px = col as f64 + (i as f64 + 0.5) / n as f64;
                        let pr = row as f64 + (j as f64 + 0.5) / n as f64;
                        if px < 3.25 && pr < 2.5 && inside(&parts, px, 3.0 - pr) {
                            hits += 1;
                        }
                    }
                }
                let want = hits as f64 / (n * n) as f64;
                assert!(
                    (w[(row, col)] - want).abs() < 0.02,
                    "pixel ({row}, {col}): {} vs {want}",
                    w[(row, col)]
                );
            }
        }
        let cov = pixel_coverage(&grid, &parts).unwrap();
        assert!(cov.in_grid_area_m2 <= 3.25 * 2.5 + 1e-9);
    }
}
