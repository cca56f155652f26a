//! The fast smoothing a plan uses in place of the exact kernel: Deriche's recursive
//! filter ([`super::fast_gaussian`]), or, for σ of 24 px and more, the Gaussian on a
//! coarser grid ([`super::coarse_gaussian`]), which costs a fraction of it there. Both
//! give any strip or tile the same bits; this type answers for either what the strip
//! pipeline asks.

use ndarray::Array2;

use super::coarse_gaussian::{self, CoarseGaussian};
use super::fast_gaussian::{self, FastGaussian};
use super::window::DsmWindow;

/// One of the fast smoothings.
#[derive(Debug, Clone, PartialEq)]
pub enum FastFilter {
    /// Deriche's recursive Gaussian, restarted in fixed blocks.
    Recursive(FastGaussian),
    /// The Gaussian on a grid `k` times coarser, interpolated back.
    Coarse(CoarseGaussian),
}

impl FastFilter {
    /// The filter for `sigma_px`: on a coarse grid where σ allows one
    /// ([`CoarseGaussian::new`]), in blocks of `coarse_rows` rows, else recursive with
    /// restart periods `period_x` across and `period_y` down (its blocks of rows).
    pub fn new(sigma_px: f64, period_x: usize, period_y: usize, coarse_rows: usize) -> Self {
        match CoarseGaussian::new(sigma_px, coarse_rows) {
            Some(c) => FastFilter::Coarse(c),
            None => FastFilter::Recursive(FastGaussian::new(sigma_px, period_x, period_y)),
        }
    }

    /// The same filter with the reference elevation `metres` (see
    /// [`super::reference`]).
    pub fn with_reference(self, metres: f64) -> Self {
        match self {
            FastFilter::Recursive(f) => FastFilter::Recursive(f.with_reference(metres)),
            FastFilter::Coarse(c) => FastFilter::Coarse(c.with_reference(metres)),
        }
    }

    /// The raster columns `(lo, hi)` that output columns `lo..hi` of a raster `n` wide
    /// depend on, borders reflected.
    pub fn span_x(&self, lo: usize, hi: usize, n: usize) -> (usize, usize) {
        match self {
            FastFilter::Recursive(f) => f.x.span(lo, hi, n),
            FastFilter::Coarse(c) => c.span(lo, hi, n),
        }
    }

    /// The raster rows `(lo, hi)` that output rows `lo..hi` of a raster `n` tall depend
    /// on, borders reflected.
    pub fn span_y(&self, lo: usize, hi: usize, n: usize) -> (usize, usize) {
        match self {
            FastFilter::Recursive(f) => f.y.span(lo, hi, n),
            FastFilter::Coarse(c) => c.span(lo, hi, n),
        }
    }

    /// Rows in a block of the strip pipeline (the last one of a raster may be shorter).
    pub fn block_rows(&self) -> usize {
        match self {
            FastFilter::Recursive(f) => f.y.period,
            FastFilter::Coarse(c) => c.block_rows,
        }
    }

    /// The blocks of rows `(a, e)` covering a raster `n` tall.
    pub fn row_blocks(&self, n: usize) -> Vec<(usize, usize)> {
        match self {
            FastFilter::Recursive(f) => {
                f.y.blocks(0, n, n)
                    .into_iter()
                    .map(|(a, e)| (a as usize, e as usize))
                    .collect()
            }
            FastFilter::Coarse(c) => c.blocks(n),
        }
    }

    /// High-passes the output block `rows × cols` of `win`, which holds
    /// [`FastFilter::span_y`] and [`FastFilter::span_x`] of them: `veg`, NaN where the
    /// DSM is nodata.
    pub fn highpass_tile(
        &self,
        win: &DsmWindow,
        rows: (usize, usize),
        cols: (usize, usize),
    ) -> Array2<f32> {
        match self {
            FastFilter::Recursive(f) => fast_gaussian::highpass_tile(win, rows, cols, f),
            FastFilter::Coarse(c) => coarse_gaussian::highpass_tile(win, rows, cols, c),
        }
    }

    /// A short description of the smoothing, for output metadata.
    pub fn label(&self) -> String {
        match self {
            FastFilter::Recursive(f) => format!(
                "normalized convolution, Deriche 4th-order recursive Gaussian restarted every {} px across and {} px down with {} px warm-up, reflect borders",
                f.x.period, f.y.period, f.x.warmup
            ),
            FastFilter::Coarse(c) => format!(
                "normalized convolution on a grid {k} times coarser ({k} x {k} px box sums, exact Gaussian of sigma {s:.4} coarse px truncated at 4 sigma), Catmull-Rom interpolation, reflect borders",
                k = c.factor,
                s = c.coarse_sigma
            ),
        }
    }
}
