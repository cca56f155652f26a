//! The raster scan behind [`super::pixel_coverage`]: rings in pixel coordinates,
//! clipped to each pixel row (Sutherland–Hodgman) and integrated across the columns.

use crate::geometry::grid::Grid;

use super::{CoverageError, Polygon};

/// Shoelace signed area of a ring (positive counter-clockwise in x-right, y-up axes),
/// taken about the first vertex so that large projected coordinates keep their precision.
pub(super) fn ring_area(ring: &[[f64; 2]]) -> f64 {
    let Some(o) = ring.first() else {
        return 0.0;
    };
    let n = ring.len();
    (0..n)
        .map(|i| {
            let (a, b) = (ring[i], ring[(i + 1) % n]);
            let (ax, ay, bx, by) = (a[0] - o[0], a[1] - o[1], b[0] - o[0], b[1] - o[1]);
            ax * by - bx * ay
        })
        .sum::<f64>()
        / 2.0
}

/// All rings in pixel coordinates, exteriors with positive and holes with negative
/// shoelace area.
pub(super) fn oriented_pixel_rings(
    grid: &Grid,
    parts: &[Polygon],
) -> Result<Vec<Vec<[f64; 2]>>, CoverageError> {
    let mut out = Vec::new();
    for (part, poly) in parts.iter().enumerate() {
        let rings = std::iter::once(&poly.exterior).chain(poly.holes.iter());
        for (ring_no, ring) in rings.enumerate() {
            if let Some(vertex) = ring
                .iter()
                .position(|p| !(p[0].is_finite() && p[1].is_finite()))
            {
                return Err(CoverageError::NonFinite {
                    part,
                    ring: ring_no,
                    vertex,
                });
            }
            let mut px: Vec<[f64; 2]> = ring
                .iter()
                .map(|p| {
                    let (c, r) = grid.to_pixel(p[0], p[1]);
                    [c, r]
                })
                .collect();
            let want_positive = ring_no == 0;
            if (ring_area(&px) > 0.0) != want_positive {
                px.reverse();
            }
            if px.len() >= 3 {
                out.push(px);
            }
        }
    }
    Ok(out)
}

/// Calls `f(row, col, covered area in pixels)` for every grid pixel the rings cover,
/// counting only the part of a partial edge pixel that lies on the data
/// ([`Grid::extent_px`]).
pub(super) fn for_each_pixel(
    grid: &Grid,
    rings: &[Vec<[f64; 2]>],
    mut f: impl FnMut(usize, usize, f64),
) {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in rings.iter().flatten() {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let clamp = |v: f64, n: usize| v.clamp(0.0, n as f64) as usize;
    let (c0, c1) = (
        clamp(lo[0].floor(), grid.width),
        clamp(hi[0].ceil(), grid.width),
    );
    let (r0, r1) = (
        clamp(lo[1].floor(), grid.height),
        clamp(hi[1].ceil(), grid.height),
    );
    if c0 >= c1 || r0 >= r1 {
        return;
    }
    let mut acc = vec![0.0f64; c1 - c0];
    // The data's extent: partial last cells count only their part over the data.
    let (ew, eh) = grid.extent_px();
    let clip_x = ew < grid.width as f64;
    let (mut tmp, mut strip) = (Vec::new(), Vec::new());
    for row in r0..r1 {
        acc.iter_mut().for_each(|a| *a = 0.0);
        let y0 = row as f64;
        let y1 = (y0 + 1.0).min(eh);
        for ring in rings {
            clip_half_plane(ring, 1, y0, true, &mut tmp);
            clip_half_plane(&tmp, 1, y1, false, &mut strip);
            if clip_x {
                std::mem::swap(&mut tmp, &mut strip);
                clip_half_plane(&tmp, 0, ew, false, &mut strip);
            }
            accumulate_columns(&strip, y0, c0, &mut acc);
        }
        for (i, &a) in acc.iter().enumerate() {
            if a > 1e-12 {
                f(row, c0 + i, a.min(1.0));
            }
        }
    }
}

/// Sutherland–Hodgman against one axis-aligned half-plane: keeps the part of `ring`
/// with `p[axis] >= bound` (`keep_above`) or `p[axis] <= bound`, writing it to `out`.
fn clip_half_plane(
    ring: &[[f64; 2]],
    axis: usize,
    bound: f64,
    keep_above: bool,
    out: &mut Vec<[f64; 2]>,
) {
    out.clear();
    let inside = |p: &[f64; 2]| {
        if keep_above {
            p[axis] >= bound
        } else {
            p[axis] <= bound
        }
    };
    let cross = |a: &[f64; 2], b: &[f64; 2]| {
        let t = (bound - a[axis]) / (b[axis] - a[axis]);
        let mut p = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])];
        p[axis] = bound;
        p
    };
    let n = ring.len();
    for i in 0..n {
        let (prev, cur) = (&ring[(i + n - 1) % n], &ring[i]);
        match (inside(prev), inside(cur)) {
            (true, true) => out.push(*cur),
            (true, false) => out.push(cross(prev, cur)),
            (false, true) => {
                out.push(cross(prev, cur));
                out.push(*cur);
            }
            (false, false) => {}
        }
    }
}

/// Adds to `acc[c − c0]` the area of the closed ring `strip` (lying in the row strip
/// `[y0, y0 + 1]`) inside column `[c, c + 1]`: `−∫ (y − y0) dx` over each edge's part
/// in that column.
fn accumulate_columns(strip: &[[f64; 2]], y0: f64, c0: usize, acc: &mut [f64]) {
    let n = strip.len();
    let c_end = c0 + acc.len();
    for i in 0..n {
        let (a, b) = (strip[i], strip[(i + 1) % n]);
        if a[0] == b[0] {
            continue;
        }
        let (ya, yb) = (a[1] - y0, b[1] - y0);
        if ya <= 0.0 && yb <= 0.0 {
            continue;
        }
        let slope = (yb - ya) / (b[0] - a[0]);
        let y_at = |x: f64| ya + (x - a[0]) * slope;
        let sign = if b[0] > a[0] { -1.0 } else { 1.0 };
        let (lo, hi) = (a[0].min(b[0]), a[0].max(b[0]));
        let first = (lo.floor().max(c0 as f64)) as usize;
        let last = (hi.ceil().min(c_end as f64)).max(first as f64) as usize;
        for c in first..last {
            let x0 = lo.max(c as f64);
            let x1 = hi.min(c as f64 + 1.0);
            if x1 > x0 {
                acc[c - c0] += sign * (x1 - x0) * (y_at(x0) + y_at(x1)) / 2.0;
            }
        }
    }
}
