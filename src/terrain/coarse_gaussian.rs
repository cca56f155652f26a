//! The high-pass's Gaussian for large σ, computed on a grid `k` times coarser than the
//! DSM and interpolated back.
//!
//! At the paper's σ = 50 px the Gaussian passes nothing finer than a few pixels, so
//! filtering every pixel at full resolution is wasted work. Here the normalized
//! convolution is computed on coarse pixels of `k × k` DSM pixels:
//!
//! 1. **Box sums.** Coarse pixel `(I, J)` covers raster rows `kI..kI + k` and columns
//!    `kJ..kJ + k` (the grid is the raster's own, whatever tile asks). It holds the sum of
//!    its valid heights, relative to the reference elevation, and their count. Pixels
//!    beyond the raster's edges are read reflected, as the exact path reflects them.
//! 2. **Gaussian.** Both sums are convolved, rows then columns, with the exact Gaussian of
//!    σ_c = √(σ² − (k² − 1)/12) / k coarse pixels, truncated at 4σ_c. The box adds
//!    (k² − 1)/12 px² of variance, which σ_c leaves out, so that the whole is a Gaussian
//!    of σ.
//! 3. **Back to pixels.** The blurred surface `V / M` at the coarse samples (NaN where
//!    `M` is not positive: no valid pixel within reach) is interpolated at each DSM
//!    pixel's centre (at `(r − (k − 1)/2)/k` coarse pixels) by Catmull-Rom cubics,
//!    columns then rows; `veg = DSM − blur`, NaN where the DSM is nodata. The surface is
//!    as smooth as the Gaussian makes it, so interpolating it costs one interpolation
//!    and no division per pixel, and is as close to the exact path as interpolating
//!    `V` and `M` apart (the tests' figures below moved by under 0.001 mm).
//!
//! The coarse grid holds `1/k²` of the pixels, so the filtering costs about `1/k²` of a
//! full-resolution one; what remains per pixel is the box sums and the interpolation.
//! `k = ⌊σ / 12⌋` keeps σ_c at 12 coarse pixels or more, where the interpolation's error
//! is a small fraction of the Deriche filter's (Catmull-Rom's error shrinks as
//! `(k/σ)⁴`); below σ = 24 px (`k < 2`) the recursive filter is used instead.
//!
//! # Accuracy
//! Against the exact truncated kernel, on the benchmark's realistic 4000² tile at
//! σ = 50 px (`k = 4`), each cell's Hv differs by at most 0.006 mm and Fcover by 0.005
//! points (`bench/run`'s "fast vs exact" rows; the recursive filter's figures there were
//! 0.021 mm and 0.013 points). The tests hold every pixel's vegetation height on rough
//! synthetic DSMs with nodata holes, gaps and a collar within 0.1 mm of an `f64` exact
//! convolution, at σ = 30, 50 and 100 px (at most 0.055, 0.040 and 0.084 mm there). The
//! errors left are the box's aliasing and the cubic's, both shrinking with `k/σ`.
//!
//! # Tile independence
//! Every coarse value, and every pixel's interpolation, is computed from raster-indexed
//! data by the same operations in the same order whatever tile asks for it, so any
//! tiling gives bit-identical results. Adds and multiplies are never fused.

use ndarray::Array2;
use rayon::prelude::*;

use super::gaussian::reflect_index;
use super::window::{row_slice, DsmWindow};
use crate::timings::{time, Stage};

/// The least σ of the coarse Gaussian, coarse pixels: `k = ⌊σ / MIN_COARSE_SIGMA_PX⌋`.
pub const MIN_COARSE_SIGMA_PX: f64 = 12.0;

/// Coarse rows per task of the box sums and the row pass.
const COARSE_ROWS_PER_TASK: usize = 4;

/// Raster rows per task of the final interpolation.
const FINE_ROWS_PER_TASK: usize = 32;

/// The Gaussian on a coarse grid for one σ.
#[derive(Debug, Clone, PartialEq)]
pub struct CoarseGaussian {
    /// σ, pixels.
    pub sigma_px: f64,
    /// `k`: DSM pixels per coarse pixel along each axis.
    pub factor: usize,
    /// σ of the coarse Gaussian, coarse pixels.
    pub coarse_sigma: f64,
    /// Radius of the coarse kernel, coarse pixels: `⌊4σ_c + 0.5⌋`.
    pub radius: usize,
    /// The coarse kernel, `2 · radius + 1` taps summing to one.
    taps: Vec<f32>,
    /// Raster rows in a block of the strip pipeline (whole cells).
    pub block_rows: usize,
    /// Elevation subtracted before filtering, metres, a whole number (see
    /// [`super::reference`]).
    pub reference_m: f64,
}

impl CoarseGaussian {
    /// The coarse Gaussian for `sigma_px`, `None` below 2 × [`MIN_COARSE_SIGMA_PX`]
    /// (where the grid would not be coarser). Blocks of the strip pipeline are
    /// `block_rows` rows.
    pub fn new(sigma_px: f64, block_rows: usize) -> Option<Self> {
        let k = (sigma_px / MIN_COARSE_SIGMA_PX).floor();
        if !(k >= 2.0 && k.is_finite()) {
            return None;
        }
        let coarse_sigma = (sigma_px * sigma_px - (k * k - 1.0) / 12.0).sqrt() / k;
        let radius = (4.0 * coarse_sigma + 0.5) as usize;
        let w: Vec<f64> = (0..=2 * radius)
            .map(|i| {
                let t = (i as f64 - radius as f64) / coarse_sigma;
                (-0.5 * t * t).exp()
            })
            .collect();
        let sum: f64 = w.iter().sum();
        Some(CoarseGaussian {
            sigma_px,
            factor: k as usize,
            coarse_sigma,
            radius,
            taps: w.iter().map(|v| (v / sum) as f32).collect(),
            block_rows: block_rows.max(1),
            reference_m: 0.0,
        })
    }

    /// The same filter with the reference elevation `metres` (rounded to whole metres,
    /// which `f32` holds exactly).
    pub fn with_reference(mut self, metres: f64) -> Self {
        self.reference_m = super::reference::whole_metres(metres);
        self
    }

    /// The coarse kernel's taps.
    pub fn taps(&self) -> &[f32] {
        &self.taps
    }

    /// The coarse sample at or before pixel `i`'s centre, and the fraction of a coarse
    /// pixel beyond it: `(i − (k − 1)/2) / k = I₀ + t`, in exact integer arithmetic.
    pub fn locate(&self, i: usize) -> (isize, f64) {
        let k2 = 2 * self.factor as isize;
        let num = 2 * i as isize + 1 - self.factor as isize;
        (num.div_euclid(k2), num.rem_euclid(k2) as f64 / k2 as f64)
    }

    /// Coarse samples `(lo, hi)` (exclusive) the interpolation of pixels `lo..hi` reads.
    pub fn support(&self, lo: usize, hi: usize) -> (isize, isize) {
        (self.locate(lo).0 - 1, self.locate(hi.max(lo + 1) - 1).0 + 3)
    }

    /// Coarse pixels `(lo, hi)` (exclusive) whose box sums pixels `lo..hi` depend on.
    pub fn extent(&self, lo: usize, hi: usize) -> (isize, isize) {
        let (a, b) = self.support(lo, hi);
        let r = self.radius as isize;
        (a - r, b + r)
    }

    /// The raster indices `(lo, hi)` (exclusive) whose values outputs `out_lo..out_hi`
    /// of an axis `n` long depend on, borders reflected.
    pub fn span(&self, out_lo: usize, out_hi: usize, n: usize) -> (usize, usize) {
        let (a, b) = self.extent(out_lo, out_hi);
        let k = self.factor as isize;
        let (mut lo, mut hi) = (usize::MAX, 0);
        for i in a * k..b * k {
            let m = reflect_index(i, n);
            lo = lo.min(m);
            hi = hi.max(m + 1);
        }
        (lo, hi)
    }

    /// Raster pixels one output pixel away from the borders depends on, along an axis:
    /// the [`CoarseGaussian::extent`] of one pixel, `4 + 2 · radius` coarse pixels.
    pub fn reach(&self) -> usize {
        self.factor * (4 + 2 * self.radius)
    }

    /// Blocks of rows `(a, e)` covering rows `0..n`.
    pub fn blocks(&self, n: usize) -> Vec<(usize, usize)> {
        (0..n)
            .step_by(self.block_rows)
            .map(|a| (a, (a + self.block_rows).min(n)))
            .collect()
    }

    /// The reference elevation as the filter's arithmetic uses it.
    fn reference32(&self) -> f32 {
        self.reference_m as f32
    }
}

/// Catmull-Rom weights of the samples at `−1, 0, 1, 2` for a point `t` past sample 0.
pub fn catmull_rom(t: f64) -> [f32; 4] {
    let (t2, t3) = (t * t, t * t * t);
    [
        (-t3 + 2.0 * t2 - t) / 2.0,
        (3.0 * t3 - 5.0 * t2 + 2.0) / 2.0,
        (-3.0 * t3 + 4.0 * t2 + t) / 2.0,
        (t3 - t2) / 2.0,
    ]
    .map(|w| w as f32)
}

/// Working memory of [`highpass_block`], kept from block to block: the row pass of the
/// coarse rows a block shares with the next is kept, not computed again.
#[derive(Debug, Default)]
pub struct Scratch {
    /// Box sums of values and counts.
    sums: Vec<f32>,
    /// The row pass of both, coarse rows × support columns.
    rows: Vec<f32>,
    /// Which coarse rows `rows` holds, and of what.
    held: Option<Held>,
    /// The blurred surface after the column pass, interpolated at the output's columns.
    up: Vec<f32>,
}

/// The coarse rows a [`Scratch`] holds: `first..first + count`, of the coarse columns
/// `cols` of a raster `size`, for a `filter` of this factor, radius and reference
/// elevation (its bits).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    first: isize,
    count: usize,
    cols: (isize, isize),
    size: (usize, usize),
    filter: (usize, usize, u32),
}

impl Scratch {
    /// Forgets the coarse rows held (a new strip begins).
    pub fn forget(&mut self) {
        self.held = None;
    }
}

/// High-passes the output block `rows × cols` (raster indices) of `win`, which must hold
/// [`CoarseGaussian::span`] of both, at `f`'s reference elevation. Returns `veg`, NaN
/// where the DSM is nodata.
pub fn highpass_tile(
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    f: &CoarseGaussian,
) -> Array2<f32> {
    highpass_block(f, win, rows, cols, &mut Scratch::default(), Vec::new())
}

/// [`highpass_tile`] with working memory that outlives the call; the result takes
/// `out`'s memory (a block done with, or an empty vector). `scratch` keeps the coarse
/// rows this block shares with the next one of the same columns: call
/// [`Scratch::forget`] before it serves another raster.
pub fn highpass_block(
    f: &CoarseGaussian,
    win: &DsmWindow,
    rows: (usize, usize),
    cols: (usize, usize),
    scratch: &mut Scratch,
    out: Vec<f32>,
) -> Array2<f32> {
    let g = BlockGrid::new(f, rows, cols);
    let Scratch {
        sums,
        rows: hr,
        held,
        up,
    } = scratch;
    row_pass(f, win, &g, sums, hr, held);
    column_pass(f, &g, hr, up);
    interpolate_rows(f, win, &g, up, out)
}

/// Where an output block lies on the coarse grid.
#[derive(Debug, Clone, Copy)]
struct BlockGrid {
    /// Output rows and columns (raster indices).
    rows: (usize, usize),
    cols: (usize, usize),
    /// Coarse rows and columns the block needs, with the filter's support.
    ey: (isize, isize),
    ex: (isize, isize),
    /// Their counts.
    ny: usize,
    nx: usize,
    /// Coarse columns after the row pass, coarse rows after the column pass.
    ns: usize,
    nb: usize,
    /// Output rows and columns.
    th: usize,
    tw: usize,
}

impl BlockGrid {
    fn new(f: &CoarseGaussian, rows: (usize, usize), cols: (usize, usize)) -> Self {
        let r = f.radius;
        let (ey, ex) = (f.extent(rows.0, rows.1), f.extent(cols.0, cols.1));
        let ny = (ey.1 - ey.0) as usize;
        let nx = (ex.1 - ex.0) as usize;
        BlockGrid {
            rows,
            cols,
            ey,
            ex,
            ny,
            nx,
            ns: nx - 2 * r,
            nb: ny - 2 * r,
            th: rows.1 - rows.0,
            tw: cols.1 - cols.0,
        }
    }
}

impl Held {
    /// Coarse rows `first..first + count` of the block grid `g` of `win`'s raster, for `f`.
    fn of(f: &CoarseGaussian, win: &DsmWindow, g: &BlockGrid, first: isize, count: usize) -> Self {
        Held {
            first,
            count,
            cols: g.ex,
            size: (win.width, win.height),
            filter: (f.factor, f.radius, f.reference32().to_bits()),
        }
    }
}

/// 1–2a: box sums of each coarse row and their pass along the row, into `hr`, for the
/// rows not held from the block before (those are moved to the front); `held` then
/// says which rows `hr` holds.
fn row_pass(
    f: &CoarseGaussian,
    win: &DsmWindow,
    g: &BlockGrid,
    sums: &mut Vec<f32>,
    hr: &mut Vec<f32>,
    held: &mut Option<Held>,
) {
    let (k, reference, taps) = (f.factor, f.reference32(), f.taps());
    let BlockGrid {
        ey, ex, ny, nx, ns, ..
    } = *g;
    // Window columns of the pixels under coarse columns `ex`, reflected, and the
    // contiguous run of window columns that holds them all.
    let colmap: Vec<usize> = (ex.0 * k as isize..ex.1 * k as isize)
        .map(|c| reflect_index(c, win.width) - win.col0)
        .collect();
    let c_lo = colmap.iter().copied().min().unwrap_or(0);
    let c_hi = colmap.iter().copied().max().map_or(0, |m| m + 1);
    let colmap: Vec<usize> = colmap.iter().map(|&c| c - c_lo).collect();
    let kept = match *held {
        Some(h)
            if h == Held::of(f, win, g, h.first, h.count)
                && h.first <= ey.0
                && ey.0 <= h.first + h.count as isize =>
        {
            let drop = (ey.0 - h.first) as usize;
            let keep = (h.count - drop).min(ny);
            hr.copy_within(2 * drop * ns..2 * (drop + keep) * ns, 0);
            keep
        }
        _ => 0,
    };
    *held = None;
    let fresh = ny - kept;
    super::pages::resize(sums, 2 * fresh * nx, 0.0);
    super::pages::resize(hr, 2 * ny * ns, 0.0);
    let first_fresh = ey.0 + kept as isize;
    sums.par_chunks_mut(2 * nx * COARSE_ROWS_PER_TASK)
        .zip(hr[2 * kept * ns..].par_chunks_mut(2 * ns * COARSE_ROWS_PER_TASK))
        .enumerate()
        .for_each(|(t, (sums, hr))| {
            time(Stage::BlurRows, || {
                let mut acc = vec![0.0f32; 2 * (c_hi - c_lo)];
                for (j, (s, h)) in sums
                    .chunks_mut(2 * nx)
                    .zip(hr.chunks_mut(2 * ns))
                    .enumerate()
                {
                    let ci = first_fresh + (t * COARSE_ROWS_PER_TASK + j) as isize;
                    let (av, am) = acc.split_at_mut(c_hi - c_lo);
                    for u in 0..k {
                        let fr = reflect_index(ci * k as isize + u as isize, win.height) - win.row0;
                        let row = row_slice(win.data.row(fr));
                        accumulate(&row[c_lo..c_hi], reference, av, am, u == 0);
                    }
                    let (sv, sm) = s.split_at_mut(nx);
                    group(&colmap, k, av, sv);
                    group(&colmap, k, am, sm);
                    let (hv, hm) = h.split_at_mut(ns);
                    convolve_row(taps, sv, hv);
                    convolve_row(taps, sm, hm);
                }
            })
        });
    *held = Some(Held::of(f, win, g, ey.0, ny));
}

/// 2b–3a: the column pass of each coarse row the interpolation reads, `V / M`, and
/// that interpolated at the output's columns, into `up` (coarse rows × output columns).
fn column_pass(f: &CoarseGaussian, g: &BlockGrid, hr: &[f32], up: &mut Vec<f32>) {
    let (k, taps) = (f.factor, f.taps());
    let BlockGrid {
        cols,
        ex,
        ns,
        nb,
        tw,
        ..
    } = *g;
    let sx0 = ex.0 + f.radius as isize;
    let col_phases: Vec<(usize, [f32; 4])> = (0..k.min(tw))
        .map(|p| {
            let (j0, t) = f.locate(cols.0 + p);
            ((j0 - 1 - sx0) as usize, catmull_rom(t))
        })
        .collect();
    super::pages::resize(up, nb * tw, 0.0);
    up.par_chunks_mut(tw).enumerate().for_each(|(i, up)| {
        time(Stage::BlurColumns, || {
            let mut b = vec![0.0f32; 2 * ns];
            let (bv, bm) = b.split_at_mut(ns);
            let rows = &hr[2 * i * ns..2 * (i + taps.len()) * ns];
            convolve(taps, rows, 2 * ns, bv);
            convolve(taps, &rows[ns..], 2 * ns, bm);
            divide(bv, bm);
            for (p, &(base, w)) in col_phases.iter().enumerate() {
                upsample(bv, base, w, k, p, up);
            }
        })
    });
}

/// 3b: interpolation of `up` down the rows, and `veg = DSM − blur`, in `out`'s memory.
fn interpolate_rows(
    f: &CoarseGaussian,
    win: &DsmWindow,
    g: &BlockGrid,
    up: &[f32],
    out: Vec<f32>,
) -> Array2<f32> {
    let reference = f.reference32();
    let BlockGrid {
        rows,
        cols,
        ey,
        th,
        tw,
        ..
    } = *g;
    let sy0 = ey.0 + f.radius as isize;
    let out = super::pages::refilled(out, th * tw, f32::NAN);
    let mut veg = Array2::from_shape_vec((th, tw), out).expect("th × tw values");
    veg.as_slice_mut()
        .expect("a new array is contiguous")
        .par_chunks_mut(tw * FINE_ROWS_PER_TASK)
        .enumerate()
        .for_each(|(t, out)| {
            time(Stage::BlurColumns, || {
                for (j, out) in out.chunks_mut(tw).enumerate() {
                    let rr = rows.0 + t * FINE_ROWS_PER_TASK + j;
                    let (i0, frac) = f.locate(rr);
                    let w = catmull_rom(frac);
                    let base = (i0 - 1 - sy0) as usize;
                    let at = |s: usize| &up[(base + s) * tw..(base + s + 1) * tw];
                    let d = row_slice(
                        win.data
                            .row(rr - win.row0)
                            .slice_move(ndarray::s![cols.0 - win.col0..cols.1 - win.col0]),
                    );
                    combine(out, &d, [at(0), at(1), at(2), at(3)], w, tw, reference);
                }
            })
        });
    veg
}

/// Adds one row's heights relative to `reference` (nodata as 0) into `values` and its
/// valid pixels into `counts`, or sets them when `first`. Nodata is zeroed by a bit mask
/// rather than chosen away: a choice between adding and not lets the compiler write
/// `values` through masked stores, several times slower on some CPUs.
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn accumulate(row: &[f32], reference: f32, values: &mut [f32], counts: &mut [f32], first: bool) {
    let n = row.len();
    let (values, counts) = (&mut values[..n], &mut counts[..n]);
    let one = 1.0f32.to_bits();
    let masked = |z: f32| {
        let keep = u32::from(!z.is_nan()).wrapping_neg();
        (
            f32::from_bits((z - reference).to_bits() & keep),
            f32::from_bits(one & keep),
        )
    };
    if first {
        for i in 0..n {
            (values[i], counts[i]) = masked(row[i]);
        }
    } else {
        for i in 0..n {
            let (v, c) = masked(row[i]);
            values[i] += v;
            counts[i] += c;
        }
    }
}

/// `out[J] = Σ_v acc[colmap[kJ + v]]`, `v` ascending: the box sums along a coarse row.
fn group(colmap: &[usize], k: usize, acc: &[f32], out: &mut [f32]) {
    for (o, m) in out.iter_mut().zip(colmap.chunks_exact(k)) {
        *o = m.iter().fold(0.0f32, |s, &c| s + acc[c]);
    }
}

/// `out[j] = Σ_t taps[t] · src[j + t]`, `t` ascending: the pass along a coarse row.
fn convolve_row(taps: &[f32], src: &[f32], out: &mut [f32]) {
    convolve(taps, src, 1, out);
}

/// Outputs [`convolve`] sums together in registers: eight AVX2 registers, enough
/// independent sums to keep the adders busy.
const LANES: usize = 64;

/// `out[j] = Σ_t taps[t] · src[t · stride + j]`, `t` ascending (never fused): along a
/// row with `stride` 1, down columns with the rows' stride. Runs of [`LANES`] outputs
/// are summed in registers over all the taps, so that memory is read once per tap and
/// written once; the last run overlaps the one before rather than falling to single
/// values (an output computed twice gets the same bits twice).
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn convolve(taps: &[f32], src: &[f32], stride: usize, out: &mut [f32]) {
    let n = out.len();
    if n >= LANES {
        let mut j = 0;
        while j < n {
            let at = j.min(n - LANES);
            run::<LANES>(taps, src, stride, at, out);
            j += LANES;
        }
    } else if n >= 8 {
        let mut j = 0;
        while j < n {
            run::<8>(taps, src, stride, j.min(n - 8), out);
            j += 8;
        }
    } else {
        for j in 0..n {
            run::<1>(taps, src, stride, j, out);
        }
    }
}

/// One run of `L` outputs of [`convolve`] from output `j`.
#[inline(always)]
fn run<const L: usize>(taps: &[f32], src: &[f32], stride: usize, j: usize, out: &mut [f32]) {
    let mut acc = [0.0f32; L];
    if let Some((&w0, rest)) = taps.split_first() {
        let x = &src[j..j + L];
        for l in 0..L {
            acc[l] = w0 * x[l];
        }
        for (t, &w) in rest.iter().enumerate() {
            let at = (t + 1) * stride + j;
            let x = &src[at..at + L];
            for l in 0..L {
                acc[l] += w * x[l];
            }
        }
    }
    out[j..j + L].copy_from_slice(&acc);
}

/// Interpolates `src` at the output columns `p, p + k, p + 2k, …` of `out`, whose first
/// reads `src[base..base + 4]` with weights `w` (the next ones step by one sample).
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn upsample(src: &[f32], base: usize, w: [f32; 4], k: usize, p: usize, out: &mut [f32]) {
    for (q, o) in out.iter_mut().skip(p).step_by(k).enumerate() {
        let s = &src[base + q..base + q + 4];
        *o = w[0] * s[0] + w[1] * s[1] + w[2] * s[2] + w[3] * s[3];
    }
}

/// `v = v / m` in place: the blurred surface at the coarse samples, NaN where no valid
/// pixel is within reach (`m` not positive).
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn divide(v: &mut [f32], m: &[f32]) {
    let m = &m[..v.len()];
    for i in 0..v.len() {
        let weighed = m[i] > 0.0;
        v[i] = if weighed { v[i] / m[i] } else { f32::NAN };
    }
}

/// One output row: the blurred surface interpolated between the four coarse rows `rows`
/// (`tw` values apiece) with weights `w`, then `(d − reference) − blur`, NaN where `d`
/// is nodata (or the blur is, which a valid pixel's own weight forbids).
#[allow(unsafe_code)] // the dispatch code multiversion generates
#[multiversion::multiversion(targets("x86_64+avx2", "aarch64+neon"))]
fn combine(out: &mut [f32], d: &[f32], rows: [&[f32]; 4], w: [f32; 4], tw: usize, reference: f32) {
    let (out, d) = (&mut out[..tw], &d[..tw]);
    let (r0, r1, r2, r3) = (
        &rows[0][..tw],
        &rows[1][..tw],
        &rows[2][..tw],
        &rows[3][..tw],
    );
    for i in 0..tw {
        let blur = w[0] * r0[i] + w[1] * r1[i] + w[2] * r2[i] + w[3] * r3[i];
        out[i] = if d[i].is_nan() {
            f32::NAN
        } else {
            (d[i] - reference) - blur
        };
    }
}

#[cfg(test)]
#[path = "coarse_gaussian_tests.rs"]
mod tests;
