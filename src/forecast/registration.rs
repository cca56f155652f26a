//! Horizontal co-registration check between two vegetation-height maps.
//!
//! Two UAV surveys of the same site on different dates yield two per-cell
//! vegetation-height maps (Hv, metres, NaN = nodata) on the same grid. Before
//! growth can be measured cell by cell, their horizontal misregistration must
//! be known: a shift of more than about one cell turns edges of shrubs into
//! spurious "growth" or "die-back". [`misregistration`] estimates that shift.
//!
//! Method: for every integer shift `(sx, sy)` within `±max_shift` cells, the
//! Pearson (zero-normalised) correlation between `earlier[r, c]` and
//! `later[r + sy, c + sx]` is computed over the cell pairs that are finite in
//! both maps. Shifts with too few pairs or zero variance are skipped. The
//! integer maximum is refined to sub-cell precision by fitting a 1-D parabola
//! through the peak and its two neighbours along each axis independently.

use ndarray::ArrayView2;

/// Estimated shift of `later` relative to `earlier`, in cells (positive x =
/// later's features are to the right/east, i.e. higher column index; positive
/// y = lower, higher row index).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Shift {
    /// Shift along columns (x, east positive), in cells, sub-cell refined.
    pub dx_cells: f64,
    /// Shift along rows (y, down/south positive), in cells, sub-cell refined.
    pub dy_cells: f64,
    /// Normalised cross-correlation at the best integer shift (−1..1).
    pub peak_correlation: f64,
    /// Correlation at zero shift (NaN if the zero shift did not qualify).
    pub zero_correlation: f64,
    /// Number of cell pairs valid in both maps at the best integer shift.
    pub overlap_cells: usize,
}

impl Shift {
    /// Euclidean length of the shift, `hypot(dx, dy)`, in cells.
    pub fn magnitude_cells(&self) -> f64 {
        self.dx_cells.hypot(self.dy_cells)
    }
}

/// Estimates the horizontal shift of `later` relative to `earlier` by
/// brute-force normalised cross-correlation over integer shifts
/// `|sx|, |sy| <= max_shift`, with parabolic sub-cell refinement (clamped to
/// ±0.5 cell, applied per axis only when both neighbours qualified and the
/// parabola is concave).
///
/// A shift qualifies when it has at least `max(16, ⌈25 %⌉ of the finite cells
/// of earlier)` valid pairs and non-zero variance in both maps. Returns `None`
/// when the shapes differ or no shift qualifies (e.g. all-NaN or constant
/// maps).
///
/// # Runtime
///
/// O((2·max_shift + 1)² · rows · cols), single-threaded, f64 accumulation;
/// a 300 × 300 map with `max_shift = 3` costs ≈ 4.4 M pair visits.
pub fn misregistration(
    earlier: ArrayView2<f32>,
    later: ArrayView2<f32>,
    max_shift: usize,
) -> Option<Shift> {
    if earlier.dim() != later.dim() {
        return None;
    }
    let valid_earlier = earlier.iter().filter(|v| v.is_finite()).count();
    let min_pairs = 16.max((valid_earlier as f64 * 0.25).ceil() as usize);
    // Reference values keep the one-pass sums well conditioned and make
    // constant maps have exactly zero variance.
    let first = |a: &ArrayView2<f32>| a.iter().find(|v| v.is_finite()).map(|&v| f64::from(v));
    let refs = (first(&earlier)?, first(&later)?);
    let m = max_shift as isize;
    let n = 2 * max_shift + 1;
    let mut grid: Vec<Option<(f64, usize)>> = Vec::with_capacity(n * n);
    for sy in -m..=m {
        for sx in -m..=m {
            grid.push(correlation(&earlier, &later, sx, sy, refs, min_pairs));
        }
    }
    let at = |sx: isize, sy: isize| {
        let inside = sx.abs() <= m && sy.abs() <= m;
        let cell = inside.then(|| grid[((sy + m) as usize) * n + (sx + m) as usize]);
        cell.flatten().map(|(r, _)| r)
    };
    let (best_idx, (peak, overlap)) = grid
        .iter()
        .enumerate()
        .filter_map(|(i, g)| g.map(|g| (i, g)))
        .max_by(|a, b| a.1 .0.total_cmp(&b.1 .0))?;
    let bx = (best_idx % n) as isize - m;
    let by = (best_idx / n) as isize - m;
    // Vertex of the parabola through (-1, lo), (0, peak), (1, hi).
    let refine = |lo: Option<f64>, hi: Option<f64>| match (lo, hi) {
        (Some(lo), Some(hi)) if lo - 2.0 * peak + hi < 0.0 => {
            (0.5 * (lo - hi) / (lo - 2.0 * peak + hi)).clamp(-0.5, 0.5)
        }
        _ => 0.0,
    };
    Some(Shift {
        dx_cells: bx as f64 + refine(at(bx - 1, by), at(bx + 1, by)),
        dy_cells: by as f64 + refine(at(bx, by - 1), at(bx, by + 1)),
        peak_correlation: peak,
        zero_correlation: at(0, 0).unwrap_or(f64::NAN),
        overlap_cells: overlap,
    })
}

/// Pearson correlation of `a[r, c]` with `b[r + sy, c + sx]` over pairs
/// finite in both, with the pair count; `None` if it does not qualify.
fn correlation(
    a: &ArrayView2<f32>,
    b: &ArrayView2<f32>,
    sx: isize,
    sy: isize,
    (ref_a, ref_b): (f64, f64),
    min_pairs: usize,
) -> Option<(f64, usize)> {
    let (rows, cols) = (a.nrows() as isize, a.ncols() as isize);
    let (r0, r1) = ((-sy).max(0), rows.min(rows - sy));
    let (c0, c1) = ((-sx).max(0), cols.min(cols - sx));
    let (mut k, mut sa, mut sb, mut saa, mut sbb, mut sab) = (0usize, 0.0, 0.0, 0.0, 0.0, 0.0);
    for r in r0..r1 {
        for c in c0..c1 {
            let va = a[[r as usize, c as usize]];
            let vb = b[[(r + sy) as usize, (c + sx) as usize]];
            if va.is_finite() && vb.is_finite() {
                let (x, y) = (f64::from(va) - ref_a, f64::from(vb) - ref_b);
                k += 1;
                sa += x;
                sb += y;
                saa += x * x;
                sbb += y * y;
                sab += x * y;
            }
        }
    }
    if k < min_pairs {
        return None;
    }
    let kf = k as f64;
    let (va, vb) = (saa - sa * sa / kf, sbb - sb * sb / kf);
    // Relative threshold: rounding must not turn a constant overlap into signal.
    if !(va > 1e-12 * saa && vb > 1e-12 * sbb) {
        return None;
    }
    Some((
        ((sab - sa * sb / kf) / (va * vb).sqrt()).clamp(-1.0, 1.0),
        k,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Map of `f(x = col, y = row)`.
    fn sample(rows: usize, cols: usize, f: impl Fn(f64, f64) -> f32) -> Array2<f32> {
        Array2::from_shape_fn((rows, cols), |(r, c)| f(c as f64, r as f64))
    }

    /// Sum of Gaussian blobs (amplitude, x0, y0, sigma) at continuous (x, y).
    fn blobs(b: &[(f64, f64, f64, f64)], x: f64, y: f64) -> f32 {
        b.iter()
            .map(|&(a, x0, y0, s)| {
                a * (-((x - x0).powi(2) + (y - y0).powi(2)) / (2.0 * s * s)).exp()
            })
            .sum::<f64>() as f32
    }

    fn random_blobs(rng: &mut ChaCha8Rng, n: usize, size: f64) -> Vec<(f64, f64, f64, f64)> {
        (0..n)
            .map(|_| {
                let a = rng.random_range(0.2..1.2);
                let (x, y) = (rng.random_range(0.0..size), rng.random_range(0.0..size));
                (a, x, y, rng.random_range(2.5..6.0))
            })
            .collect()
    }

    #[test]
    fn recovers_integer_shift_of_smoothed_noise() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = 60usize;
        let noise = Array2::from_shape_fn((n + 20, n + 20), |_| rng.random_range(0.0..1.0f64));
        // 7x7 box-filtered white noise at map cell (r, c), valid up to 7 cells outside.
        let field = |r: isize, c: isize| {
            let (r, c) = ((r + 10) as usize, (c + 10) as usize);
            (noise.slice(ndarray::s![r - 3..=r + 3, c - 3..=c + 3]).sum() / 49.0) as f32
        };
        let (dx, dy) = (2isize, -1isize);
        let earlier = Array2::from_shape_fn((n, n), |(r, c)| field(r as isize, c as isize));
        let later = Array2::from_shape_fn((n, n), |(r, c)| {
            let (sr, sc) = (r as isize - dy, c as isize - dx);
            if (0..n as isize).contains(&sr) && (0..n as isize).contains(&sc) {
                field(sr, sc) + rng.random_range(-0.01..0.01f32)
            } else {
                f32::NAN
            }
        });
        let s = misregistration(earlier.view(), later.view(), 4).unwrap();
        assert!((s.dx_cells - 2.0).abs() < 0.15, "{s:?}");
        assert!((s.dy_cells + 1.0).abs() < 0.15, "{s:?}");
        assert!(s.peak_correlation > 0.9, "{s:?}");
        assert!(s.zero_correlation < s.peak_correlation, "{s:?}");
    }

    #[test]
    fn recovers_sub_cell_shift_of_analytic_field() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let b = random_blobs(&mut rng, 25, 60.0);
        let (tx, ty) = (0.3, -0.4);
        let earlier = sample(60, 60, |x, y| blobs(&b, x + 0.5, y + 0.5));
        let later = sample(60, 60, |x, y| blobs(&b, x + 0.5 - tx, y + 0.5 - ty));
        let s = misregistration(earlier.view(), later.view(), 3).unwrap();
        assert!((s.dx_cells - tx).abs() < 0.15, "{s:?}");
        assert!((s.dy_cells - ty).abs() < 0.15, "{s:?}");
    }

    #[test]
    fn zero_shift_with_nan_holes() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let b = random_blobs(&mut rng, 25, 60.0);
        let mut holey = |noise: f32| {
            Array2::from_shape_fn((60, 60), |(r, c)| {
                let v = blobs(&b, c as f64, r as f64) + rng.random_range(-noise..=noise);
                let hole = rng.random_bool(0.2);
                Some(v).filter(|_| !hole).unwrap_or(f32::NAN)
            })
        };
        let (earlier, later) = (holey(0.0), holey(0.02));
        let s = misregistration(earlier.view(), later.view(), 3).unwrap();
        assert!(s.magnitude_cells() < 0.1, "{s:?}");
        assert_eq!(s.peak_correlation, s.zero_correlation);
        // About 64 % of the 3600 cells are valid in both.
        assert!((2000..2600).contains(&s.overlap_cells), "{s:?}");
    }

    #[test]
    fn degenerate_inputs_give_none() {
        let nan = Array2::from_elem((30, 30), f32::NAN);
        assert_eq!(misregistration(nan.view(), nan.view(), 2), None);
        let flat = Array2::from_elem((30, 30), 1.3f32);
        let b = vec![(1.0, 15.0, 15.0, 4.0)];
        let blob = sample(30, 30, |x, y| blobs(&b, x, y));
        assert_eq!(misregistration(flat.view(), flat.view(), 2), None);
        assert_eq!(misregistration(flat.view(), blob.view(), 2), None);
        assert_eq!(misregistration(blob.view(), flat.view(), 2), None);
        let other = sample(30, 31, |x, y| blobs(&b, x, y));
        assert_eq!(misregistration(blob.view(), other.view(), 2), None);
        assert!(misregistration(blob.view(), blob.view(), 2).is_some());
    }

    #[test]
    fn sign_convention_blob_moves_east() {
        let e = vec![(1.0, 20.0, 20.0, 3.0)];
        let l = vec![(1.0, 23.0, 20.0, 3.0)]; // (x = col, y = row)
        let earlier = sample(41, 41, |x, y| blobs(&e, x, y));
        let later = sample(41, 41, |x, y| blobs(&l, x, y));
        let s = misregistration(earlier.view(), later.view(), 5).unwrap();
        assert!((s.dx_cells - 3.0).abs() < 0.05, "{s:?}");
        assert!(s.dy_cells.abs() < 0.05, "{s:?}");
        assert!((s.magnitude_cells() - 3.0).abs() < 0.05, "{s:?}");
        assert!(s.peak_correlation > 0.99, "{s:?}");
        // Mirror: swapping the maps flips the sign.
        let back = misregistration(later.view(), earlier.view(), 5).unwrap();
        assert!((back.dx_cells + 3.0).abs() < 0.05, "{back:?}");
    }
}
