//! From a DSM to detectability: vegetation height by Gaussian high-pass, per-cell Hv and
//! foliar cover, and detectability through each class's recall curve (paper §2.3, Eq. 5).
//!
//! The algorithms here never touch files: a [`RowSource`] supplies windows of the DSM
//! and a [`CellSink`] takes the results, tile by tile (see [`pipeline`]), so memory
//! depends on the tile, never on the raster's size. [`job`] runs them from a DSM file
//! to staged GeoTIFFs.

pub mod cells;
pub mod chunked;
pub mod coarse_gaussian;
pub mod fast_filter;
pub mod fast_gaussian;
pub mod gaussian;
pub mod gsd;
pub mod job;
pub mod pages;
pub mod pipeline;
pub mod plausible;
pub mod prefetch;
pub mod reference;
pub mod strips;
pub mod surroundings;
#[cfg(test)]
pub(crate) mod test_source;
pub mod tile;
pub mod window;

use std::any::Any;
use std::sync::Arc;

use ndarray::{s, Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::model::ObjectClass;
use crate::units::cm_label;
use cells::CellRule;
pub use fast_filter::FastFilter;
use gaussian::{highpass_window, rows_needed, GaussianKernel};
pub use pipeline::{run, RunStats};
use window::DsmWindow;

/// Below this σ (pixels) the exact kernel is used whatever is asked: it is cheap there
/// (at most 65 taps) and exact.
pub const FAST_MIN_SIGMA_PX: f64 = 8.0;

/// Pixels a strip (or tile) aims at across, and a block of rows down, at least; both
/// are whole cells.
const TILE_TARGET_PX: usize = 2048;

/// Whole cells of `block_px` making a tile side of about [`TILE_TARGET_PX`], or five
/// halos (`radius`) when that is more, so that the halo's share of the work does not
/// grow with σ.
fn tile_cells_for(block_px: usize, radius: usize) -> usize {
    (TILE_TARGET_PX.max(5 * radius) / block_px).max(1)
}

/// Rows a block of the fast path aims at, at least: with its halos of `W` rows above
/// and below, 800 rows at σ = 50 px keep two strips in flight under 100 MB. The
/// coarse-grid path's blocks are about this many rows whatever σ: it keeps the coarse
/// rows a block shares with the next, so a longer block saves it nothing.
const BLOCK_TARGET_PX: usize = 800;

/// Whole cells of `block_px` in a block of rows of the fast path: about
/// [`BLOCK_TARGET_PX`] rows, or four halos when that is more.
fn block_cells_for(block_px: usize, radius: usize) -> usize {
    (BLOCK_TARGET_PX.max(4 * radius) / block_px).max(1)
}

/// What one strip of the fast path may hold, bytes, about: its rows with their halos
/// (the DSM and the horizontal pass's values and nodata indicators, `f32` each) and a
/// block's vegetation height. One strip is in flight at a time. At 0.25 cm and the
/// default σ a strip is about 5400 px wide: a 4000² tile is one strip, and a wider DSM
/// holds no more than a strip of that width (80 MB held 6800 px, 30 MB more on a
/// hectare, for 7 % less decoding under the strips' side halos).
const STRIP_BUDGET_BYTES: usize = 64 << 20;

/// Whole cells of `block_px` across a strip of the fast path: as many restart periods
/// of `period_px` as [`STRIP_BUDGET_BYTES`] allows for blocks of `block_rows` rows and
/// halos of `radius` pixels, and at least one. Wide strips read (and decode) the
/// storage blocks under their side halos fewer times.
fn strip_cells_for(block_px: usize, radius: usize, block_rows: usize, period_px: usize) -> usize {
    let per_col = (block_rows + 2 * radius) * 12 + block_rows * 4;
    let width = (STRIP_BUDGET_BYTES / per_col.max(1)).saturating_sub(2 * radius);
    (width / period_px.max(1)).max(1) * period_px / block_px
}

/// Whole cells of `block_px` across a strip of the coarse-grid path: as many as
/// [`STRIP_BUDGET_BYTES`] allows for blocks of `block_rows` rows with halos that add
/// `halo` pixels (what one output pixel needs, away from the borders), and at least
/// one. Such a strip holds only the DSM's rows (`f32`) and a block's vegetation height
/// and the coarse grid's interpolated rows, which count twice.
fn coarse_strip_cells_for(block_px: usize, halo: usize, block_rows: usize) -> usize {
    let per_col = (block_rows + halo) * 4 + block_rows * 8;
    let width = (STRIP_BUDGET_BYTES / per_col.max(1)).saturating_sub(halo);
    (width / block_px.max(1)).max(1)
}

/// Parameters of a detectability run, in metres (validated by [`DetectabilityParams::plan`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct DetectabilityParams {
    /// Gaussian σ of the high-pass, metres (paper: 0.125 m).
    pub sigma_m: f64,
    /// Cell side, metres (0.5 m).
    pub cell_m: f64,
    /// Quantile of vegetation height taken as Hv (0.99).
    pub quantile: f64,
    /// Least share of a full cell's pixels that must be valid (0.5).
    pub min_valid_frac: f64,
    /// Object classes: each gives a height and a recall curve, i.e. one Fcover and one
    /// detectability band.
    pub classes: Vec<ObjectClass>,
    /// Use the exact truncated Gaussian kernel (O(σ) per pixel) instead of a fast one
    /// ([`FastFilter`]: see [`fast_gaussian`] and [`coarse_gaussian`] for their errors).
    /// Default false.
    pub exact_gaussian: bool,
}

impl Default for DetectabilityParams {
    fn default() -> Self {
        DetectabilityParams {
            sigma_m: 0.125,
            cell_m: 0.5,
            quantile: 0.99,
            min_valid_frac: 0.5,
            classes: crate::model::RecallModel::paper_at_heights(&[0.02, 0.04, 0.06, 0.08]).classes,
            exact_gaussian: false,
        }
    }
}

/// Parameters turned into pixel units for one raster.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The exact high-pass kernel (the reference; used when `fast` is `None`).
    pub kernel: GaussianKernel,
    /// The fast Gaussian used for the high-pass (recursive, or on a coarser grid for
    /// large σ), unless the exact kernel was asked for or σ is below
    /// [`FAST_MIN_SIGMA_PX`].
    pub fast: Option<FastFilter>,
    /// How cells are summarised.
    pub rule: CellRule,
    /// The classes, in band order.
    pub classes: Vec<ObjectClass>,
    /// The sink's own work on each tile's vegetation height ([`CellSink::work`]), set
    /// by [`run`].
    pub work: Option<SharedWork>,
}

/// Work a sink wants done on every tile's vegetation height on the worker thread that
/// computed the tile, in parallel with the other tiles (the caller's thread, which
/// writes the results, would otherwise do it alone). Its result goes to
/// [`CellSink::write_work`].
pub trait TileWork: Send + Sync {
    /// The work on the tile whose top-left pixel is (`row0`, `col0`) (it starts a
    /// cell).
    fn run(&self, row0: usize, col0: usize, veg: ArrayView2<f32>) -> Box<dyn Any + Send>;
}

/// A [`TileWork`] shared by the workers.
#[derive(Clone)]
pub struct SharedWork(pub Arc<dyn TileWork>);

impl std::fmt::Debug for SharedWork {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SharedWork")
    }
}

impl DetectabilityParams {
    /// Converts to pixel units for a raster of this pixel size (metres).
    /// The cell side in pixels is `round(cell_m / pixel_m)`.
    ///
    /// # Errors
    /// [`Error::Parameter`] when σ or the cell is smaller than a pixel, a height is not
    /// positive, the quantile or valid share is outside 0–1, or no class is given.
    pub fn plan(&self, pixel_m: f64) -> Result<Plan> {
        let p = |name: &str, v: f64, why: &str| Error::parameter(name, v, why);
        if !(self.sigma_m.is_finite() && self.sigma_m >= pixel_m) {
            return Err(p(
                "--sigma",
                self.sigma_m,
                &format!("must be at least one pixel ({pixel_m} m); the paper uses 0.125 m"),
            ));
        }
        if !(self.cell_m.is_finite() && self.cell_m >= pixel_m) {
            return Err(p(
                "--cell",
                self.cell_m,
                &format!("must be at least one pixel ({pixel_m} m); the paper uses 0.5 m"),
            ));
        }
        if !(0.0..=1.0).contains(&self.quantile) {
            return Err(p(
                "--quantile",
                self.quantile,
                "must be in 0–1 (0.99 = 99th percentile)",
            ));
        }
        if !(0.0..=1.0).contains(&self.min_valid_frac) {
            return Err(p(
                "--min-valid",
                self.min_valid_frac,
                "must be in 0–1 (0.5 = half the cell)",
            ));
        }
        if self.classes.is_empty() {
            return Err(Error::parameter(
                "--object-height",
                "none",
                "give at least one object height",
            ));
        }
        for c in &self.classes {
            if !(c.height_m.is_finite() && c.height_m > 0.0) {
                return Err(p(
                    "--object-height",
                    c.height_m,
                    "must be a positive length, e.g. 2cm",
                ));
            }
        }
        let block_px = (self.cell_m / pixel_m).round() as usize;
        let sigma_px = self.sigma_m / pixel_m;
        let kernel = GaussianKernel::new(sigma_px);
        let period_x = block_px * tile_cells_for(block_px, kernel.radius());
        let period_y = block_px * block_cells_for(block_px, kernel.radius());
        Ok(Plan {
            kernel,
            fast: (!self.exact_gaussian && sigma_px >= FAST_MIN_SIGMA_PX).then(|| {
                let coarse_rows = block_px * (BLOCK_TARGET_PX / block_px).max(1);
                FastFilter::new(sigma_px, period_x, period_y, coarse_rows)
            }),
            rule: CellRule {
                block_px,
                quantile: self.quantile,
                min_valid_frac: self.min_valid_frac,
                heights_m: self.classes.iter().map(|c| c.height_m).collect(),
            },
            classes: self.classes.clone(),
            work: None,
        })
    }
}

impl Plan {
    /// Band names of the cell raster: `hv_m`, then per class `fcover_pct_<H>cm` and
    /// `detectability_<H>cm`.
    pub fn band_names(&self) -> Vec<String> {
        let mut names = vec!["hv_m".to_string()];
        for c in &self.classes {
            let h = cm_label(c.height_m);
            names.push(format!("fcover_pct_{h}"));
            names.push(format!("detectability_{h}"));
        }
        names
    }

    /// Tile (or strip) side in cells when none is given: for the fast filter, as many
    /// of its restart periods across as a strip's memory budget allows; for the exact
    /// kernel, about 2048 pixels, or five times the halo when that is more.
    pub fn default_tile_cells(&self) -> usize {
        let (b, radius) = (self.rule.block_px, self.kernel.radius());
        match &self.fast {
            Some(FastFilter::Recursive(f)) => strip_cells_for(b, radius, f.y.period, f.x.period),
            Some(FastFilter::Coarse(c)) => coarse_strip_cells_for(b, c.reach(), c.block_rows),
            None => tile_cells_for(b, radius),
        }
    }

    /// How many pieces [`run`] hands to the sink (and to its progress callback) for a
    /// raster `width × height` and tiles of `tile_cells` cells a side.
    pub fn tile_count(&self, width: usize, height: usize, tile_cells: usize) -> usize {
        let side = tile_cells.max(1) * self.rule.block_px;
        let down = match &self.fast {
            Some(f) => height.div_ceil(f.block_rows()),
            None => height.div_ceil(side),
        };
        width.div_ceil(side) * down
    }

    /// Raster rows `(lo, hi)` of a raster `n` tall that output rows `out_lo..out_hi`
    /// depend on (the halo, borders reflected).
    pub fn span_rows(&self, out_lo: usize, out_hi: usize, n: usize) -> (usize, usize) {
        match &self.fast {
            Some(f) => f.span_y(out_lo, out_hi, n),
            None => rows_needed(out_lo, out_hi, self.kernel.radius(), n),
        }
    }

    /// Raster columns `(lo, hi)` of a raster `n` wide that output columns
    /// `out_lo..out_hi` depend on (the halo, borders reflected).
    pub fn span_cols(&self, out_lo: usize, out_hi: usize, n: usize) -> (usize, usize) {
        match &self.fast {
            Some(f) => f.span_x(out_lo, out_hi, n),
            None => rows_needed(out_lo, out_hi, self.kernel.radius(), n),
        }
    }

    /// `veg = DSM − G_σ(DSM)` over the block `rows × cols` of `win` (which holds
    /// [`Plan::span_rows`] and [`Plan::span_cols`] of them), NaN where the DSM is nodata.
    pub fn highpass(
        &self,
        win: &DsmWindow,
        rows: (usize, usize),
        cols: (usize, usize),
    ) -> Array2<f32> {
        match &self.fast {
            Some(f) => f.highpass_tile(win, rows, cols),
            None => highpass_window(win, rows, cols, &self.kernel),
        }
    }

    /// A short description of the smoothing, for output metadata.
    pub fn gaussian_label(&self) -> String {
        match &self.fast {
            Some(f) => f.label(),
            None => {
                "normalized convolution, exact kernel truncated at 4 sigma, reflect borders".into()
            }
        }
    }
}

/// Supplies windows of the DSM, NaN for nodata.
pub trait RowSource {
    /// Raster width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// Rows `rows.0..rows.1` of columns `cols.0..cols.1`.
    ///
    /// # Errors
    /// Whatever reading fails with.
    fn read_window(&mut self, rows: (usize, usize), cols: (usize, usize)) -> Result<Array2<f32>>;
    /// As [`RowSource::read_window`], into `out` (row-major, `rows × cols` values).
    /// Default: reads a window and copies it.
    ///
    /// # Errors
    /// Whatever reading fails with.
    fn read_window_into(
        &mut self,
        rows: (usize, usize),
        cols: (usize, usize),
        out: &mut [f32],
    ) -> Result<()> {
        let data = self.read_window(rows, cols)?;
        match data.as_slice() {
            Some(d) => out.copy_from_slice(d),
            None => out.iter_mut().zip(data.iter()).for_each(|(o, &v)| *o = v),
        }
        Ok(())
    }
    /// Rows `lo..hi` over the full width.
    ///
    /// # Errors
    /// Whatever reading fails with.
    fn read_rows(&mut self, lo: usize, hi: usize) -> Result<Array2<f32>> {
        let width = self.size().0;
        self.read_window((lo, hi), (0, width))
    }
    /// Rows of the source's storage blocks (reads aligned to them decode each block
    /// once). Default: 1.
    fn block_rows(&self) -> usize {
        1
    }
    /// Columns of the source's storage blocks. Default: 1.
    fn block_cols(&self) -> usize {
        1
    }
    /// Where the source's storage blocks begin down the raster, sorted, from row 0: a
    /// read between two of them decodes each block once. Default: every
    /// [`RowSource::block_rows`] rows.
    fn row_starts(&self) -> Vec<usize> {
        regular_starts(self.size().1, self.block_rows())
    }
    /// Where the source's storage blocks begin across the raster, sorted, from column
    /// 0. Default: every [`RowSource::block_cols`] columns.
    fn col_starts(&self) -> Vec<usize> {
        regular_starts(self.size().0, self.block_cols())
    }
    /// Another reader of the same raster that another thread may use, if the source can
    /// make one (so that tiles are read in parallel). Default: none.
    fn reopen(&self) -> Option<Box<dyn RowSource + Send>> {
        None
    }
}

/// Where blocks of `block` pixels begin along `len` pixels: 0, `block`, 2 `block`, …
pub fn regular_starts(len: usize, block: usize) -> Vec<usize> {
    (0..len).step_by(block.max(1)).collect()
}

/// Takes results tile by tile, in any order.
pub trait CellSink {
    /// A block of cells with its top-left cell at (`cell_row0`, `cell_col0`); `bands[i]`
    /// is band `i` (see [`Plan::band_names`]), NaN for nodata.
    ///
    /// # Errors
    /// Whatever writing fails with.
    fn write_cells(
        &mut self,
        cell_row0: usize,
        cell_col0: usize,
        bands: &[Array2<f32>],
    ) -> Result<()>;
    /// Whether [`CellSink::write_veg`] wants the full-resolution vegetation height.
    fn wants_veg(&self) -> bool {
        false
    }
    /// Full-resolution vegetation height with its top-left pixel at (`row0`, `col0`).
    ///
    /// # Errors
    /// Whatever writing fails with.
    fn write_veg(&mut self, _row0: usize, _col0: usize, _veg: ArrayView2<f32>) -> Result<()> {
        Ok(())
    }
    /// Work to do on every tile's vegetation height on the workers. Default: none.
    fn work(&self) -> Option<SharedWork> {
        None
    }
    /// The result of [`CellSink::work`] for the tile at (`row0`, `col0`).
    ///
    /// # Errors
    /// Whatever writing fails with.
    fn write_work(
        &mut self,
        _row0: usize,
        _col0: usize,
        _result: Box<dyn Any + Send>,
    ) -> Result<()> {
        Ok(())
    }
}

/// An in-memory [`RowSource`] (tests, small rasters).
pub struct ArraySource(pub Array2<f32>);

impl RowSource for ArraySource {
    fn size(&self) -> (usize, usize) {
        (self.0.ncols(), self.0.nrows())
    }
    fn read_window(&mut self, rows: (usize, usize), cols: (usize, usize)) -> Result<Array2<f32>> {
        Ok(self.0.slice(s![rows.0..rows.1, cols.0..cols.1]).to_owned())
    }
    fn reopen(&self) -> Option<Box<dyn RowSource + Send>> {
        Some(Box::new(ArraySource(self.0.clone())))
    }
}

/// An in-memory [`CellSink`] collecting every band (tests, small rasters).
#[derive(Debug, Default)]
pub struct ArraySink {
    /// Bands, each `cell rows × cell columns`.
    pub bands: Vec<Array2<f32>>,
}

impl CellSink for ArraySink {
    fn write_cells(
        &mut self,
        cell_row0: usize,
        cell_col0: usize,
        bands: &[Array2<f32>],
    ) -> Result<()> {
        if self.bands.len() < bands.len() {
            self.bands.resize(bands.len(), Array2::zeros((0, 0)));
        }
        for (acc, b) in self.bands.iter_mut().zip(bands) {
            let (h, w) = (cell_row0 + b.nrows(), cell_col0 + b.ncols());
            if acc.nrows() < h || acc.ncols() < w {
                let mut grown =
                    Array2::from_elem((h.max(acc.nrows()), w.max(acc.ncols())), f32::NAN);
                grown
                    .slice_mut(s![..acc.nrows(), ..acc.ncols()])
                    .assign(acc);
                *acc = grown;
            }
            acc.slice_mut(s![cell_row0..h, cell_col0..w]).assign(b);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn dsm(h: usize, w: usize) -> Array2<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        Array2::from_shape_fn((h, w), |(y, x)| {
            if (x + 2 * y) % 29 == 0 {
                f32::NAN
            } else {
                120.0 + 0.001 * (x + y) as f32 + rng.random::<f32>() * 0.08
            }
        })
    }

    #[test]
    fn strip_height_does_not_change_results() {
        let params = DetectabilityParams {
            sigma_m: 0.05,
            cell_m: 0.1,
            ..Default::default()
        };
        let plan = params.plan(0.01).unwrap();
        assert_eq!(plan.rule.block_px, 10);
        let input = dsm(95, 43);
        let mut whole = ArraySink::default();
        run(
            &mut ArraySource(input.clone()),
            &mut whole,
            &plan,
            1000,
            &mut |_, _| {},
        )
        .unwrap();
        assert_eq!(whole.bands.len(), 9);
        assert_eq!(whole.bands[0].dim(), (10, 5));
        for strip in [1, 7, 64] {
            let mut sink = ArraySink::default();
            run(
                &mut ArraySource(input.clone()),
                &mut sink,
                &plan,
                strip,
                &mut |_, _| {},
            )
            .unwrap();
            for (a, b) in sink.bands.iter().zip(&whole.bands) {
                assert!(
                    a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "strip {strip}"
                );
            }
        }
    }

    /// Work done on the workers reaches the sink once per tile, with the tile's own
    /// vegetation height: the same as the sink sees through `write_veg`.
    #[test]
    fn tile_work_sees_every_tile_once() {
        struct Sums;
        impl TileWork for Sums {
            fn run(&self, row0: usize, col0: usize, veg: ArrayView2<f32>) -> Box<dyn Any + Send> {
                let s: f64 = veg.iter().filter(|v| !v.is_nan()).map(|&v| v as f64).sum();
                Box::new((row0, col0, veg.dim(), s))
            }
        }
        #[derive(Default)]
        struct Both {
            veg: Vec<(usize, usize, (usize, usize), f64)>,
            work: Vec<(usize, usize, (usize, usize), f64)>,
        }
        impl CellSink for Both {
            fn write_cells(&mut self, _: usize, _: usize, _: &[Array2<f32>]) -> Result<()> {
                Ok(())
            }
            fn wants_veg(&self) -> bool {
                true
            }
            fn write_veg(&mut self, row0: usize, col0: usize, veg: ArrayView2<f32>) -> Result<()> {
                let s: f64 = veg.iter().filter(|v| !v.is_nan()).map(|&v| v as f64).sum();
                self.veg.push((row0, col0, veg.dim(), s));
                Ok(())
            }
            fn work(&self) -> Option<SharedWork> {
                Some(SharedWork(Arc::new(Sums)))
            }
            fn write_work(&mut self, _: usize, _: usize, r: Box<dyn Any + Send>) -> Result<()> {
                self.work.push(*r.downcast().expect("the work's result"));
                Ok(())
            }
        }
        let params = DetectabilityParams {
            sigma_m: 0.05,
            cell_m: 0.1,
            ..Default::default()
        };
        for exact in [false, true] {
            let plan = DetectabilityParams {
                exact_gaussian: exact,
                ..params.clone()
            }
            .plan(0.01)
            .unwrap();
            let mut sink = Both::default();
            run(
                &mut ArraySource(dsm(95, 143)),
                &mut sink,
                &plan,
                2,
                &mut |_, _| {},
            )
            .unwrap();
            assert!(sink.work.len() > 4, "{} tiles", sink.work.len());
            sink.veg.sort_by_key(|t| (t.0, t.1));
            sink.work.sort_by_key(|t| (t.0, t.1));
            assert_eq!(sink.veg, sink.work, "exact {exact}");
        }
    }

    #[test]
    fn bad_parameters_are_refused() {
        let ok = DetectabilityParams::default();
        assert!(ok.plan(0.01).is_ok());
        assert!(DetectabilityParams {
            sigma_m: 0.005,
            ..ok.clone()
        }
        .plan(0.01)
        .is_err());
        assert!(DetectabilityParams {
            cell_m: 0.001,
            ..ok.clone()
        }
        .plan(0.01)
        .is_err());
        assert!(DetectabilityParams {
            quantile: 1.5,
            ..ok.clone()
        }
        .plan(0.01)
        .is_err());
        let mut neg = ok.clone();
        neg.classes[0].height_m = 0.0;
        assert!(neg
            .plan(0.01)
            .unwrap_err()
            .to_string()
            .contains("--object-height"));
    }

    #[test]
    fn band_names_follow_heights() {
        let plan = DetectabilityParams::default().plan(0.0025).unwrap();
        assert_eq!(
            plan.band_names()[..3],
            ["hv_m", "fcover_pct_2cm", "detectability_2cm"]
        );
        assert_eq!(plan.band_names().len(), 9);
        assert_eq!(plan.rule.block_px, 200);
        assert_eq!(plan.kernel.radius(), 200);
    }
}
