//! One tile's output: its cells summarised (Hv, and each class's Fcover and
//! detectability) from the tile's vegetation height, with the run's counts, and handed
//! to the sink. Shared by the exact-kernel tiles ([`super::pipeline`]) and the fast
//! filter's strips ([`super::strips`]).

use ndarray::{s, Array2, ArrayView1, ArrayView2};
use rayon::prelude::*;

use super::cells::cell_row;
use super::{CellSink, Plan};
use crate::error::Result;

/// What a run saw.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct RunStats {
    /// Cells with a value.
    pub valid_cells: usize,
    /// All cells.
    pub cells: usize,
    /// The valid cells' Hv, for [`super::plausible::check`].
    pub hv: super::plausible::HvHistogram,
}

/// One tile's output block, raster pixel indices.
#[derive(Debug, Clone, Copy)]
pub(super) struct Tile {
    pub(super) rows: (usize, usize),
    pub(super) cols: (usize, usize),
}

/// What a tile produced.
pub(super) struct TileResult {
    tile: Tile,
    bands: Vec<Array2<f32>>,
    veg: Option<Array2<f32>>,
    work: Option<Box<dyn std::any::Any + Send>>,
    stats: RunStats,
}

impl TileResult {
    /// Hands the result to the sink and adds its counts to `stats`.
    pub(super) fn deliver(
        self,
        plan: &Plan,
        sink: &mut dyn CellSink,
        stats: &mut RunStats,
    ) -> Result<()> {
        let b = plan.rule.block_px;
        sink.write_cells(self.tile.rows.0 / b, self.tile.cols.0 / b, &self.bands)?;
        if let Some(veg) = &self.veg {
            sink.write_veg(self.tile.rows.0, self.tile.cols.0, veg.view())?;
        }
        if let Some(work) = self.work {
            sink.write_work(self.tile.rows.0, self.tile.cols.0, work)?;
        }
        stats.cells += self.stats.cells;
        stats.valid_cells += self.stats.valid_cells;
        stats.hv.merge(&self.stats.hv);
        Ok(())
    }
}

/// Cell statistics of a tile's vegetation height `veg` (the tile's pixels; its top-left
/// pixel starts a cell), cell rows in parallel; `veg` goes with them when `wants_veg`.
pub(super) fn summarise(plan: &Plan, veg: Array2<f32>, tile: Tile, wants_veg: bool) -> TileResult {
    let mut result = summarise_view(plan, veg.view(), tile);
    result.veg = wants_veg.then_some(veg);
    result
}

/// [`summarise`] without the vegetation height, which stays the caller's.
pub(super) fn summarise_view(plan: &Plan, veg: ArrayView2<f32>, tile: Tile) -> TileResult {
    let b = plan.rule.block_px;
    let (n_rows, n_cols) = (veg.nrows().div_ceil(b), veg.ncols().div_ceil(b));
    let n_bands = 1 + 2 * plan.classes.len();
    let mut bands = vec![Array2::<f32>::from_elem((n_rows, n_cols), f32::NAN); n_bands];
    let mut stats = RunStats::default();
    let cell_rows: Vec<_> = (0..n_rows)
        .into_par_iter()
        .map(|r| {
            cell_row(
                veg.slice(s![r * b..((r + 1) * b).min(veg.nrows()), ..]),
                &plan.rule,
            )
        })
        .collect();
    for (r, cr) in cell_rows.into_iter().enumerate() {
        stats.cells += n_cols;
        stats.valid_cells += cr.hv_m.iter().filter(|v| !v.is_nan()).count();
        stats.hv.add_all(&cr.hv_m);
        bands[0].row_mut(r).assign(&ArrayView1::from(&cr.hv_m));
        for (k, class) in plan.classes.iter().enumerate() {
            let cover = &cr.fcover_pct[k];
            bands[1 + 2 * k].row_mut(r).assign(&ArrayView1::from(cover));
            let det = cover.iter().map(|&f| class.curve.recall_cell(f));
            bands[2 + 2 * k]
                .row_mut(r)
                .iter_mut()
                .zip(det)
                .for_each(|(o, d)| *o = d);
        }
    }
    let work = plan
        .work
        .as_ref()
        .map(|w| w.0.run(tile.rows.0, tile.cols.0, veg));
    TileResult {
        tile,
        bands,
        veg: None,
        work,
        stats,
    }
}
