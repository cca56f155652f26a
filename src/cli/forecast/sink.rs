//! The forecast's [`CellSink`]: takes the vegetation height tile by tile, counts every
//! entry's cover per cell ([`ForecastPlan::tile_cells`]), writes the raster's bands and
//! adds the cells to their zones' sums.

use std::path::Path;

use anyhow::Context;

use clearsight::forecast::plan::ForecastPlan;
use clearsight::forecast::zones::{ZoneSums, ZoneWeights};
use clearsight::geometry::grid::Grid;
use clearsight::io::atomic::PendingFile;
use clearsight::io::raster::{GeoTiffWriter, RasterSpec, NODATA, SOURCE_SIZE_KEY};
use clearsight::terrain::cells::CellRule;
use clearsight::terrain::{CellSink, DetectabilityParams};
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
}

/// Writes forecast.tif and gathers the zone sums.
pub struct ForecastSink<'a> {
    plan: &'a ForecastPlan,
    rule: &'a CellRule,
    weights: &'a ZoneWeights,
    zone_group: &'a [usize],
    bands: Vec<usize>,
    sums: ZoneSums,
    writer: Option<GeoTiffWriter>,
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
    ) -> anyhow::Result<Self> {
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
            plan,
            rule,
            weights,
            zone_group,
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
            plan,
            rule,
            weights,
            zone_group: &[],
            bands: vec![],
            sums: ZoneSums::new(weights.areas_m2.len(), plan.entries.len()),
            writer: None,
            hv: Some(Array2::from_elem((cells.height, cells.width), f32::NAN)),
        }
    }

    /// Closes the raster (left at its temporary path) and hands back the zone sums.
    ///
    /// # Errors
    /// When the raster cannot be written.
    pub fn finish(self) -> anyhow::Result<(PendingFile, ZoneSums)> {
        let writer = self.writer.context("a sink made by create")?;
        Ok((writer.close()?, self.sums))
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
    ) -> clearsight::Result<()> {
        if let (Some(hv), Some(b)) = (&mut self.hv, bands.first()) {
            hv.slice_mut(ndarray::s![row0..row0 + b.nrows(), col0..col0 + b.ncols()])
                .assign(b);
        }
        Ok(())
    }

    fn wants_veg(&self) -> bool {
        true
    }

    fn write_veg(
        &mut self,
        row0: usize,
        col0: usize,
        veg: ArrayView2<f32>,
    ) -> clearsight::Result<()> {
        let b = self.rule.block_px;
        let (r0, c0) = (row0 / b, col0 / b);
        let (weights, groups) = (self.weights, self.zone_group);
        let group = move |r: usize, c: usize| {
            weights
                .main_zone(r0 + r, c0 + c, groups.len())
                .map_or(0, |z| groups[z])
        };
        let cells = self.plan.tile_cells(veg, self.rule, &group);
        let shape = (veg.nrows().div_ceil(b), veg.ncols().div_ceil(b));
        let mut blocks = vec![Array2::from_elem(shape, f32::NAN); self.bands.len()];
        for (r, c, det) in &cells {
            for (block, &e) in blocks.iter_mut().zip(&self.bands) {
                block[[*r, *c]] = det[e];
            }
            self.sums.add(self.weights.of(r0 + r, c0 + c), det);
        }
        for (k, block) in blocks.iter().enumerate() {
            if let Some(w) = &mut self.writer {
                w.write_window(k, r0, c0, block.view())?;
            }
        }
        Ok(())
    }
}
