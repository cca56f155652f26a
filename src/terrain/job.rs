//! The detectability map from a DSM file: the raster of Hv, Fcover and detectability
//! per cell (and, when asked, the full-resolution vegetation height), staged at
//! temporary paths for the caller to commit. What `clearsight detectability` and
//! `report --dsm` run; the one part of [`crate::terrain`] that reads and writes files.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{refuse, Context, Error, Result};
use crate::geometry::grid::Grid;
use crate::io::atomic::{NewFolders, PendingFile};
use crate::io::raster::{
    DetectabilityWriter, DsmReader, GeoTiffWriter, RasterSpec, NODATA, SOURCE_SIZE_KEY,
};
use crate::io::targets::check_targets;
use crate::model::{ObjectClass, RecallCurve, RecallModel};
use crate::progress::Progress;
use crate::style::raster::{band_style, BandRamp};
use crate::terrain::{self, gsd, plausible, DetectabilityParams, Plan};
use crate::units::{Length, ZUnit};

/// A validated detectability job.
#[derive(Debug, Clone)]
pub struct Job {
    /// Input DSM.
    pub dsm: PathBuf,
    /// DSM band.
    pub band: usize,
    /// Output cell raster.
    pub output: PathBuf,
    /// Optional vegetation-height raster.
    pub vegetation_height: Option<PathBuf>,
    /// Parameters.
    pub params: DetectabilityParams,
    /// Detector description.
    pub detector: String,
    /// Tile side in cells (None: [`Plan::default_tile_cells`]).
    pub tile_cells: Option<usize>,
    /// The heights' unit, when `--z-unit` gives it.
    pub z_unit: Option<ZUnit>,
    /// Make the map even where the DSM's pixel is coarser than an object is tall.
    pub allow_coarse_gsd: bool,
}

/// What [`execute`] made: the plan, the staged rasters (cell raster first) and the
/// warnings a report records.
pub type Executed = (Plan, Vec<PendingFile>, Vec<String>);

/// The parameters a detectability map's manifest records.
#[derive(Debug, Clone, Serialize)]
pub struct ManifestParameters<'a> {
    /// The method's parameters.
    pub detectability: &'a DetectabilityParams,
    /// The DSM band read.
    pub band: usize,
    /// Cell side in pixels.
    pub cell_px: usize,
    /// Gaussian σ in pixels.
    pub sigma_px: f64,
    /// The heights' unit, when given.
    pub z_unit: Option<ZUnit>,
    /// The detector's description.
    pub detector: &'a str,
}

impl Job {
    /// The job of mapping band `band` of `dsm` into `output` (and the vegetation height
    /// into `vegetation_height`) with `method`, for `model`'s classes and detector.
    pub fn new(
        (dsm, band): (PathBuf, usize),
        output: PathBuf,
        vegetation_height: Option<PathBuf>,
        method: &Method,
        model: &RecallModel,
    ) -> Job {
        Job {
            dsm,
            band,
            output,
            vegetation_height,
            params: method.params(model.classes.clone()),
            detector: model.detector.clone(),
            tile_cells: method.tile_cells,
            z_unit: method.z_unit,
            allow_coarse_gsd: method.allow_coarse_gsd,
        }
    }

    /// The files the job writes.
    pub fn outputs(&self) -> Vec<&Path> {
        std::iter::once(self.output.as_path())
            .chain(self.vegetation_height.as_deref())
            .collect()
    }

    /// What the manifest records of this job run with `plan`.
    pub fn manifest_parameters<'a>(&'a self, plan: &Plan) -> ManifestParameters<'a> {
        ManifestParameters {
            detectability: &self.params,
            band: self.band,
            cell_px: plan.rule.block_px,
            sigma_px: plan.kernel.sigma_px,
            z_unit: self.z_unit,
            detector: &self.detector,
        }
    }
}

/// Builds the object classes from a model file and object heights (`--model`,
/// `--object-height`): the paper's curve at 2, 4, 6 and 8 cm when neither is given.
///
/// # Errors
/// Model file errors; heights must be positive.
pub fn classes(model: Option<&Path>, heights: &[Length]) -> Result<RecallModel> {
    let mut m = match model {
        Some(p) => RecallModel::from_file(p)?,
        None if heights.is_empty() => RecallModel::paper_at_heights(&[0.02, 0.04, 0.06, 0.08]),
        None => RecallModel {
            classes: vec![],
            ..RecallModel::paper_at_heights(&[])
        },
    };
    for h in heights {
        if h.metres().is_nan() || h.metres() <= 0.0 {
            return Err(Error::parameter(
                "--object-height",
                h,
                "must be a positive length, e.g. 2cm",
            ));
        }
        let extra = RecallModel::paper_at_heights(&[h.metres()])
            .classes
            .remove(0);
        if !m
            .classes
            .iter()
            .any(|c| c.height_m == extra.height_m && c.curve == RecallCurve::PAPER)
        {
            m.classes.push(extra);
        }
    }
    if m.default_class.is_empty() {
        m.default_class = m
            .classes
            .first()
            .map(|c| c.name.clone())
            .unwrap_or_default();
    }
    Ok(m)
}

/// The folders of `outputs` that do not exist yet, made now: removed again if the run
/// fails.
///
/// # Errors
/// A folder that cannot be made.
pub fn output_folders(outputs: &[&Path]) -> Result<Vec<NewFolders>> {
    outputs
        .iter()
        .filter_map(|o| o.parent().filter(|p| !p.as_os_str().is_empty()))
        .map(NewFolders::create)
        .collect()
}

/// The band (from 1) of `class`'s detectability in the raster `plan` makes: after Hv,
/// each class's Fcover and detectability in turn (the first class's when `class` is
/// none of them).
pub fn reference_band(plan: &Plan, class: &str) -> usize {
    let i = plan
        .classes
        .iter()
        .position(|c| c.name == class)
        .unwrap_or(0);
    3 + 2 * i
}

/// The vegetation height raster's style: 0 to 1 m on the detectability ramp's colours
/// (taller vegetation lighter; above 1 m as 1 m).
pub fn vegetation_height_style() -> crate::style::Style {
    band_style(&BandRamp {
        band: 1,
        title: "vegetation_height_m",
        stops: &crate::style::ramp::STOPS,
        opacity: 1.0,
    })
}

/// Computes the detectability raster (and optional vegetation height), closed at
/// temporary paths: the caller commits them (cell raster first). Checks only that no
/// output is the DSM; the caller checks the rest. Refuses a DSM whose pixel is coarser
/// than an object is tall ([`crate::terrain::gsd`]) unless the job allows it, and
/// returns the warnings about the GSD. Notes and progress go to `progress`.
///
/// # Errors
/// Bad input or parameters, I/O failures; on error nothing is left at the outputs.
pub fn execute(job: &Job, progress: &mut dyn Progress) -> Result<Executed> {
    check_targets(&[("the DSM", &job.dsm)], &job.outputs(), true)?;
    for out in job.outputs() {
        if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create folder {}", parent.display()))?;
        }
    }
    let mut reader = DsmReader::open_as(&job.dsm, job.band, job.z_unit)?;
    let grid = reader.grid().clone();
    let (plan, warnings) = prepare(job, &reader, &grid, progress)?;
    let spec = cell_spec(job, &plan, &grid);
    let veg = match &job.vegetation_height {
        Some(p) => Some(GeoTiffWriter::create(
            p,
            &RasterSpec {
                grid: grid.clone(),
                band_names: vec!["vegetation_height_m".into()],
                band_metadata: vec![vec![]],
                metadata: spec.metadata.clone(),
            },
        )?),
        None => None,
    };
    let mut writer = DetectabilityWriter {
        cells: GeoTiffWriter::create(&job.output, &spec)?,
        veg,
    };
    let tile = job.tile_cells.unwrap_or_else(|| plan.default_tile_cells());
    progress.start(
        "DSM tiles",
        plan.tile_count(grid.width, grid.height, tile) as u64,
    );
    let stats = terrain::run(&mut reader, &mut writer, &plan, tile, &mut |done, _| {
        progress.set(done as u64)
    })?;
    progress.finish();
    if stats.valid_cells == 0 {
        return Err(Error::NoValidData {
            path: job.dsm.clone(),
            what: format!(
                "no cell has {:.0} % valid pixels (nodata value: {}); a sparse LiDAR raster needs its gaps filled first (e.g. `gdal_fillnodata.py`) or a lower --min-valid (e.g. 0.1)",
                job.params.min_valid_frac * 100.0,
                reader.nodata().map_or("none declared".to_string(), |v| v.to_string())
            ),
        });
    }
    check_heights(&job.dsm, reader.vertical_unit(), job.z_unit, &stats, &grid)?;
    let files = writer.close()?;
    Ok((plan, files, warnings))
}

/// The checks and notes before the DSM is read: the CRS's scale, the heights' unit, σ
/// and the cell against the raster, the GSD; the plan and the GSD's warnings.
fn prepare(
    job: &Job,
    reader: &DsmReader,
    grid: &Grid,
    progress: &mut dyn Progress,
) -> Result<(Plan, Vec<String>)> {
    if grid.metres_per_unit != 1.0 {
        progress.note(&format!(
            "note: {} is in a CRS of {} ground metres per unit at the site; σ, cells and areas are ground metres",
            job.dsm.display(),
            grid.metres_per_unit
        ));
    }
    let unit = reader.vertical_unit();
    if !unit.starts_with("metre") && !unit.starts_with("m ") {
        progress.note(&format!(
            "note: heights of {} are in {unit}; converted to metres",
            job.dsm.display(),
        ));
    }
    check_scale(&job.params, grid)
        .with_context(|| format!("parameters for {}", job.dsm.display()))?;
    let plan = job
        .params
        .plan(grid.pixel_size_m())
        .with_context(|| format!("parameters for {}", job.dsm.display()))?;
    let warnings = check_gsd(
        &job.dsm,
        &job.params.classes,
        grid.pixel_size_m(),
        job.allow_coarse_gsd,
    )?;
    let cell_m = effective_cell_m(&plan, grid);
    if (cell_m - job.params.cell_m).abs() > 1e-9 * cell_m {
        progress.note(&format!(
            "note: --cell {} m is not a whole number of {} m pixels; cells are b = round(cell / pixel) = {} px = {cell_m} m",
            job.params.cell_m,
            grid.pixel_size_m(),
            plan.rule.block_px
        ));
    }
    Ok((plan, warnings))
}

/// The warnings about the pixel `gsd_m` of `dsm` for the object `classes`; a refusal,
/// naming the DSM, the figures and the fixes, when the map would be meaningless for
/// one of them and `allow` (`--allow-coarse-gsd`) is not given.
///
/// # Errors
/// A pixel coarser than an object is tall, without `--allow-coarse-gsd`.
pub fn check_gsd(
    dsm: &Path,
    classes: &[ObjectClass],
    gsd_m: f64,
    allow: bool,
) -> Result<Vec<String>> {
    let notes = gsd::check(gsd_m, classes.iter().map(|c| (c.name.as_str(), c.height_m)));
    let meaningless: Vec<String> = notes
        .iter()
        .filter(|n| n.meaningless)
        .map(|n| n.sentence(gsd_m))
        .collect();
    if !meaningless.is_empty() && !allow {
        refuse!(
            "{}: its pixels are too coarse for the objects asked of it; {}. Fly lower for a finer DSM (the paper flew 10 m for 0.25 cm per pixel), or ask only for objects at least {:.3} m tall (--object-height, or the model's classes), or give --allow-coarse-gsd to make the map anyway",
            dsm.display(),
            meaningless.join("; "),
            gsd_m * gsd::REFUSE_BELOW_PX
        );
    }
    Ok(notes
        .iter()
        .map(|n| {
            let made = if n.meaningless {
                " (made anyway: --allow-coarse-gsd)"
            } else {
                ""
            };
            format!("{}: {}{made}", dsm.display(), n.sentence(gsd_m))
        })
        .collect())
}

/// Refuses heights implausible for the unit they were read in ([`plausible::check`]),
/// unless `--z-unit` gave the unit: a DSM in centimetres read as metres, named with the
/// likely unit and the fix.
///
/// # Errors
/// [`Error::VerticalUnit`] naming the DSM, its figures and the fix.
pub fn check_heights(
    dsm: &Path,
    unit: &str,
    z_unit: Option<ZUnit>,
    stats: &terrain::RunStats,
    grid: &Grid,
) -> Result<()> {
    if z_unit.is_some() {
        return Ok(());
    }
    let Some(f) = plausible::check(&stats.hv, grid.pixel_size_m()) else {
        return Ok(());
    };
    Err(Error::VerticalUnit {
        path: dsm.to_path_buf(),
        problem: format!(
            "its heights, read in {unit}, are implausible at its {} cm pixels: the median cell's vegetation height (Hv) is about {:.2} m and its 99th percentile {:.1} m, where the limits are {} m and {} m (vegetation on a minefield stands centimetres tall); the heights are most likely in {u}. Tag the band (`gdal_edit.py -units {u} {}`) or give `--z-unit {u}`; if they really are metres, give `--z-unit m`",
            (grid.pixel_size_m() * 1e4).round() / 100.0,
            f.median_m,
            f.p99_m,
            plausible::MEDIAN_LIMIT_M,
            plausible::P99_LIMIT_M,
            dsm.display(),
            u = f.likely_unit,
        ),
    })
}

/// Refuses σ or a cell larger than the raster itself (also keeps the kernel's size bounded).
fn check_scale(p: &DetectabilityParams, grid: &Grid) -> Result<()> {
    let extent_m = grid.width.max(grid.height) as f64 * grid.pixel_size_m();
    for (name, v) in [("--sigma", p.sigma_m), ("--cell", p.cell_m)] {
        if v > extent_m {
            return Err(Error::parameter(
                name,
                v,
                format!("is larger than the raster itself ({extent_m} m across); give a length in metres, e.g. 0.125 or 12.5cm"),
            ));
        }
    }
    Ok(())
}

/// The cell side actually used: `round(cell / pixel)` pixels, in metres (to 1 nm).
fn effective_cell_m(plan: &Plan, grid: &Grid) -> f64 {
    (plan.rule.block_px as f64 * grid.pixel_size_m() * 1e9).round() / 1e9
}

/// The DSM's vertical unit as its reader reports it (for the output's metadata).
fn job_vertical_unit(job: &Job) -> String {
    DsmReader::open_as(&job.dsm, job.band, job.z_unit)
        .map(|r| r.vertical_unit().to_string())
        .unwrap_or_default()
}

/// The cell raster's bands, their metadata and the file's.
fn cell_spec(job: &Job, plan: &Plan, grid: &Grid) -> RasterSpec {
    let p = &job.params;
    let metadata = vec![
        ("CLEARSIGHT_VERSION".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("METHOD".into(), "Baur et al. 2024, Remote Sensing 16(12):2046: veg = DSM - Gaussian(DSM); Hv = quantile; Fcover = % veg > Ho; detectability = Recall(Fcover)".into()),
        ("SOURCE_DSM".into(), job.dsm.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()),
        ("SOURCE_BAND".into(), job.band.to_string()),
        ("SIGMA_M".into(), p.sigma_m.to_string()),
        ("SIGMA_PX".into(), plan.kernel.sigma_px.to_string()),
        ("GAUSSIAN".into(), plan.gaussian_label()),
        ("CELL_M".into(), p.cell_m.to_string()),
        ("CELL_PX".into(), plan.rule.block_px.to_string()),
        ("CELL_EFFECTIVE_M".into(), effective_cell_m(plan, grid).to_string()),
        (SOURCE_SIZE_KEY.into(), format!("{} {}", grid.width, grid.height)),
        ("VERTICAL_UNIT".into(), job_vertical_unit(job)),
        ("GROUND_METRES_PER_UNIT".into(), grid.metres_per_unit.to_string()),
        ("CELL_RULE".into(), "CELL_PX = round(CELL_M / pixel size) pixels from the raster's top-left corner; CELL_EFFECTIVE_M = CELL_PX x pixel size".into()),
        ("QUANTILE".into(), p.quantile.to_string()),
        ("MIN_VALID_FRAC".into(), p.min_valid_frac.to_string()),
        ("DETECTOR".into(), job.detector.clone()),
        ("NODATA".into(), NODATA.to_string()),
    ];
    let mut band_metadata = vec![vec![("UNITS".to_string(), "m".to_string())]];
    for c in &plan.classes {
        let common = vec![
            ("CLASS".to_string(), c.name.clone()),
            ("OBJECT_HEIGHT_M".to_string(), c.height_m.to_string()),
            ("RECALL_K".to_string(), c.curve.k.to_string()),
            ("RECALL_X0".to_string(), c.curve.x0.to_string()),
        ];
        let mut f = common.clone();
        f.push(("UNITS".into(), "percent".into()));
        let mut d = common;
        d.push(("UNITS".into(), "probability 0-1".into()));
        band_metadata.push(f);
        band_metadata.push(d);
    }
    RasterSpec {
        grid: grid.coarsen(plan.rule.block_px),
        band_names: plan.band_names(),
        band_metadata,
        metadata,
    }
}

/// The method's settings as asked for (`--sigma`, `--cell`…); the object classes come
/// from the model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Method {
    /// Gaussian σ of the high-pass.
    pub sigma: Length,
    /// Cell side.
    pub cell: Length,
    /// Quantile of vegetation height taken as Hv (0–1).
    pub quantile: f64,
    /// Least share of a cell's pixels that must be valid (0–1).
    pub min_valid: f64,
    /// Cells across a processing strip (None: [`Plan::default_tile_cells`]).
    pub tile_cells: Option<usize>,
    /// The exact truncated Gaussian kernel instead of a fast one.
    pub exact_gaussian: bool,
    /// The unit of the DSM's heights, when given.
    pub z_unit: Option<ZUnit>,
    /// Make the map even when the DSM's pixel is coarser than an object is tall.
    pub allow_coarse_gsd: bool,
}

impl Default for Method {
    /// [`DetectabilityParams::default`]'s settings, strips of the default size, the
    /// heights' unit from the DSM, a coarse GSD refused: `clearsight detectability`'s
    /// defaults.
    fn default() -> Self {
        let p = DetectabilityParams::default();
        Method {
            sigma: Length(p.sigma_m),
            cell: Length(p.cell_m),
            quantile: p.quantile,
            min_valid: p.min_valid_frac,
            tile_cells: None,
            exact_gaussian: p.exact_gaussian,
            z_unit: None,
            allow_coarse_gsd: false,
        }
    }
}

impl Method {
    /// The parameters for these classes.
    pub fn params(&self, classes: Vec<ObjectClass>) -> DetectabilityParams {
        DetectabilityParams {
            sigma_m: self.sigma.metres(),
            cell_m: self.cell.metres(),
            quantile: self.quantile,
            min_valid_frac: self.min_valid,
            classes,
            exact_gaussian: self.exact_gaussian,
        }
    }
}
