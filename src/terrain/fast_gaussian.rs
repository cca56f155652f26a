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
//! The normalized convolution filters the masked values and the validity mask with the
//! same recursions and divides, as the exact path does; the filters' gain cancels in the
//! division. Borders are reflected as scipy's `reflect` mode: the recursions run over
//! the reflected extension of the raster.
//!
//! # Tile independence
//! The recursions restart from a zero state in fixed blocks of `P` pixels (the plan's
//! period, never the tile's): for the block `a..e` the forward one starts at `a − W`,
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
//! of σ, plus `2W/P` for the block restarts; memory O(tile area).

use ndarray::Array2;

use super::gaussian::reflect_index;
use super::window::DsmWindow;

thread_local! {
    /// Per-thread buffers for the horizontal pass's output (values, mask).
    static H_BUFFERS: std::cell::RefCell<(Vec<f64>, Vec<f64>)> = Default::default();
}

/// Columns filtered together in the vertical pass.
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
    fn blocks(&self, lo: usize, hi: usize, n: usize) -> Vec<(isize, isize)> {
        let p = self.period;
        let first = lo / p * p;
        (first..hi)
            .step_by(p)
            .map(|a| (a as isize, (a + p).min(n) as isize))
            .collect()
    }

    /// Extended (pre-reflection) positions `(lo, hi)` the blocks of `lo..hi` read.
    fn extent(&self, lo: usize, hi: usize, n: usize) -> (isize, isize) {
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

/// High-passes the output block `rows × cols` (raster indices) of `win`, which must hold
/// [`RecursiveGaussian::span`] of both. Returns `veg`, NaN where the DSM is nodata.
pub fn highpass_tile(
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    g: &RecursiveGaussian,
) -> Array2<f32> {
    let (ey, ex) = (
        g.extent(rows.0, rows.1, win.height),
        g.extent(cols.0, cols.1, win.width),
    );
    let tw = cols.1 - cols.0;
    let col_idx: Vec<usize> = (ex.0..ex.1)
        .map(|x| reflect_index(x, win.width) - win.col0)
        .collect();
    let n_ext = (ey.1 - ey.0) as usize;
    // The horizontal pass's output is the largest buffer: kept per thread so that each
    // tile does not fault in fresh pages.
    H_BUFFERS.with(|cell| {
        let (hv, hm) = &mut *cell.borrow_mut();
        hv.resize(n_ext * tw, 0.0);
        hm.resize(n_ext * tw, 0.0);
        let mut buf = Vec::with_capacity(col_idx.len());
        let mut out = vec![[0.0f64; 2]; tw];
        // Horizontal pass, one extended row at a time: (value·mask, mask) lanes.
        for (j, y) in (ey.0..ey.1).enumerate() {
            let row = win.data.row(reflect_index(y, win.height) - win.row0);
            buf.clear();
            buf.extend(col_idx.iter().map(|&i| {
                let v = row[i];
                if v.is_nan() {
                    [0.0, 0.0]
                } else {
                    [v as f64, 1.0]
                }
            }));
            g.filter::<2>(&buf, ex.0, &mut out, cols.0, cols.1, win.width);
            for (x, p) in out.iter().enumerate() {
                hv[j * tw + x] = p[0];
                hm[j * tw + x] = p[1];
            }
        }
        vertical_and_divide(
            win,
            rows,
            cols,
            g,
            ey.0,
            &hv[..n_ext * tw],
            &hm[..n_ext * tw],
        )
    })
}

/// The vertical pass over `LANES` columns at a time, then `veg = DSM − V/M`.
fn vertical_and_divide(
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    g: &RecursiveGaussian,
    y_ext0: isize,
    hv: &[f64],
    hm: &[f64],
) -> Array2<f32> {
    let (th, tw) = (rows.1 - rows.0, cols.1 - cols.0);
    let mut veg = Array2::<f32>::from_elem((th, tw), f32::NAN);
    let mut buf = Vec::new();
    let mut vals = vec![[0.0f64; LANES]; th];
    let mut masks = vec![[0.0f64; LANES]; th];
    for x0 in (0..tw).step_by(LANES) {
        let lanes = LANES.min(tw - x0);
        for (h, out) in [(hv, &mut vals), (hm, &mut masks)] {
            gather_columns(h, tw, x0, lanes, &mut buf);
            g.filter::<LANES>(&buf, y_ext0, out, rows.0, rows.1, win.height);
        }
        for (j, (m, v)) in masks.iter().zip(&vals).enumerate() {
            let y = rows.0 + j - win.row0;
            for i in 0..lanes {
                let d = win.data[[y, cols.0 + x0 + i - win.col0]];
                if !d.is_nan() {
                    veg[[j, x0 + i]] = (d as f64 - v[i] / m[i]) as f32;
                }
            }
        }
    }
    veg
}

/// Copies columns `x0..x0 + lanes` of `h` (rows of `tw` values) into `buf`, zero-padded.
fn gather_columns(h: &[f64], tw: usize, x0: usize, lanes: usize, buf: &mut Vec<[f64; LANES]>) {
    buf.clear();
    buf.extend(h.chunks_exact(tw).map(|row| {
        let mut l = [0.0; LANES];
        for (o, v) in l.iter_mut().zip(&row[x0..x0 + lanes]) {
            *o = *v;
        }
        l
    }));
}

#[cfg(test)]
#[path = "fast_gaussian_tests.rs"]
mod tests;
