//! From a DSM to detectability: vegetation height by Gaussian high-pass, per-cell Hv and
//! foliar cover, and detectability through each class's recall curve (paper §2.3, Eq. 5).
//!
//! The algorithms here never touch files: a [`RowSource`] supplies DSM rows and a
//! [`CellSink`] takes the results, strip by strip, so memory depends on the strip and
//! the raster's width, never on its height.

pub mod cells;
pub mod gaussian;

use ndarray::{s, Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::model::ObjectClass;
use crate::units::cm_label;
use cells::{cell_row, CellRule};
use gaussian::{highpass_rows, rows_needed, GaussianKernel};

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
}

impl Default for DetectabilityParams {
    fn default() -> Self {
        DetectabilityParams {
            sigma_m: 0.125,
            cell_m: 0.5,
            quantile: 0.99,
            min_valid_frac: 0.5,
            classes: crate::model::RecallModel::paper_at_heights(&[0.02, 0.04, 0.06, 0.08]).classes,
        }
    }
}

/// Parameters turned into pixel units for one raster.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The high-pass kernel.
    pub kernel: GaussianKernel,
    /// How cells are summarised.
    pub rule: CellRule,
    /// The classes, in band order.
    pub classes: Vec<ObjectClass>,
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
        Ok(Plan {
            kernel: GaussianKernel::new(self.sigma_m / pixel_m),
            rule: CellRule {
                block_px,
                quantile: self.quantile,
                min_valid_frac: self.min_valid_frac,
                heights_m: self.classes.iter().map(|c| c.height_m).collect(),
            },
            classes: self.classes.clone(),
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
}

/// Supplies DSM rows over the full width, NaN for nodata.
pub trait RowSource {
    /// Raster width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// Rows `lo..hi`.
    ///
    /// # Errors
    /// Whatever reading fails with.
    fn read_rows(&mut self, lo: usize, hi: usize) -> Result<Array2<f32>>;
}

/// Takes results strip by strip.
pub trait CellSink {
    /// Cell rows starting at `cell_row0`; `bands[i]` is band `i` (see [`Plan::band_names`]),
    /// NaN for nodata.
    ///
    /// # Errors
    /// Whatever writing fails with.
    fn write_cells(&mut self, cell_row0: usize, bands: &[Array2<f32>]) -> Result<()>;
    /// Full-resolution vegetation height rows starting at `row0` (optional output).
    ///
    /// # Errors
    /// Whatever writing fails with.
    fn write_veg(&mut self, _row0: usize, _veg: ArrayView2<f32>) -> Result<()> {
        Ok(())
    }
}

/// What a run saw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RunStats {
    /// Cells with a value.
    pub valid_cells: usize,
    /// All cells.
    pub cells: usize,
}

/// Runs the whole pipeline, `strip_cells` cell rows at a time. `progress(done, total)`
/// is told how many pixel rows are done.
///
/// # Errors
/// Source and sink errors.
pub fn run(
    source: &mut dyn RowSource,
    sink: &mut dyn CellSink,
    plan: &Plan,
    strip_cells: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunStats> {
    let (width, height) = source.size();
    let b = plan.rule.block_px;
    let strip_px = strip_cells.max(1) * b;
    let n_cells_x = width.div_ceil(b);
    let mut stats = RunStats::default();
    let mut lo = 0;
    while lo < height {
        let hi = (lo + strip_px).min(height);
        let (a, z) = rows_needed(lo, hi, plan.kernel.radius(), height);
        let src = source.read_rows(a, z)?;
        let veg = highpass_rows(src.view(), a, height, lo, hi, &plan.kernel);
        drop(src);
        sink.write_veg(lo, veg.view())?;
        let n_rows = (hi - lo).div_ceil(b);
        let n_bands = 1 + 2 * plan.classes.len();
        let mut bands = vec![Array2::<f32>::from_elem((n_rows, n_cells_x), f32::NAN); n_bands];
        for r in 0..n_rows {
            let rows = veg.slice(s![r * b..((r + 1) * b).min(hi - lo), ..]);
            let cr = cell_row(rows, &plan.rule);
            stats.cells += n_cells_x;
            stats.valid_cells += cr.hv_m.iter().filter(|v| !v.is_nan()).count();
            bands[0]
                .row_mut(r)
                .assign(&ndarray::ArrayView1::from(&cr.hv_m));
            for (k, class) in plan.classes.iter().enumerate() {
                let cover = &cr.fcover_pct[k];
                bands[1 + 2 * k]
                    .row_mut(r)
                    .assign(&ndarray::ArrayView1::from(cover));
                let det = cover.iter().map(|&f| {
                    if f.is_nan() {
                        f32::NAN
                    } else {
                        class.curve.recall(f as f64) as f32
                    }
                });
                bands[2 + 2 * k]
                    .row_mut(r)
                    .iter_mut()
                    .zip(det)
                    .for_each(|(o, d)| *o = d);
            }
        }
        sink.write_cells(lo / b, &bands)?;
        progress(hi, height);
        lo = hi;
    }
    Ok(stats)
}

/// An in-memory [`RowSource`] (tests, small rasters).
pub struct ArraySource(pub Array2<f32>);

impl RowSource for ArraySource {
    fn size(&self) -> (usize, usize) {
        (self.0.ncols(), self.0.nrows())
    }
    fn read_rows(&mut self, lo: usize, hi: usize) -> Result<Array2<f32>> {
        Ok(self.0.slice(s![lo..hi, ..]).to_owned())
    }
}

/// An in-memory [`CellSink`] collecting every band (tests, small rasters).
#[derive(Debug, Default)]
pub struct ArraySink {
    /// Bands, each `cell rows × cell columns`.
    pub bands: Vec<Array2<f32>>,
}

impl CellSink for ArraySink {
    fn write_cells(&mut self, _cell_row0: usize, bands: &[Array2<f32>]) -> Result<()> {
        if self.bands.is_empty() {
            self.bands = bands.to_vec();
        } else {
            for (acc, b) in self.bands.iter_mut().zip(bands) {
                let mut joined = Array2::zeros((acc.nrows() + b.nrows(), acc.ncols()));
                joined.slice_mut(s![..acc.nrows(), ..]).assign(acc);
                joined.slice_mut(s![acc.nrows().., ..]).assign(b);
                *acc = joined;
            }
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
