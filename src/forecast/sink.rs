//! The forecast's [`CellSink`]: each tile's vegetation height is counted on the worker
//! that computed it ([`ForecastWork`], every entry's cover per cell through
//! [`ForecastPlan::tile_cells`]); the caller's thread writes the raster's bands and adds
//! the cells to their zones' sums.

use std::any::Any;
use std::path::Path;
use std::sync::Arc;

use crate::error::{Context, Result};
use crate::forecast::plan::ForecastPlan;
use crate::forecast::zones::{ZoneSums, ZoneWeights};
use crate::geometry::grid::Grid;
use crate::io::atomic::PendingFile;
use crate::io::raster::{GeoTiffWriter, RasterSpec, NODATA, SOURCE_SIZE_KEY};
use crate::terrain::cells::CellRule;
use crate::terrain::{CellSink, DetectabilityParams, SharedWork, TileWork};
use ndarray::{Array2, ArrayView2};

/// What the raster's metadata records.
pub struct Metadata<'a> {
    /// The DSM.
    pub dsm: &'a Path,
    /// The growth, as shown.
    pub growth: &'a str,
    /// The method's parameters.
    pub params: &'a DetectabilityParams,
    /// The DSM's size in pixels (partial edge cells).
    pub source_px: (usize, usize),
    /// Entries whose bands are also kept in memory (the page's maps).
    pub keep: &'a [usize],
}

/// What a finished [`ForecastSink`] gives: forecast.tif staged, the zones' sums and the
/// kept bands.
pub type Finished = (PendingFile, ZoneSums, Vec<Array2<f32>>);

/// Writes forecast.tif and gathers the zone sums.
pub struct ForecastSink<'a> {
    rule: &'a CellRule,
    weights: &'a ZoneWeights,
    zone_group: &'a [usize],
    work: Arc<ForecastWork>,
    bands: Vec<usize>,
    sums: ZoneSums,
    writer: Option<GeoTiffWriter>,
    /// The bands kept in memory for the page's maps: (index in `bands`, the band).
    kept: Vec<(usize, Array2<f32>)>,
    /// Hv per cell, when asked for ([`ForecastSink::counting`]).
    hv: Option<Array2<f32>>,
}

impl<'a> ForecastSink<'a> {
    /// Creates forecast.tif (at a temporary path) on the cell grid `cells`.
    ///
    /// # Errors
    /// When GDAL cannot create it.
    pub fn create(
        target: &Path,
        plan: &'a ForecastPlan,
        rule: &'a CellRule,
        cells: &Grid,
        weights: &'a ZoneWeights,
        zone_group: &'a [usize],
        meta: Metadata,
    ) -> Result<Self> {
        let bands = plan.raster_entries();
        let band_names = bands
            .iter()
            .map(|&i| plan.band_name(&plan.entries[i]))
            .collect();
        let band_metadata = bands
            .iter()
            .map(|&i| {
                let e = plan.entries[i];
                let c = &plan.classes[e.class];
                let mut m = vec![
                    ("CLASS".to_string(), c.name.clone()),
                    ("OBJECT_HEIGHT_M".to_string(), c.height_m.to_string()),
                    ("RECALL_K".to_string(), c.curve.k.to_string()),
                    ("RECALL_X0".to_string(), c.curve.x0.to_string()),
                    ("DAY".to_string(), e.day.to_string()),
                    ("GROWTH".to_string(), meta.growth.to_string()),
                    ("UNITS".to_string(), "probability 0-1".to_string()),
                ];
                if let (1, Some(cut)) = (e.scenario, plan.cut_to_m) {
                    m.push(("CUT_TO_M".to_string(), cut.to_string()));
                }
                m
            })
            .collect();
        let p = meta.params;
        let b = rule.block_px;
        let source = meta.source_px;
        let metadata = vec![
            ("CLEARSIGHT_VERSION".to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ("METHOD".into(), "Baur et al. 2024 §5: detectability forecast; growth applied to pixels with veg > VEGETATED_ABOVE_M, each day's Fcover counted at a shifted threshold on today's veg".into()),
            ("SOURCE_DSM".into(), meta.dsm.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()),
            ("GROWTH".into(), meta.growth.to_string()),
            ("VEGETATED_ABOVE_M".into(), plan.vegetated_above_m.to_string()),
            ("CUT_TO_M".into(), plan.cut_to_m.map_or("none".into(), |c| c.to_string())),
            ("DAYS".into(), plan.days.iter().map(u32::to_string).collect::<Vec<_>>().join(",")),
            ("SIGMA_M".into(), p.sigma_m.to_string()),
            ("CELL_M".into(), p.cell_m.to_string()),
            ("CELL_PX".into(), b.to_string()),
            (SOURCE_SIZE_KEY.into(), format!("{} {}", source.0, source.1)),
            ("QUANTILE".into(), p.quantile.to_string()),
            ("MIN_VALID_FRAC".into(), p.min_valid_frac.to_string()),
            ("NODATA".into(), NODATA.to_string()),
        ];
        let writer = GeoTiffWriter::create(
            target,
            &RasterSpec {
                grid: cells.clone(),
                band_names,
                band_metadata,
                metadata,
            },
        )?;
        Ok(ForecastSink {
            rule,
            weights,
            zone_group,
            work: ForecastWork::new(plan, rule, cells, weights, zone_group),
            kept: meta
                .keep
                .iter()
                .filter_map(|e| bands.iter().position(|b| b == e))
                .map(|k| (k, Array2::from_elem((cells.height, cells.width), f32::NAN)))
                .collect(),
            bands,
            sums: ZoneSums::new(weights.areas_m2.len(), plan.entries.len()),
            writer: Some(writer),
            hv: None,
        })
    }

    /// A sink that writes no raster: it gathers the zone sums and Hv per cell of
    /// `cells` (for measuring growth between two surveys).
    pub fn counting(
        plan: &'a ForecastPlan,
        rule: &'a CellRule,
        cells: &Grid,
        weights: &'a ZoneWeights,
    ) -> Self {
        ForecastSink {
            rule,
            weights,
            zone_group: &[],
            work: ForecastWork::new(plan, rule, cells, weights, &[]),
            bands: vec![],
            sums: ZoneSums::new(weights.areas_m2.len(), plan.entries.len()),
            writer: None,
            kept: vec![],
            hv: Some(Array2::from_elem((cells.height, cells.width), f32::NAN)),
        }
    }

    /// Closes the raster (left at its temporary path) and hands back the zone sums and
    /// the kept bands, in the order of [`Metadata::keep`].
    ///
    /// # Errors
    /// When the raster cannot be written.
    pub fn finish(self) -> Result<Finished> {
        let writer = self.writer.context("a sink made by create")?;
        let kept = self.kept.into_iter().map(|(_, b)| b).collect();
        Ok((writer.close()?, self.sums, kept))
    }

    /// The zone sums and Hv of a [`ForecastSink::counting`] sink.
    pub fn into_counts(self) -> (ZoneSums, Option<Array2<f32>>) {
        (self.sums, self.hv)
    }
}

impl CellSink for ForecastSink<'_> {
    fn write_cells(
        &mut self,
        row0: usize,
        col0: usize,
        bands: &[Array2<f32>],
    ) -> crate::Result<()> {
        if let (Some(hv), Some(b)) = (&mut self.hv, bands.first()) {
            hv.slice_mut(ndarray::s![row0..row0 + b.nrows(), col0..col0 + b.ncols()])
                .assign(b);
        }
        Ok(())
    }

    fn work(&self) -> Option<SharedWork> {
        Some(SharedWork(self.work.clone()))
    }

    fn write_work(
        &mut self,
        row0: usize,
        col0: usize,
        result: Box<dyn Any + Send>,
    ) -> crate::Result<()> {
        let Ok(cells) = result.downcast::<TileCells>() else {
            return Ok(());
        };
        let b = self.rule.block_px;
        let (r0, c0) = (row0 / b, col0 / b);
        let mut blocks = vec![Array2::from_elem(cells.shape, f32::NAN); self.bands.len()];
        for (r, c, dets) in &cells.cells {
            // The main zone's rate (first) for the raster and the site; each zone its own.
            for (block, &e) in blocks.iter_mut().zip(&self.bands) {
                block[[*r, *c]] = dets[0][e];
            }
            let groups = self.work.groups_of(r0 + r, c0 + c);
            for &(z, area) in self.weights.of(r0 + r, c0 + c) {
                let z = z as usize;
                let k = self
                    .zone_group
                    .get(z)
                    .and_then(|&g| groups.iter().position(|&h| h == g as u32));
                self.sums.add_to(z, area, &dets[k.unwrap_or(0)]);
            }
        }
        let (h, w) = cells.shape;
        for (k, band) in &mut self.kept {
            band.slice_mut(ndarray::s![r0..r0 + h, c0..c0 + w])
                .assign(&blocks[*k]);
        }
        if let Some(w) = &mut self.writer {
            for (k, block) in blocks.iter().enumerate() {
                w.write_window(k, r0, c0, block.view())?;
            }
        }
        Ok(())
    }
}

/// One tile's cells: its shape in cells and, per cell, its detectability per entry for
/// each of its groups ([`ForecastWork::groups_of`]).
struct TileCells {
    shape: (usize, usize),
    cells: Vec<(usize, usize, Vec<Vec<f32>>)>,
}

/// The counting done on the workers: what it needs, owned.
pub struct ForecastWork {
    plan: ForecastPlan,
    rule: CellRule,
    /// Cell columns of the grid.
    width: usize,
    /// The growth groups of each cell (row-major, `offsets` into `groups`): the group of
    /// the zone holding most of it first (0 outside every zone), then those of the other
    /// zones it touches. Empty: every cell in group 0 alone.
    offsets: Vec<u32>,
    groups: Vec<u32>,
}

impl ForecastWork {
    /// The groups of each cell, from the zones touching it and their `zone_group`.
    fn new(
        plan: &ForecastPlan,
        rule: &CellRule,
        cells: &Grid,
        weights: &ZoneWeights,
        zone_group: &[usize],
    ) -> Arc<Self> {
        let (mut offsets, mut groups) = (vec![], vec![]);
        if !zone_group.is_empty() {
            offsets.push(0);
            for i in 0..cells.height * cells.width {
                let (r, c) = (i / cells.width, i % cells.width);
                let main = weights
                    .main_zone(r, c, zone_group.len())
                    .map_or(0, |z| zone_group[z] as u32);
                let start = groups.len();
                groups.push(main);
                for &(z, _) in weights.of(r, c) {
                    if let Some(&g) = zone_group.get(z as usize) {
                        if !groups[start..].contains(&(g as u32)) {
                            groups.push(g as u32);
                        }
                    }
                }
                offsets.push(groups.len() as u32);
            }
        }
        Arc::new(ForecastWork {
            plan: plan.clone(),
            rule: rule.clone(),
            width: cells.width,
            offsets,
            groups,
        })
    }

    /// The groups cell (`row`, `col`) is counted for, the main one first.
    fn groups_of(&self, row: usize, col: usize) -> &[u32] {
        let i = row * self.width + col;
        match self.offsets.get(i..i + 2) {
            Some(&[a, b]) => &self.groups[a as usize..b as usize],
            _ => &[0],
        }
    }
}

impl TileWork for ForecastWork {
    fn run(&self, row0: usize, col0: usize, veg: ArrayView2<f32>) -> Box<dyn Any + Send> {
        let b = self.rule.block_px;
        let (r0, c0) = (row0 / b, col0 / b);
        let groups = |r: usize, c: usize| {
            self.groups_of(r0 + r, c0 + c)
                .iter()
                .map(|&g| g as usize)
                .collect()
        };
        Box::new(TileCells {
            shape: (veg.nrows().div_ceil(b), veg.ncols().div_ceil(b)),
            cells: self.plan.tile_cells(veg, &self.rule, &groups),
        })
    }
}
