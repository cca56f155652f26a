//! An O(1)-per-pixel Gaussian for the high-pass: Deriche's recursive filter.
//!
//! Deriche (1993, "Recursively implementing the Gaussian and its derivatives", INRIA
//! RR-1893) fits the Gaussian by a sum of two damped cosines,
//! `h(t) = Σ_p Re(A_p z_p^t)` for `t ≥ 0`, `z_p = exp((−b_p + iω_p)/σ)`, with
//! `A_0 = 1.680 − 3.735i, b_0 = 1.783, ω_0 = 0.6318` and
//! `A_1 = −0.6803 + 0.2598i, b_1 = 1.723, ω_1 = 1.997`. Such a kernel is computed by
//! first-order complex recursions, `s[n] = x[n] + z·s[n−1]` forward (the causal half,
//! `t ≥ 0`) and `w[n] = z·(x[n+1] + w[n+1])` backward (`t ≥ 1`), a fixed number of
//! operations per pixel whatever σ (Getreuer 2013, "A survey of Gaussian convolution
//! algorithms", IPOL, compares it with box cascades and finds it far more accurate).
//! The normalized convolution divides the filtered masked values `V` by the filtered
//! validity mask, as the exact path does; the filters' gain cancels in the division.
//! The mask's filter is computed as `O − N`: `O = ox(x)·oy(y)` is the filter of a raster
//! of ones (two 1-D responses), `N` the filter of the nodata indicator. The filter of
//! zeros is exactly zero, so wherever no nodata is within reach `N` is not computed at
//! all: on a DSM without gaps only the values are filtered. Borders are reflected as
//! scipy's `reflect` mode: the recursions run over the reflected extension of the raster.
//!
//! # Tile independence
//! The recursions restart from a zero state in fixed blocks of `P` pixels per axis (the
//! plan's periods across and down, never the tile's or strip's): for the block `a..e` the
//! forward one starts at `a − W`,
//! the backward one at `e + W`, `W = ⌊4σ + 0.5⌋` (the exact kernel's radius). Each
//! output is then computed by the same operations in the same order whatever tile asked
//! for it, so any tiling gives bit-identical results; a tile whose edges are not
//! multiples of `P` only costs a wider halo. A zero start truncates the kernel at `W`
//! pixels or more, as the exact path truncates it at its radius.
//!
//! # Error bound
//! Against the exact Gaussian `g` truncated at 4σ, the filter's 2-D kernel `a` differs
//! by `δ = ‖a − g‖₁` ([`RecursiveGaussian::kernel_l1_error`], which counts the longest
//! tail a block start leaves: about 1.0 × 10⁻³ for σ from 8 to 100 px). Both kernels sum
//! to one, so where the window is fully valid the blurred DSM, and hence the vegetation
//! height, differs by at most `δ/2 · (max − min of the DSM in the window)`; where a share
//! `G` of the exact kernel's weight falls on valid pixels, by at most `δ/G` times that
//! range. On the benchmark DSM (σ = 50 px) Hv differs from the exact path by well under
//! 1 mm and Fcover by under 0.2 points, which the benchmark and the tests check.
//!
//! # Runtime
//! O(1) per pixel and axis (two complex poles each way, about 40 flops), independent
//! of σ, plus `W/P` for the block restarts; rows are filtered [`ROW_LANES`] at a time
//! and columns 16 at a time, one per SIMD lane. Memory O(tile area).

use std::borrow::Cow;

use ndarray::{s, Array2, ArrayView2};
use rayon::prelude::*;

use super::gaussian::reflect_index;
use super::window::DsmWindow;

/// Rows filtered together in the horizontal pass, one per lane.
pub const ROW_LANES: usize = 8;

/// Columns filtered together in the vertical pass, one per lane.
const LANES: usize = 16;

/// Deriche's coefficients: `(Re A, Im A, b, ω)` of each pole pair.
const DERICHE: [(f64, f64, f64, f64); 2] = [
    (1.680, -3.735, 1.783, 0.6318),
    (-0.6803, 0.2598, 1.723, 1.997),
];

/// Deriche's recursive Gaussian for one σ.
#[derive(Debug, Clone, PartialEq)]
pub struct RecursiveGaussian {
    /// σ, pixels.
    pub sigma_px: f64,
    /// Warm-up of each recursion, pixels: the exact kernel's radius `⌊4σ + 0.5⌋`.
    pub warmup: usize,
    /// Restart period of the recursions, pixels.
    pub period: usize,
    /// Poles `z_p` as `(re, im)`.
    poles: [(f64, f64); 2],
    /// Weights `A_p` as `(re, im)`.
    weights: [(f64, f64); 2],
}

impl RecursiveGaussian {
    /// The filter for `sigma_px`, restarted every `period` pixels.
    pub fn new(sigma_px: f64, period: usize) -> Self {
        let pole = |b: f64, w: f64| {
            let m = (-b / sigma_px).exp();
            (m * (w / sigma_px).cos(), m * (w / sigma_px).sin())
        };
        RecursiveGaussian {
            sigma_px,
            warmup: (4.0 * sigma_px + 0.5) as usize,
            period: period.max(1),
            poles: DERICHE.map(|(_, _, b, w)| pole(b, w)),
            weights: DERICHE.map(|(ar, ai, _, _)| (ar, ai)),
        }
    }

    /// `h(t)` for `t = 0..len`, unnormalised.
    pub fn half_kernel(&self, len: usize) -> Vec<f64> {
        (0..len)
            .map(|t| {
                let u = t as f64 / self.sigma_px;
                DERICHE
                    .iter()
                    .map(|&(ar, ai, b, w)| {
                        (ar * (w * u).cos() - ai * (w * u).sin()) * (-b * u).exp()
                    })
                    .sum()
            })
            .collect()
    }

    /// A bound on `‖a − g‖₁` between this filter's 2-D kernel and the exact truncated
    /// Gaussian: `2 (‖a₁ − g₁‖₁ + τ)` with the 1-D kernels truncated at `W` and `τ` the
    /// share of `|h|` beyond `W` that a block start may add.
    pub fn kernel_l1_error(&self) -> f64 {
        let w = self.warmup;
        let h = self.half_kernel(w + self.period + 2 * w + 1);
        let sym = |n: usize| -> Vec<f64> {
            let mut k: Vec<f64> = h[1..=n].iter().rev().chain(&h[..=n]).copied().collect();
            let s: f64 = k.iter().sum();
            k.iter_mut().for_each(|v| *v /= s);
            k
        };
        let a = sym(w);
        let g = super::gaussian::GaussianKernel::new(self.sigma_px).weights;
        let total: f64 = h[0] + 2.0 * h[1..].iter().sum::<f64>();
        let tail: f64 = 2.0 * h[w + 1..].iter().map(|v| v.abs()).sum::<f64>() / total;
        let l1: f64 = a.iter().zip(&g).map(|(p, q)| (p - q).abs()).sum();
        2.0 * (l1 + tail)
    }

    /// Restart blocks `(a, e)` covering outputs `lo..hi` of an axis `n` long.
    pub(crate) fn blocks(&self, lo: usize, hi: usize, n: usize) -> Vec<(isize, isize)> {
        let p = self.period;
        let first = lo / p * p;
        (first..hi)
            .step_by(p)
            .map(|a| (a as isize, (a + p).min(n) as isize))
            .collect()
    }

    /// Extended (pre-reflection) positions `(lo, hi)` the blocks of `lo..hi` read.
    pub(crate) fn extent(&self, lo: usize, hi: usize, n: usize) -> (isize, isize) {
        let b = self.blocks(lo, hi, n);
        let w = self.warmup as isize;
        (b[0].0 - w, b[b.len() - 1].1 + w + 1)
    }

    /// The raster indices `(lo, hi)` (exclusive) whose values outputs `out_lo..out_hi`
    /// of an axis `n` long depend on, borders reflected.
    pub fn span(&self, out_lo: usize, out_hi: usize, n: usize) -> (usize, usize) {
        let (a, b) = self.extent(out_lo, out_hi, n);
        let (mut lo, mut hi) = (usize::MAX, 0);
        for i in a..b {
            let m = reflect_index(i, n);
            lo = lo.min(m);
            hi = hi.max(m + 1);
        }
        (lo, hi)
    }

    /// Filters `inp` (extended positions from `in0`, `L` lanes each) into `out`
    /// (positions `lo..hi`), block by block.
    #[allow(clippy::too_many_arguments)]
    fn filter<const L: usize>(
        &self,
        inp: &[[f64; L]],
        in0: isize,
        out: &mut [[f64; L]],
        lo: usize,
        hi: usize,
        n: usize,
    ) {
        let w = self.warmup as isize;
        let (lo_i, hi_i) = (lo as isize, hi as isize);
        for (a, e) in self.blocks(lo, hi, n) {
            let (o0, o1) = (a.max(lo_i), e.min(hi_i));
            let mut s = [[(0.0f64, 0.0f64); L]; 2];
            for pos in a - w..e {
                let x = &inp[(pos - in0) as usize];
                let y = self.step(&mut s, x);
                if pos >= o0 && pos < o1 {
                    out[(pos - lo_i) as usize] = y;
                }
            }
            let mut s = [[(0.0f64, 0.0f64); L]; 2];
            for pos in (a..e + w).rev() {
                let x = &inp[(pos + 1 - in0) as usize];
                let y = self.step_back(&mut s, x);
                if pos >= o0 && pos < o1 {
                    let o = &mut out[(pos - lo_i) as usize];
                    for l in 0..L {
                        o[l] += y[l];
                    }
                }
            }
        }
    }

    /// Forward step: `s ← x + z·s`; returns `Σ_p Re(A_p s_p)`.
    #[inline(always)]
    fn step<const L: usize>(&self, s: &mut [[(f64, f64); L]; 2], x: &[f64; L]) -> [f64; L] {
        let mut y = [0.0; L];
        for (sp, (&(zr, zi), &(ar, ai))) in s.iter_mut().zip(self.poles.iter().zip(&self.weights)) {
            for l in 0..L {
                let (sr, si) = sp[l];
                let (nr, ni) = (x[l] + zr * sr - zi * si, zr * si + zi * sr);
                sp[l] = (nr, ni);
                y[l] += ar * nr - ai * ni;
            }
        }
        y
    }

    /// Backward step: `s ← z·(x + s)`; returns `Σ_p Re(A_p s_p)`.
    #[inline(always)]
    fn step_back<const L: usize>(&self, s: &mut [[(f64, f64); L]; 2], x: &[f64; L]) -> [f64; L] {
        let mut y = [0.0; L];
        for (sp, (&(zr, zi), &(ar, ai))) in s.iter_mut().zip(self.poles.iter().zip(&self.weights)) {
            for l in 0..L {
                let (sr, si) = sp[l];
                let (tr, ti) = (x[l] + sr, si);
                let (nr, ni) = (zr * tr - zi * ti, zr * ti + zi * tr);
                sp[l] = (nr, ni);
                y[l] += ar * nr - ai * ni;
            }
        }
        y
    }
}

/// The separable filter: one recursion per axis, each restarted with its own period
/// (the plan's default strip width across, its block of rows down).
#[derive(Debug, Clone, PartialEq)]
pub struct FastGaussian {
    /// Along rows: restarts every `x.period` columns.
    pub x: RecursiveGaussian,
    /// Down columns: restarts every `y.period` rows.
    pub y: RecursiveGaussian,
}

impl FastGaussian {
    /// The filter for `sigma_px`, restarted every `period_x` columns and `period_y` rows.
    pub fn new(sigma_px: f64, period_x: usize, period_y: usize) -> Self {
        FastGaussian {
            x: RecursiveGaussian::new(sigma_px, period_x),
            y: RecursiveGaussian::new(sigma_px, period_y),
        }
    }

    /// The same filter and period on both axes.
    pub fn square(sigma_px: f64, period: usize) -> Self {
        FastGaussian::new(sigma_px, period, period)
    }

    /// A bound on `‖a − g‖₁` between the 2-D kernel and the exact truncated Gaussian:
    /// the mean of the two axes' [`RecursiveGaussian::kernel_l1_error`], each of which
    /// counts both axes at its own period.
    pub fn kernel_l1_error(&self) -> f64 {
        0.5 * (self.x.kernel_l1_error() + self.y.kernel_l1_error())
    }
}

/// Horizontal pass over the rows of `data`, whose first column is raster column `col0`
/// and which holds [`RecursiveGaussian::span`] of `cols` (raster `width` wide).
///
/// Row `r` of `data` gets its filtered values (nodata counted as 0) in
/// `hv[r·w..(r+1)·w]`, `w = cols.1 − cols.0`, and `hn[r]` the filtered nodata indicator,
/// or `None` when the row has no nodata within reach (the filter of zeros is exactly 0).
/// Rows are filtered [`ROW_LANES`] at a time, each lane on its own: any grouping of
/// rows gives the same bits.
pub fn horizontal(
    g: &RecursiveGaussian,
    data: ArrayView2<f32>,
    col0: usize,
    width: usize,
    cols: (usize, usize),
    hv: &mut [f64],
    hn: &mut [Option<Box<[f64]>>],
) {
    let tw = cols.1 - cols.0;
    let ex = g.extent(cols.0, cols.1, width);
    let col_idx: Vec<usize> = (ex.0..ex.1)
        .map(|x| reflect_index(x, width) - col0)
        .collect();
    let mut vals = vec![[0.0f64; ROW_LANES]; col_idx.len()];
    let mut nodata = Vec::new();
    let mut out = vec![[0.0f64; ROW_LANES]; tw];
    let row_of = |r: usize| {
        let row = data.row(r);
        row.to_slice()
            .map_or_else(|| Cow::Owned(row.to_vec()), Cow::Borrowed)
    };
    for r0 in (0..data.nrows()).step_by(ROW_LANES) {
        let lanes = ROW_LANES.min(data.nrows() - r0);
        let mut dirty = [false; ROW_LANES];
        for l in 0..ROW_LANES {
            if l >= lanes {
                vals.iter_mut().for_each(|v| v[l] = 0.0);
                continue;
            }
            let row = row_of(r0 + l);
            for (v, &i) in vals.iter_mut().zip(&col_idx) {
                let d = row[i];
                let bad = d.is_nan();
                v[l] = if bad { 0.0 } else { d as f64 };
                dirty[l] |= bad;
            }
        }
        g.filter::<ROW_LANES>(&vals, ex.0, &mut out, cols.0, cols.1, width);
        for l in 0..lanes {
            let dst = &mut hv[(r0 + l) * tw..(r0 + l + 1) * tw];
            dst.iter_mut().zip(&out).for_each(|(d, o)| *d = o[l]);
        }
        if dirty.iter().any(|&d| d) {
            // The nodata indicator, gathered only for rows that have nodata in reach.
            nodata.clear();
            nodata.resize(col_idx.len(), [0.0f64; ROW_LANES]);
            for l in (0..lanes).filter(|&l| dirty[l]) {
                let row = row_of(r0 + l);
                for (n, &i) in nodata.iter_mut().zip(&col_idx) {
                    n[l] = if row[i].is_nan() { 1.0 } else { 0.0 };
                }
            }
            g.filter::<ROW_LANES>(&nodata, ex.0, &mut out, cols.0, cols.1, width);
        }
        for l in 0..lanes {
            hn[r0 + l] = dirty[l].then(|| out.iter().map(|o| o[l]).collect());
        }
    }
}

/// The filter's response to a line of ones at outputs `lo..hi` of an axis `n` long.
pub fn ones_response(g: &RecursiveGaussian, lo: usize, hi: usize, n: usize) -> Vec<f64> {
    let (e0, e1) = g.extent(lo, hi, n);
    let ones = vec![[1.0f64; 1]; (e1 - e0) as usize];
    let mut out = vec![[0.0f64; 1]; hi - lo];
    g.filter::<1>(&ones, e0, &mut out, lo, hi, n);
    out.into_iter().map(|[v]| v).collect()
}

/// The vertical pass over the horizontal results (`hv`, `hn` of [`horizontal`], rows
/// from raster row `row0`, `tw` columns, holding [`RecursiveGaussian::span`] of `rows`
/// in a raster `height` tall), then `veg = DSM − V / (O − N)` for output rows `rows`.
///
/// `dsm` holds the DSM at the output block, `ox` the horizontal [`ones_response`] of its
/// columns. `O = ox · oy` is the filter of a raster of ones, so `O − N` is the filter of
/// the validity mask; where no nodata is within reach `N` is exactly 0 and the mask
/// needs no filtering. Column groups run in parallel.
#[allow(clippy::too_many_arguments)]
pub fn vertical(
    g: &RecursiveGaussian,
    rows: (usize, usize),
    height: usize,
    row0: usize,
    hv: &[f64],
    hn: &[Option<Box<[f64]>>],
    dsm: ArrayView2<f32>,
    ox: &[f64],
) -> Array2<f32> {
    let (th, tw) = dsm.dim();
    let ey = g.extent(rows.0, rows.1, height);
    let idx: Vec<usize> = (ey.0..ey.1)
        .map(|y| reflect_index(y, height) - row0)
        .collect();
    let oy = ones_response(g, rows.0, rows.1, height);
    let dirty = idx.iter().any(|&i| hn[i].is_some());
    let groups: Vec<Vec<f64>> = (0..tw.div_ceil(LANES))
        .into_par_iter()
        .map(|gi| {
            let (x0, lanes) = (gi * LANES, LANES.min(tw - gi * LANES));
            let mut v = vec![[0.0f64; LANES]; th];
            let buf = gather(&idx, x0, lanes, |i| Some(&hv[i * tw..(i + 1) * tw]));
            g.filter::<LANES>(&buf, ey.0, &mut v, rows.0, rows.1, height);
            let mut n = vec![[0.0f64; LANES]; if dirty { th } else { 0 }];
            if dirty {
                let buf = gather(&idx, x0, lanes, |i| hn[i].as_deref());
                g.filter::<LANES>(&buf, ey.0, &mut n, rows.0, rows.1, height);
            }
            // The blur V / (O − N), column group by column group.
            let mut out = vec![0.0f64; th * lanes];
            let ox = &ox[x0..x0 + lanes];
            for (j, o) in out.chunks_exact_mut(lanes).enumerate() {
                let zeros = [0.0; LANES];
                let n_row = n.get(j).unwrap_or(&zeros);
                let (v_row, oy) = (&v[j], oy[j]);
                for i in 0..lanes {
                    o[i] = v_row[i] / (ox[i] * oy - n_row[i]);
                }
            }
            out
        })
        .collect();
    // veg = DSM − blur, row by row (the DSM is read along its rows).
    let mut veg = vec![f32::NAN; th * tw];
    veg.par_chunks_mut(tw.max(1))
        .enumerate()
        .for_each(|(j, row)| {
            let d_row = dsm.row(j);
            for (gi, blur) in groups.iter().enumerate() {
                let (x0, lanes) = (gi * LANES, LANES.min(tw - gi * LANES));
                let blur = &blur[j * lanes..(j + 1) * lanes];
                for (i, (o, b)) in row[x0..x0 + lanes].iter_mut().zip(blur).enumerate() {
                    let d = d_row[x0 + i];
                    *o = if d.is_nan() {
                        f32::NAN
                    } else {
                        (d as f64 - b) as f32
                    };
                }
            }
        });
    Array2::from_shape_vec((th, tw), veg).expect("th × tw values")
}

/// Columns `x0..x0 + lanes` of the rows `idx` (`None`: zeros), one lane per column.
fn gather<'a>(
    idx: &[usize],
    x0: usize,
    lanes: usize,
    row: impl Fn(usize) -> Option<&'a [f64]>,
) -> Vec<[f64; LANES]> {
    idx.iter()
        .map(|&i| {
            let mut l = [0.0; LANES];
            match row(i) {
                Some(r) if lanes == LANES => {
                    l = r[x0..x0 + LANES].try_into().expect("LANES values");
                }
                Some(r) => l[..lanes].copy_from_slice(&r[x0..x0 + lanes]),
                None => {}
            }
            l
        })
        .collect()
}

/// Rows per task of the horizontal pass in [`highpass_tile`].
const ROWS_PER_TASK: usize = 64;

/// High-passes the output block `rows × cols` (raster indices) of `win`, which must hold
/// [`RecursiveGaussian::span`] of both. Returns `veg`, NaN where the DSM is nodata.
/// The strip pipeline computes every pixel by the same operations.
pub fn highpass_tile(
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    f: &FastGaussian,
) -> Array2<f32> {
    let sy = f.y.span(rows.0, rows.1, win.height);
    let data = win.data.slice(s![sy.0 - win.row0..sy.1 - win.row0, ..]);
    let tw = cols.1 - cols.0;
    let mut hv = vec![0.0f64; data.nrows() * tw];
    let mut hn: Vec<Option<Box<[f64]>>> = vec![None; data.nrows()];
    hv.par_chunks_mut(ROWS_PER_TASK * tw)
        .zip(hn.par_chunks_mut(ROWS_PER_TASK))
        .enumerate()
        .for_each(|(t, (hv, hn))| {
            let r0 = t * ROWS_PER_TASK;
            let part = data.slice(s![r0..r0 + hn.len(), ..]);
            horizontal(&f.x, part, win.col0, win.width, cols, hv, hn);
        });
    let ox = ones_response(&f.x, cols.0, cols.1, win.width);
    let dsm = win.data.slice(s![
        rows.0 - win.row0..rows.1 - win.row0,
        cols.0 - win.col0..cols.1 - win.col0
    ]);
    vertical(&f.y, rows, win.height, sy.0, &hv, &hn, dsm, &ox)
}

#[cfg(test)]
#[path = "fast_gaussian_tests.rs"]
mod tests;
