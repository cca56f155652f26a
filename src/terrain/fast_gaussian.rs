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
//! range. The filter computes in `f32` on heights relative to the raster's reference
//! elevation ([`FastGaussian::reference_m`]), so rounding adds errors at the scale of
//! the relief, not of the altitude (`bench/f32_rounding.py`, one pass at σ = 50 px over
//! a seeded row with about a metre of relief: 0.0002 mm at 0 m, 0.16 mm at 300 m). On the benchmark DSMs (σ = 50 px) Hv differs from the exact path by well
//! under 1 mm and Fcover by under 0.2 points, which the benchmark and the tests (a site
//! at 1800 m among them) check.
//!
//! # Runtime
//! O(1) per pixel and axis (two complex poles each way, about 40 flops), independent
//! of σ, plus `W/P` for the block restarts; rows are filtered [`ROW_LANES`] at a time,
//! one per SIMD lane (two AVX2 registers of `f32`, so that two chains of each pole's
//! recursion hide each other's latency), and columns a chunk of [`CHUNK`] at a time, one
//! row of the chunk after the other (see [`super::chunked`]). The loops are compiled for
//! AVX2 and NEON too, chosen at run time; adds and multiplies are never fused, so every
//! CPU computes the same bits. Memory O(tile area).

use std::borrow::Cow;
use std::cell::RefCell;

use ndarray::{s, Array2, ArrayView2, Axis};
use rayon::prelude::*;

use super::chunked::{RowsByChunk, CHUNK};
use super::gaussian::reflect_index;
use super::window::{row_slice, DsmWindow};
use crate::timings::{time, Stage};

/// Rows filtered together in the horizontal pass, one per lane.
pub const ROW_LANES: usize = 16;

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

    /// The poles in the filter's arithmetic, `f32`.
    fn poles32(&self) -> [(f32, f32); 2] {
        self.poles.map(|(r, i)| (r as f32, i as f32))
    }

    /// The weights in the filter's arithmetic, `f32`.
    fn weights32(&self) -> [(f32, f32); 2] {
        self.weights.map(|(r, i)| (r as f32, i as f32))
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
    fn filter<const L: usize>(
        &self,
        inp: &[[f32; L]],
        in0: isize,
        out: &mut [[f32; L]],
        lo: usize,
        hi: usize,
        n: usize,
    ) {
        filter_lanes::<L>(self, inp, in0, out, (lo, hi), n);
    }
}

/// [`RecursiveGaussian::filter`], compiled for the best vector instructions the CPU has
/// (chosen once at run time). Only adds and multiplies, never fused, so every CPU
/// computes the same bits.
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn filter_lanes<const L: usize>(
    g: &RecursiveGaussian,
    inp: &[[f32; L]],
    in0: isize,
    out: &mut [[f32; L]],
    (lo, hi): (usize, usize),
    n: usize,
) {
    let w = g.warmup as isize;
    let (lo_i, hi_i) = (lo as isize, hi as isize);
    let (poles, weights) = (g.poles32(), g.weights32());
    for (a, e) in g.blocks(lo, hi, n) {
        let (o0, o1) = (a.max(lo_i), e.min(hi_i));
        // Forward: s ← x + z·s, y = Σ_p Re(A_p s_p); the state is kept as separate real
        // and imaginary lanes so that each lane operation is one vector instruction.
        let (mut sr, mut si) = ([[0.0f32; L]; 2], [[0.0f32; L]; 2]);
        let forward = |x: &[f32; L], sr: &mut [[f32; L]; 2], si: &mut [[f32; L]; 2]| {
            let mut y = [0.0f32; L];
            for p in 0..2 {
                let ((zr, zi), (ar, ai)) = (poles[p], weights[p]);
                for l in 0..L {
                    let (r, i) = (sr[p][l], si[p][l]);
                    let (nr, ni) = (x[l] + zr * r - zi * i, zr * i + zi * r);
                    sr[p][l] = nr;
                    si[p][l] = ni;
                    y[l] += ar * nr - ai * ni;
                }
            }
            y
        };
        // Warm-up: the state only (the outputs are not kept).
        for pos in a - w..o0 {
            advance::<L>(&inp[(pos - in0) as usize], poles, &mut sr, &mut si);
        }
        for pos in o0..o1 {
            out[(pos - lo_i) as usize] = forward(&inp[(pos - in0) as usize], &mut sr, &mut si);
        }
        // Backward: s ← z·(x + s), added to the forward half.
        let (mut sr, mut si) = ([[0.0f32; L]; 2], [[0.0f32; L]; 2]);
        let backward = |x: &[f32; L], sr: &mut [[f32; L]; 2], si: &mut [[f32; L]; 2]| {
            let mut y = [0.0f32; L];
            for p in 0..2 {
                let ((zr, zi), (ar, ai)) = (poles[p], weights[p]);
                for l in 0..L {
                    let (tr, ti) = (x[l] + sr[p][l], si[p][l]);
                    let (nr, ni) = (zr * tr - zi * ti, zr * ti + zi * tr);
                    sr[p][l] = nr;
                    si[p][l] = ni;
                    y[l] += ar * nr - ai * ni;
                }
            }
            y
        };
        for pos in (o1..e + w).rev() {
            retreat::<L>(&inp[(pos + 1 - in0) as usize], poles, &mut sr, &mut si);
        }
        for pos in (o0..o1).rev() {
            let y = backward(&inp[(pos + 1 - in0) as usize], &mut sr, &mut si);
            let o = &mut out[(pos - lo_i) as usize];
            for l in 0..L {
                o[l] += y[l];
            }
        }
    }
}

/// The forward state update alone, `s ← x + z·s` (no output).
#[inline(always)]
fn advance<const L: usize>(
    x: &[f32; L],
    poles: [(f32, f32); 2],
    sr: &mut [[f32; L]; 2],
    si: &mut [[f32; L]; 2],
) {
    for p in 0..2 {
        let (zr, zi) = poles[p];
        for l in 0..L {
            let (r, i) = (sr[p][l], si[p][l]);
            (sr[p][l], si[p][l]) = (x[l] + zr * r - zi * i, zr * i + zi * r);
        }
    }
}

/// The backward state update alone, `s ← z·(x + s)` (no output).
#[inline(always)]
fn retreat<const L: usize>(
    x: &[f32; L],
    poles: [(f32, f32); 2],
    sr: &mut [[f32; L]; 2],
    si: &mut [[f32; L]; 2],
) {
    for p in 0..2 {
        let (zr, zi) = poles[p];
        for l in 0..L {
            let (tr, ti) = (x[l] + sr[p][l], si[p][l]);
            (sr[p][l], si[p][l]) = (zr * tr - zi * ti, zr * ti + zi * tr);
        }
    }
}

/// Filters down the columns of a block of rows, `c` columns at once and one row at a
/// time, so that every read is along a row. `rows[k]` is the input at extended
/// position `in0 + k` (`None`: zeros); `out` gets rows `lo..hi`, `c` values each. The
/// same operations in the same order as [`filter_lanes`] on each column.
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn filter_columns(
    g: &RecursiveGaussian,
    rows: &[Option<&[f32]>],
    in0: isize,
    c: usize,
    out: &mut [f32],
    (lo, hi): (usize, usize),
    n: usize,
) {
    let w = g.warmup as isize;
    let (lo_i, hi_i) = (lo as isize, hi as isize);
    let zeros = vec![0.0f32; c];
    let row = |pos: isize| &rows[(pos - in0) as usize].unwrap_or(&zeros)[..c];
    let [(z0r, z0i), (z1r, z1i)] = g.poles32();
    let [(a0r, a0i), (a1r, a1i)] = g.weights32();
    // State: real and imaginary parts of both poles, `c` columns each, updated together
    // so that each row is read and written once per step.
    let mut st = vec![0.0f32; 4 * c];
    for (a, e) in g.blocks(lo, hi, n) {
        let (o0, o1) = (a.max(lo_i), e.min(hi_i));
        st.fill(0.0);
        let (r0, rest) = st.split_at_mut(c);
        let (i0, rest) = rest.split_at_mut(c);
        let (r1, i1) = rest.split_at_mut(c);
        // Forward: s ← x + z·s per pole; y = Σ_p Re(A_p s_p).
        for pos in a - w..o1 {
            let x = row(pos);
            if pos < o0 {
                for l in 0..c {
                    let (p, q) = (r0[l], i0[l]);
                    (r0[l], i0[l]) = (x[l] + z0r * p - z0i * q, z0r * q + z0i * p);
                    let (p, q) = (r1[l], i1[l]);
                    (r1[l], i1[l]) = (x[l] + z1r * p - z1i * q, z1r * q + z1i * p);
                }
                continue;
            }
            let y = &mut out[(pos - lo_i) as usize * c..][..c];
            for l in 0..c {
                let (p, q) = (r0[l], i0[l]);
                let (nr0, ni0) = (x[l] + z0r * p - z0i * q, z0r * q + z0i * p);
                let (p, q) = (r1[l], i1[l]);
                let (nr1, ni1) = (x[l] + z1r * p - z1i * q, z1r * q + z1i * p);
                (r0[l], i0[l], r1[l], i1[l]) = (nr0, ni0, nr1, ni1);
                let mut acc = 0.0;
                acc += a0r * nr0 - a0i * ni0;
                acc += a1r * nr1 - a1i * ni1;
                y[l] = acc;
            }
        }
        // Backward: s ← z·(x + s) per pole, added to the forward half.
        r0.fill(0.0);
        i0.fill(0.0);
        r1.fill(0.0);
        i1.fill(0.0);
        for pos in (o0..e + w).rev() {
            let x = row(pos + 1);
            if pos >= o1 {
                for l in 0..c {
                    let (p, q) = (x[l] + r0[l], i0[l]);
                    (r0[l], i0[l]) = (z0r * p - z0i * q, z0r * q + z0i * p);
                    let (p, q) = (x[l] + r1[l], i1[l]);
                    (r1[l], i1[l]) = (z1r * p - z1i * q, z1r * q + z1i * p);
                }
                continue;
            }
            let y = &mut out[(pos - lo_i) as usize * c..][..c];
            for l in 0..c {
                let (p, q) = (x[l] + r0[l], i0[l]);
                let (nr0, ni0) = (z0r * p - z0i * q, z0r * q + z0i * p);
                let (p, q) = (x[l] + r1[l], i1[l]);
                let (nr1, ni1) = (z1r * p - z1i * q, z1r * q + z1i * p);
                (r0[l], i0[l], r1[l], i1[l]) = (nr0, ni0, nr1, ni1);
                let mut acc = 0.0;
                acc += a0r * nr0 - a0i * ni0;
                acc += a1r * nr1 - a1i * ni1;
                y[l] += acc;
            }
        }
    }
}

/// The separable filter: one recursion per axis, each restarted with its own period
/// (the plan's default strip width across, its block of rows down), on heights relative
/// to a reference elevation.
#[derive(Debug, Clone, PartialEq)]
pub struct FastGaussian {
    /// Along rows: restarts every `x.period` columns.
    pub x: RecursiveGaussian,
    /// Down columns: restarts every `y.period` rows.
    pub y: RecursiveGaussian,
    /// Elevation subtracted before filtering, metres, a whole number: the filter's `f32`
    /// arithmetic then works on the relief, not on the altitude. The high-pass does not
    /// depend on it but for rounding; the strip pipeline sets it from the raster
    /// ([`super::reference::reference_elevation`]), the same whatever the tiling.
    pub reference_m: f64,
}

impl FastGaussian {
    /// The filter for `sigma_px`, restarted every `period_x` columns and `period_y` rows,
    /// with a reference elevation of 0.
    pub fn new(sigma_px: f64, period_x: usize, period_y: usize) -> Self {
        FastGaussian {
            x: RecursiveGaussian::new(sigma_px, period_x),
            y: RecursiveGaussian::new(sigma_px, period_y),
            reference_m: 0.0,
        }
    }

    /// The same filter and period on both axes.
    pub fn square(sigma_px: f64, period: usize) -> Self {
        FastGaussian::new(sigma_px, period, period)
    }

    /// The same filter with the reference elevation `metres` (rounded to whole metres,
    /// which `f32` holds exactly).
    pub fn with_reference(mut self, metres: f64) -> Self {
        self.reference_m = super::reference::whole_metres(metres);
        self
    }

    /// The reference elevation as the filter's arithmetic uses it.
    fn reference32(&self) -> f32 {
        self.reference_m as f32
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
/// Row `r` of `data` gets its filtered values (relative to the reference elevation,
/// nodata counted as 0) in row `r` of each chunk of `hv` (one [`RowsByChunk`] task's
/// rows, [`CHUNK`] columns each), and its filtered nodata indicator in `hn` with
/// `dirty[r]` set, or only `dirty[r]` cleared when the row has no nodata within reach
/// (the filter of zeros is exactly 0). Rows are filtered [`ROW_LANES`] at a time, each
/// lane on its own, and each restart block of the columns on its own (so that the lane
/// buffers hold one block's extent, not the strip's): any grouping of rows or columns
/// gives the same bits.
#[allow(clippy::too_many_arguments)]
pub fn horizontal(
    f: &FastGaussian,
    data: ArrayView2<f32>,
    col0: usize,
    width: usize,
    cols: (usize, usize),
    hv: &mut [&mut [f32]],
    hn: &mut [&mut [f32]],
    dirty_rows: &mut [bool],
) {
    let g = &f.x;
    let reference = f.reference32();
    let blocks: Vec<Block> = g
        .blocks(cols.0, cols.1, width)
        .into_iter()
        .map(|(a, e)| {
            Block::new(
                g,
                ((a as usize).max(cols.0), (e as usize).min(cols.1)),
                col0,
                width,
            )
        })
        .collect();
    let spare = vec![reference; data.ncols()];
    LANE_SCRATCH.with_borrow_mut(|(vals, nodata, out)| {
        for r0 in (0..data.nrows()).step_by(ROW_LANES) {
            let lanes = ROW_LANES.min(data.nrows() - r0);
            // The lanes' rows; lanes past the last row read a row of the reference
            // elevation (filtered, never kept).
            let rows: Vec<Cow<[f32]>> = (0..ROW_LANES)
                .map(|l| match (l < lanes).then(|| data.row(r0 + l)) {
                    Some(row) => row_slice(row),
                    None => Cow::Borrowed(&spare[..]),
                })
                .collect();
            let rows: [&[f32]; ROW_LANES] = std::array::from_fn(|l| &rows[l][..]);
            // Whether nodata lies within reach of each block's outputs, and of any.
            let in_block: Vec<[bool; ROW_LANES]> = blocks
                .iter()
                .map(|b| std::array::from_fn(|l| b.has_nan(rows[l])))
                .collect();
            let dirty: [bool; ROW_LANES] = std::array::from_fn(|l| in_block.iter().any(|b| b[l]));
            for (b, nan) in blocks.iter().zip(&in_block) {
                let (lo, hi) = b.out;
                vals.resize(b.idx.len(), [0.0; ROW_LANES]);
                nodata.resize(b.idx.len(), [0.0; ROW_LANES]);
                out.resize(hi - lo, [0.0; ROW_LANES]);
                // Values (relative to the reference, nodata as 0) and the nodata
                // indicator, one lane per row.
                gather(&rows, &b.idx, b.contiguous, reference, vals, nodata);
                g.filter::<ROW_LANES>(vals, b.ex0, out, lo, hi, width);
                let at = lo - cols.0;
                scatter(out, r0, lanes, at, |_| true, hv);
                if dirty[..lanes].iter().any(|&d| d) {
                    // A block without nodata in reach filters to exactly 0.
                    if nan[..lanes].iter().any(|&n| n) {
                        g.filter::<ROW_LANES>(nodata, b.ex0, out, lo, hi, width);
                    } else {
                        out.iter_mut().for_each(|o| *o = [0.0; ROW_LANES]);
                    }
                    scatter(out, r0, lanes, at, |l| dirty[l], hn);
                }
            }
            dirty_rows[r0..r0 + lanes].copy_from_slice(&dirty[..lanes]);
        }
    });
}

/// One restart block of a horizontal pass: its output columns and what its extent reads.
struct Block {
    /// Output columns (raster indices).
    out: (usize, usize),
    /// First extended (pre-reflection) position of its extent.
    ex0: isize,
    /// The data column each position of the extent reads, borders reflected.
    idx: Vec<usize>,
    /// The first of `idx` when they are consecutive (away from the raster's borders).
    contiguous: Option<usize>,
}

impl Block {
    /// The block with outputs `out` of a raster `width` wide, for data whose first
    /// column is raster column `col0`.
    fn new(g: &RecursiveGaussian, out: (usize, usize), col0: usize, width: usize) -> Self {
        let ex = g.extent(out.0, out.1, width);
        let idx: Vec<usize> = (ex.0..ex.1)
            .map(|x| reflect_index(x, width) - col0)
            .collect();
        let contiguous = idx
            .windows(2)
            .all(|w| w[1] == w[0] + 1)
            .then(|| idx.first().copied())
            .flatten();
        Block {
            out,
            ex0: ex.0,
            idx,
            contiguous,
        }
    }

    /// Whether `row` holds a NaN within the block's extent.
    fn has_nan(&self, row: &[f32]) -> bool {
        match self.contiguous {
            Some(i0) => has_nan(&row[i0..i0 + self.idx.len()]),
            None => self.idx.iter().any(|&i| row[i].is_nan()),
        }
    }
}

/// Lanes of pixels: `vals[k][l]` is `rows[l][col_idx[k]] − reference` (0 for nodata) and
/// `nodata[k][l]` its nodata indicator. When `col_idx` runs through consecutive columns
/// from `contiguous`, it is read in squares of [`ROW_LANES`] columns, whose lanes stay
/// in the first-level cache while each row fills its own.
fn gather(
    rows: &[&[f32]; ROW_LANES],
    col_idx: &[usize],
    contiguous: Option<usize>,
    reference: f32,
    vals: &mut [[f32; ROW_LANES]],
    nodata: &mut [[f32; ROW_LANES]],
) {
    let put = |d: f32, v: &mut f32, n: &mut f32| {
        let bad = d.is_nan();
        *v = if bad { 0.0 } else { d - reference };
        *n = if bad { 1.0 } else { 0.0 };
    };
    let Some(i0) = contiguous else {
        for ((v, n), &i) in vals.iter_mut().zip(nodata.iter_mut()).zip(col_idx) {
            for l in 0..ROW_LANES {
                put(rows[l][i], &mut v[l], &mut n[l]);
            }
        }
        return;
    };
    let len = col_idx.len();
    let squares = vals
        .chunks_mut(ROW_LANES)
        .zip(nodata.chunks_mut(ROW_LANES))
        .enumerate();
    for (k, (v, n)) in squares {
        let at = i0 + k * ROW_LANES;
        let m = v.len().min(len - k * ROW_LANES);
        for l in 0..ROW_LANES {
            let src = &rows[l][at..at + m];
            for ((&d, v), n) in src.iter().zip(v.iter_mut()).zip(n.iter_mut()) {
                put(d, &mut v[l], &mut n[l]);
            }
        }
    }
}

/// Writes lanes `0..lanes` of `out` (one per row, from row `r0`; `out[0]` is output
/// column `at`) into the chunks' rows, the lanes `keep` accepts.
fn scatter(
    out: &[[f32; ROW_LANES]],
    r0: usize,
    lanes: usize,
    at: usize,
    keep: impl Fn(usize) -> bool,
    chunks: &mut [&mut [f32]],
) {
    let mut x = at;
    while x < at + out.len() {
        let (k, c) = (x / CHUNK, x % CHUNK);
        let n = (CHUNK - c).min(at + out.len() - x);
        let part = &out[x - at..x - at + n];
        for l in (0..lanes).filter(|&l| keep(l)) {
            let dst = &mut chunks[k][(r0 + l) * CHUNK + c..][..n];
            dst.iter_mut().zip(part).for_each(|(d, o)| *d = o[l]);
        }
        x += n;
    }
}

thread_local! {
    /// The horizontal pass's lane buffers, kept per thread between calls.
    static LANE_SCRATCH: RefCell<LaneBuffers> = RefCell::default();
    /// The vertical pass's chunk buffers, kept per thread between calls.
    static CHUNK_SCRATCH: RefCell<(Vec<f32>, Vec<f32>)> = RefCell::default();
}

/// Values, nodata indicators and outputs of the horizontal pass, one lane per row.
type LaneBuffers = (
    Vec<[f32; ROW_LANES]>,
    Vec<[f32; ROW_LANES]>,
    Vec<[f32; ROW_LANES]>,
);

/// The filter's response to a line of ones at outputs `lo..hi` of an axis `n` long.
pub fn ones_response(g: &RecursiveGaussian, lo: usize, hi: usize, n: usize) -> Vec<f32> {
    let (e0, e1) = g.extent(lo, hi, n);
    let ones = vec![[1.0f32; 1]; (e1 - e0) as usize];
    let mut out = vec![[0.0f32; 1]; hi - lo];
    g.filter::<1>(&ones, e0, &mut out, lo, hi, n);
    out.into_iter().map(|[v]| v).collect()
}

/// The vertical pass over the horizontal results (`h`, rows from raster row `row0`,
/// holding [`RecursiveGaussian::span`] of `rows` in a raster `height` tall), then
/// `veg = DSM − V / (O − N)` for output rows `rows` (`DSM` and `V` relative to the
/// reference elevation).
///
/// `dsm` holds the DSM at the output block, `ox` the horizontal [`ones_response`] of its
/// columns. `O = ox · oy` is the filter of a raster of ones, so `O − N` is the filter of
/// the validity mask; where no nodata is within reach `N` is exactly 0 and the mask
/// needs no filtering. Chunks of columns run in parallel. The result takes `out`'s
/// memory (a block done with, or an empty vector).
#[allow(clippy::too_many_arguments)]
pub fn vertical(
    f: &FastGaussian,
    rows: (usize, usize),
    height: usize,
    row0: usize,
    h: &RowsByChunk,
    dsm: ArrayView2<f32>,
    ox: &[f32],
    out: Vec<f32>,
) -> Array2<f32> {
    let g = &f.y;
    let reference = f.reference32();
    let (th, tw) = dsm.dim();
    let ey = g.extent(rows.0, rows.1, height);
    let idx: Vec<usize> = (ey.0..ey.1)
        .map(|y| reflect_index(y, height) - row0)
        .collect();
    let oy = ones_response(g, rows.0, rows.1, height);
    let dirty = idx.iter().any(|&i| h.dirty[i]);
    let zeros = [0.0f32; CHUNK];
    let mut veg = Array2::from_shape_vec((th, tw), super::pages::refilled(out, th * tw, f32::NAN))
        .expect("th × tw values");
    veg.axis_chunks_iter_mut(Axis(1), CHUNK)
        .into_par_iter()
        .enumerate()
        .for_each(|(k, mut veg)| {
            time(Stage::BlurColumns, || {
                CHUNK_SCRATCH.with_borrow_mut(|(v, n)| {
                    let (x0, c) = (k * CHUNK, veg.ncols());
                    let values: Vec<_> = idx.iter().map(|&i| Some(h.value_row(k, i))).collect();
                    v.resize(th * c, 0.0);
                    filter_columns(g, &values, ey.0, c, v, rows, height);
                    if dirty {
                        let nodata: Vec<_> = idx.iter().map(|&i| h.nodata_row(k, i)).collect();
                        n.resize(th * c, 0.0);
                        filter_columns(g, &nodata, ey.0, c, n, rows, height);
                    }
                    // veg = DSM − V / (O − N), O = ox · oy, all relative to the reference.
                    let ox = &ox[x0..x0 + c];
                    for (j, mut out) in veg.rows_mut().into_iter().enumerate() {
                        let out = out.as_slice_mut().expect("a chunk's rows are contiguous");
                        let v = &v[j * c..(j + 1) * c];
                        let d = row_slice(dsm.row(j).slice_move(s![x0..x0 + c]));
                        let oy = oy[j];
                        let n = if dirty {
                            &n[j * c..(j + 1) * c]
                        } else {
                            &zeros[..c]
                        };
                        combine(out, &d, v, ox, n, oy, reference);
                    }
                })
            })
        });
    veg
}

/// `out = (d − reference) − v / (ox · oy − n)`, NaN where `d` is: one row of a chunk
/// of [`vertical`]'s output (all slices as long as `out`).
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn combine(out: &mut [f32], d: &[f32], v: &[f32], ox: &[f32], n: &[f32], oy: f32, reference: f32) {
    let c = out.len();
    let (d, v, ox, n) = (&d[..c], &v[..c], &ox[..c], &n[..c]);
    for i in 0..c {
        let blur = v[i] / (ox[i] * oy - n[i]);
        out[i] = if d[i].is_nan() {
            f32::NAN
        } else {
            (d[i] - reference) - blur
        };
    }
}

/// Whether `row` holds a NaN (a fold rather than `any`, so that it vectorises).
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn has_nan(row: &[f32]) -> bool {
    row.iter().fold(false, |a, d| a | d.is_nan())
}

/// Rows per task of the horizontal pass in [`highpass_tile`].
const ROWS_PER_TASK: usize = 64;

/// High-passes the output block `rows × cols` (raster indices) of `win`, which must hold
/// [`RecursiveGaussian::span`] of both, at `f`'s reference elevation. Returns `veg`, NaN
/// where the DSM is nodata. The strip pipeline computes every pixel by the same
/// operations.
pub fn highpass_tile(
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    f: &FastGaussian,
) -> Array2<f32> {
    let sy = f.y.span(rows.0, rows.1, win.height);
    let data = win.data.slice(s![sy.0 - win.row0..sy.1 - win.row0, ..]);
    let mut h = RowsByChunk::default();
    h.reset(data.nrows(), cols.1 - cols.0);
    let bounds: Vec<usize> = (ROWS_PER_TASK..data.nrows())
        .step_by(ROWS_PER_TASK)
        .chain([data.nrows()])
        .collect();
    h.append(&bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(t, (mut hv, mut hn, dirty))| {
            let r0 = t * ROWS_PER_TASK;
            let part = data.slice(s![r0..r0 + dirty.len(), ..]);
            horizontal(f, part, win.col0, win.width, cols, &mut hv, &mut hn, dirty);
        });
    let ox = ones_response(&f.x, cols.0, cols.1, win.width);
    let dsm = win.data.slice(s![
        rows.0 - win.row0..rows.1 - win.row0,
        cols.0 - win.col0..cols.1 - win.col0
    ]);
    vertical(f, rows, win.height, sy.0, &h, dsm, &ox, Vec::new())
}

#[cfg(test)]
#[path = "fast_gaussian_tests.rs"]
mod tests;
