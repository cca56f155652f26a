//! Gaussian high-pass of a DSM with nodata: `veg = DSM − G_σ(DSM)` (paper §2.3).
//!
//! The blur is a normalized convolution: the masked values and the validity mask are
//! blurred with the same truncated kernel and divided, so nodata pixels take no part.
//! Borders follow `scipy.ndimage.gaussian_filter`'s default: mode `reflect`
//! (`d c b a | a b c d | d c b a`), kernel truncated at 4σ, radius `⌊4σ + 0.5⌋`.
//!
//! The work is done on a strip of rows at a time; given the rows it needs (the strip
//! plus a halo of `radius` rows, reflected at the raster's top and bottom), the result
//! for each output pixel is computed in the same order whatever the strip, so any strip
//! decomposition gives bit-identical output.
//!
//! This is the reference path (`--exact-gaussian`); the default is the recursive filter of
//! [`super::fast_gaussian`], and σ below [`super::FAST_MIN_SIGMA_PX`] always uses this one.
//!
//! # Runtime
//! O(radius) per pixel and pass, two separable passes, rows in parallel.

use ndarray::{Array2, ArrayView2};
use rayon::prelude::*;

use super::window::DsmWindow;

/// A truncated, normalised 1-D Gaussian kernel.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianKernel {
    /// Standard deviation in pixels.
    pub sigma_px: f64,
    /// Weights for offsets `-radius..=radius`, summing to 1.
    pub weights: Vec<f64>,
}

impl GaussianKernel {
    /// The kernel scipy uses for `gaussian_filter(sigma, truncate=4.0)`.
    ///
    /// `sigma_px` must be positive and finite (checked by the caller's parameter validation).
    pub fn new(sigma_px: f64) -> Self {
        let radius = (4.0 * sigma_px + 0.5) as usize;
        let mut weights: Vec<f64> = (-(radius as isize)..=radius as isize)
            .map(|i| (-0.5 * (i as f64 / sigma_px).powi(2)).exp())
            .collect();
        let sum: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= sum);
        GaussianKernel { sigma_px, weights }
    }

    /// Half-width of the kernel in pixels.
    pub fn radius(&self) -> usize {
        self.weights.len() / 2
    }
}

/// Maps an index that may lie outside `0..n` back inside by scipy's `reflect` rule
/// (the edge pixel is repeated: `… 1 0 | 0 1 … n−1 | n−1 n−2 …`).
pub fn reflect_index(i: isize, n: usize) -> usize {
    let n = n as isize;
    let period = 2 * n;
    let m = i.rem_euclid(period);
    (if m < n { m } else { period - 1 - m }) as usize
}

/// The raster rows (`lo..hi`) needed to filter output rows `out_lo..out_hi` of a raster
/// `height` rows tall with a kernel of this `radius`.
pub fn rows_needed(out_lo: usize, out_hi: usize, radius: usize, height: usize) -> (usize, usize) {
    let first = out_lo as isize - radius as isize;
    let last = out_hi as isize + radius as isize; // exclusive
    let mapped = (first..last).map(|i| reflect_index(i, height));
    let (mut lo, mut hi) = (usize::MAX, 0);
    for m in mapped {
        lo = lo.min(m);
        hi = hi.max(m + 1);
    }
    (lo, hi)
}

/// High-passes rows `out_lo..out_hi` of a raster `height` rows tall.
///
/// `src` holds raster rows `src_lo..src_lo + src.nrows()` over the full width, NaN
/// for nodata; it must include [`rows_needed`]. Returns `veg` for the output rows, NaN
/// where the DSM is nodata.
pub fn highpass_rows(
    src: ArrayView2<f32>,
    src_lo: usize,
    height: usize,
    out_lo: usize,
    out_hi: usize,
    kernel: &GaussianKernel,
) -> Array2<f32> {
    let win = DsmWindow {
        data: src,
        row0: src_lo,
        col0: 0,
        height,
        width: src.ncols(),
    };
    highpass_window(&win, (out_lo, out_hi), (0, src.ncols()), kernel)
}

/// High-passes the block `rows × cols` (raster indices) of `win`, which must hold
/// [`rows_needed`] of both. Returns `veg`, NaN where the DSM is nodata. Each output
/// is summed in the same order whatever the window, so any tiling gives identical bits.
pub fn highpass_window(
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    kernel: &GaussianKernel,
) -> Array2<f32> {
    let radius = kernel.radius() as isize;
    let src_w = win.data.ncols();
    let (n_out, tw) = (rows.1 - rows.0, cols.1 - cols.0);
    let mut out = Array2::<f32>::from_elem((n_out, tw), f32::NAN);
    out.axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each_init(
            || (vec![0.0f64; src_w], vec![0.0f64; src_w]),
            |(col_v, col_m), (j, mut out_row)| {
                let r = (rows.0 + j) as isize;
                col_v.iter_mut().for_each(|v| *v = 0.0);
                col_m.iter_mut().for_each(|v| *v = 0.0);
                // Vertical pass: weighted sum of the rows around r.
                for (t, &w) in kernel.weights.iter().enumerate() {
                    let y = reflect_index(r + t as isize - radius, win.height) - win.row0;
                    let row = win.data.row(y);
                    for ((sv, sm), &v) in col_v.iter_mut().zip(col_m.iter_mut()).zip(row.iter()) {
                        if !v.is_nan() {
                            *sv += w * v as f64;
                            *sm += w;
                        }
                    }
                }
                // Horizontal pass on the column sums, then the high-pass.
                let centre = win.data.row(r as usize - win.row0);
                for (i, o) in out_row.iter_mut().enumerate() {
                    let x = cols.0 + i;
                    let v = centre[x - win.col0];
                    if v.is_nan() {
                        continue;
                    }
                    let (mut sv, mut sm) = (0.0f64, 0.0f64);
                    for (t, &w) in kernel.weights.iter().enumerate() {
                        let xx = reflect_index(x as isize + t as isize - radius, win.width);
                        sv += w * col_v[xx - win.col0];
                        sm += w * col_m[xx - win.col0];
                    }
                    *o = (v as f64 - sv / sm) as f32;
                }
            },
        );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Obviously-correct reference: a direct 2-D truncated-kernel normalized convolution.
    fn direct_highpass(dsm: &Array2<f32>, sigma_px: f64) -> Array2<f32> {
        let (h, w) = dsm.dim();
        let radius = (4.0 * sigma_px + 0.5) as isize;
        let g = |d: isize| (-0.5 * (d as f64 / sigma_px).powi(2)).exp();
        let mut out = Array2::from_elem((h, w), f32::NAN);
        for y in 0..h {
            for x in 0..w {
                let c = dsm[[y, x]];
                if c.is_nan() {
                    continue;
                }
                let (mut sv, mut sm) = (0.0, 0.0);
                for dy in -radius..=radius {
                    for dx in -radius..=radius {
                        let yy = reflect_index(y as isize + dy, h);
                        let xx = reflect_index(x as isize + dx, w);
                        let v = dsm[[yy, xx]];
                        if !v.is_nan() {
                            let wgt = g(dy) * g(dx);
                            sv += wgt * v as f64;
                            sm += wgt;
                        }
                    }
                }
                out[[y, x]] = (c as f64 - sv / sm) as f32;
            }
        }
        out
    }

    fn random_dsm(h: usize, w: usize, seed: u64, holes: bool) -> Array2<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        Array2::from_shape_fn((h, w), |(y, x)| {
            if holes && ((y / 3 + x / 4) % 7 == 0 || rng.random::<f64>() < 0.05) {
                f32::NAN
            } else {
                (250.0 + 0.01 * x as f64 + 0.02 * y as f64 + rng.random::<f64>() * 0.1) as f32
            }
        })
    }

    fn max_abs_diff(a: &Array2<f32>, b: &Array2<f32>) -> f64 {
        a.iter()
            .zip(b.iter())
            .map(|(&p, &q)| {
                assert_eq!(p.is_nan(), q.is_nan(), "nodata pattern differs");
                if p.is_nan() {
                    0.0
                } else {
                    (p as f64 - q as f64).abs()
                }
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn reflect_matches_scipy_rule() {
        let idx: Vec<usize> = (-4..8).map(|i| reflect_index(i, 4)).collect();
        assert_eq!(idx, vec![3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0]);
        assert_eq!(reflect_index(-1, 1), 0);
        assert_eq!(reflect_index(9, 1), 0);
    }

    #[test]
    fn kernel_is_scipys() {
        let k = GaussianKernel::new(2.0);
        assert_eq!(k.radius(), 8);
        assert!((k.weights.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert_eq!(GaussianKernel::new(12.5).radius(), 50);
        assert_eq!(GaussianKernel::new(0.6).radius(), 2);
    }

    #[test]
    fn matches_direct_convolution_with_holes_and_borders() {
        for (h, w, sigma, seed) in [
            (23, 31, 2.0, 1),
            (17, 9, 3.3, 2),
            (40, 40, 1.2, 3),
            (5, 60, 4.0, 4),
        ] {
            let dsm = random_dsm(h, w, seed, true);
            let want = direct_highpass(&dsm, sigma);
            let got = highpass_rows(dsm.view(), 0, h, 0, h, &GaussianKernel::new(sigma));
            let diff = max_abs_diff(&got, &want);
            assert!(diff <= 1e-4, "h={h} w={w} σ={sigma}: max diff {diff} m");
        }
    }

    #[test]
    fn strips_give_identical_rows() {
        let (h, w, sigma) = (37, 21, 2.5);
        let dsm = random_dsm(h, w, 9, true);
        let k = GaussianKernel::new(sigma);
        let whole = highpass_rows(dsm.view(), 0, h, 0, h, &k);
        for strip in [1, 4, 10] {
            let mut lo = 0;
            while lo < h {
                let hi = (lo + strip).min(h);
                let (a, b) = rows_needed(lo, hi, k.radius(), h);
                let part = highpass_rows(dsm.slice(ndarray::s![a..b, ..]), a, h, lo, hi, &k);
                for j in 0..hi - lo {
                    for x in 0..w {
                        let (p, q) = (part[[j, x]], whole[[lo + j, x]]);
                        assert!(
                            p.to_bits() == q.to_bits(),
                            "strip {strip} row {} col {x}",
                            lo + j
                        );
                    }
                }
                lo = hi;
            }
        }
    }

    #[test]
    fn flat_surface_has_no_vegetation() {
        let dsm = Array2::from_elem((12, 12), 100.0f32);
        let veg = highpass_rows(dsm.view(), 0, 12, 0, 12, &GaussianKernel::new(2.0));
        assert!(veg.iter().all(|v| v.abs() < 1e-5));
    }
}
