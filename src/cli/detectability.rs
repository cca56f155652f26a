//! `clearsight detectability`: DSM → cell raster of Hv, Fcover and detectability.

use std::path::{Path, PathBuf};

use anyhow::Context;
use clearsight::geometry::grid::Grid;
use clearsight::io::atomic::{NewFolders, PendingFile};
use clearsight::io::evidence::provenance::Prehash;
use clearsight::io::raster::{
    DetectabilityWriter, DsmReader, GeoTiffWriter, RasterSpec, NODATA, SOURCE_SIZE_KEY,
};
use clearsight::io::styles::{sidecar_path, stage_sidecar};
use clearsight::io::targets::check_targets;
use clearsight::model::{RecallCurve, RecallModel};
use clearsight::style::raster::{band_style, BandRamp};
use clearsight::terrain::plausible;
use clearsight::terrain::{self, DetectabilityParams, Plan};
use clearsight::units::{Length, ZUnit};
use clearsight::Error;

use super::bundle::Bundle;
use super::how::How;

/// Arguments of `clearsight detectability`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The DSM (GeoTIFF or any GDAL raster in a metric CRS).
    pub dsm: PathBuf,
    /// Output GeoTIFF (cell resolution).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Object height Ho (metres, or with a unit: 2cm, 20mm); repeat for several. Default 2, 4, 6, 8 cm
    /// (without --model). Uses the paper's recall curve.
    #[arg(
        long = "object-height",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub object_heights: Vec<Length>,
    /// Method parameters.
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Recall model (TOML): its classes give the bands (height and curve each).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Also write the full-resolution vegetation height (DSM high-pass) here.
    #[arg(long = "vegetation-height", value_name = "TIF")]
    pub vegetation_height: Option<PathBuf>,
    /// DSM band to read.
    #[arg(long, default_value_t = 1)]
    pub band: usize,
    /// Print, on stderr, the thread time of each stage (decode, blur, quantile, cover
    /// counts, write, hash) in seconds and nanoseconds per DSM pixel.
    #[arg(long)]
    pub timings: bool,
}

/// The detectability method's parameters (shared by `detectability` and `report --dsm`).
#[derive(Debug, Clone, clap::Args)]
pub struct TerrainArgs {
    /// Gaussian σ of the high-pass.
    #[arg(long, default_value = "0.125", value_name = "LENGTH")]
    pub sigma: Length,
    /// Cell side.
    #[arg(long, default_value = "0.5", value_name = "LENGTH")]
    pub cell: Length,
    /// Quantile of vegetation height taken as Hv (0–1).
    #[arg(long, default_value_t = 0.99)]
    pub quantile: f64,
    /// Least share of a cell's pixels that must be valid (0–1).
    #[arg(long = "min-valid", default_value_t = 0.5)]
    pub min_valid: f64,
    /// Cells across a processing strip (or tile, with --exact-gaussian): memory vs.
    /// overhead; results do not depend on it. Default: about 2048 pixels, or 20σ when
    /// that is more.
    #[arg(long = "tile-cells", alias = "strip-cells", value_name = "N")]
    pub tile_cells: Option<usize>,
    /// Use the exact truncated Gaussian kernel (cost grows with σ) instead of Deriche's
    /// recursive one (constant cost; Hv within a fraction of a millimetre of it).
    #[arg(long = "exact-gaussian")]
    pub exact_gaussian: bool,
    /// The unit the DSM's heights are in (m, cm, mm, ft, us-ft): overrides the band's
    /// unit tag and the CRS's vertical unit, when they are missing or wrong.
    #[arg(long = "z-unit", value_name = "UNIT")]
    pub z_unit: Option<ZUnit>,
    /// Make the map even when the DSM's pixel is coarser than an object is tall (its
    /// foliar cover then counts height noise; see "GSD" in the README). Warned about.
    #[arg(long = "allow-coarse-gsd")]
    pub allow_coarse_gsd: bool,
}

impl TerrainArgs {
    /// The parameters for these classes.
    pub fn params(&self, classes: Vec<clearsight::model::ObjectClass>) -> DetectabilityParams {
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

/// Builds the object classes from `--model` and `--object-height`.
///
/// # Errors
/// Model file errors; heights must be positive.
pub fn classes(model: Option<&Path>, heights: &[Length]) -> anyhow::Result<RecallModel> {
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
            )
            .into());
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

/// Runs `clearsight detectability`: the raster (and vegetation height) and, beside it,
/// `<OUT>.manifest.json`, committed together.
///
/// # Errors
/// Bad input or parameters, I/O failures, outputs that exist (without `--force`) or
/// that are inputs.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let model = classes(a.model.as_deref(), &a.object_heights)?;
    let default_class = model.default_class.clone();
    let job = Job {
        dsm: a.dsm,
        band: a.band,
        output: a.output,
        vegetation_height: a.vegetation_height,
        params: a.terrain.params(model.classes),
        detector: model.detector,
        tile_cells: a.terrain.tile_cells,
        z_unit: a.terrain.z_unit,
        allow_coarse_gsd: a.terrain.allow_coarse_gsd,
    };
    let mut manifest_name = job.output.clone().into_os_string();
    manifest_name.push(".manifest.json");
    let manifest = PathBuf::from(manifest_name);
    let mut inputs = vec![("the DSM", job.dsm.as_path())];
    inputs.extend(a.model.as_deref().map(|m| ("--model", m)));
    let mut outputs = job.outputs();
    let sidecars: Vec<PathBuf> = outputs.iter().map(|p| sidecar_path(p)).collect();
    outputs.extend(sidecars.iter().map(PathBuf::as_path));
    outputs.push(&manifest);
    check_targets(&inputs, &outputs, how.force)?;
    let folders = output_folders(&outputs)?;
    let started = std::time::Instant::now();
    let mut hashes = Prehash::start(inputs.iter().map(|(_, p)| p.to_path_buf()).collect());
    let (plan, files, warnings) = execute(&job, how.quiet)?;
    let mut bundle = Bundle::new(
        manifest.clone(),
        serde_json::json!({
            "detectability": job.params, "band": job.band,
            "cell_px": plan.rule.block_px, "sigma_px": plan.kernel.sigma_px,
            "z_unit": job.z_unit,
            "detector": job.detector,
        }),
    );
    for (role, path) in &inputs {
        bundle.input_from(
            role.trim_start_matches("the ").trim_start_matches("--"),
            path,
            &mut hashes,
        )?;
    }
    let mut files = files.into_iter();
    bundle.output("detectability", files.next().expect("the cell raster"))?;
    let band = reference_band(&plan, &default_class);
    let title = plan.band_names()[band - 1].clone();
    bundle.output(
        "style (QGIS) of the detectability raster",
        stage_sidecar(
            &job.output,
            &band_style(&BandRamp::detectability(band, &title)),
        )?,
    )?;
    for f in files {
        bundle.output("vegetation_height", f)?;
    }
    if let Some(v) = &job.vegetation_height {
        bundle.output(
            "style (QGIS) of the vegetation height raster",
            stage_sidecar(v, &vegetation_height_style())?,
        )?;
    }
    bundle.commit()?;
    folders.into_iter().for_each(NewFolders::keep);
    if a.timings {
        print_timings(&job.dsm, job.band, started.elapsed())?;
    }
    if !how.quiet {
        eprintln!(
            "wrote {} ({} bands: {}; its QGIS style, showing {title}: {}) and {}",
            job.output.display(),
            plan.band_names().len(),
            plan.band_names().join(", "),
            sidecar_path(&job.output).display(),
            manifest.display()
        );
    }
    super::print_warnings(&warnings, how.quiet, None);
    Ok(())
}

/// The folders of `outputs` that do not exist yet, made now: removed again if the run
/// fails.
///
/// # Errors
/// A folder that cannot be made.
pub fn output_folders(outputs: &[&Path]) -> clearsight::Result<Vec<NewFolders>> {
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
fn vegetation_height_style() -> clearsight::style::Style {
    band_style(&BandRamp {
        band: 1,
        title: "vegetation_height_m",
        stops: &clearsight::style::ramp::STOPS,
        opacity: 1.0,
    })
}

/// The `--timings` table: each stage's thread time over the DSM's pixels.
fn print_timings(dsm: &Path, band: usize, wall: std::time::Duration) -> anyhow::Result<()> {
    let grid = DsmReader::open(dsm, band)?.grid().clone();
    let (w, h) = (grid.width, grid.height);
    let px = (w * h).max(1) as f64;
    eprintln!(
        "stage          thread-s   ns/px  ({w} × {h} px, {:.3} s wall)",
        wall.as_secs_f64()
    );
    for (stage, d) in clearsight::timings::totals() {
        let s = d.as_secs_f64();
        eprintln!("{:<13} {s:>9.3} {:>7.1}", stage.name(), s * 1e9 / px);
    }
    Ok(())
}

impl Job {
    /// The files the job writes.
    pub fn outputs(&self) -> Vec<&Path> {
        std::iter::once(self.output.as_path())
            .chain(self.vegetation_height.as_deref())
            .collect()
    }
}

/// Computes the detectability raster (and optional vegetation height), closed at
/// temporary paths: the caller commits them (cell raster first). Checks only that no
/// output is the DSM; the caller checks the rest. Refuses a DSM whose pixel is coarser
/// than an object is tall ([`clearsight::terrain::gsd`]) unless the job allows it, and
/// returns the warnings about the GSD.
///
/// # Errors
/// Bad input or parameters, I/O failures; on error nothing is left at the outputs.
pub fn execute(job: &Job, quiet: bool) -> anyhow::Result<Executed> {
    check_targets(&[("the DSM", &job.dsm)], &job.outputs(), true)?;
    for out in job.outputs() {
        if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .with_context(|| format!("cannot create folder {}", parent.display()))?;
        }
    }
    let mut reader = DsmReader::open_as(&job.dsm, job.band, job.z_unit)?;
    let grid = reader.grid().clone();
    if !quiet && grid.metres_per_unit != 1.0 {
        eprintln!(
            "note: {} is in a CRS of {} ground metres per unit at the site; σ, cells and areas are ground metres",
            job.dsm.display(),
            grid.metres_per_unit
        );
    }
    if !quiet
        && !reader.vertical_unit().starts_with("metre")
        && !reader.vertical_unit().starts_with("m ")
    {
        eprintln!(
            "note: heights of {} are in {}; converted to metres",
            job.dsm.display(),
            reader.vertical_unit()
        );
    }
    check_scale(&job.params, &grid)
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
    let cell_m = effective_cell_m(&plan, &grid);
    if !quiet && (cell_m - job.params.cell_m).abs() > 1e-9 * cell_m {
        eprintln!(
            "note: --cell {} m is not a whole number of {} m pixels; cells are b = round(cell / pixel) = {} px = {cell_m} m",
            job.params.cell_m,
            grid.pixel_size_m(),
            plan.rule.block_px
        );
    }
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
    let n_tiles = plan.tile_count(grid.width, grid.height, tile);
    let pb = crate::clearsight_cli::progress::bar(n_tiles as u64, "DSM tiles", quiet);
    let stats = terrain::run(&mut reader, &mut writer, &plan, tile, &mut |done, _| {
        pb.set_position(done as u64)
    })?;
    pb.finish_and_clear();
    if stats.valid_cells == 0 {
        return Err(Error::NoValidData {
            path: job.dsm.clone(),
            what: format!(
                "no cell has {:.0} % valid pixels (nodata value: {}); a sparse LiDAR raster needs its gaps filled first (e.g. `gdal_fillnodata.py`) or a lower --min-valid (e.g. 0.1)",
                job.params.min_valid_frac * 100.0,
                reader.nodata().map_or("none declared".to_string(), |v| v.to_string())
            ),
        }
        .into());
    }
    check_heights(&job.dsm, reader.vertical_unit(), job.z_unit, &stats, &grid)?;
    let files = writer.close()?;
    Ok((plan, files, warnings))
}

/// The warnings about the pixel `gsd_m` of `dsm` for the object `classes`; a refusal,
/// naming the DSM, the figures and the fixes, when the map would be meaningless for
/// one of them and `allow` (`--allow-coarse-gsd`) is not given.
///
/// # Errors
/// A pixel coarser than an object is tall, without `--allow-coarse-gsd`.
pub fn check_gsd(
    dsm: &Path,
    classes: &[clearsight::model::ObjectClass],
    gsd_m: f64,
    allow: bool,
) -> anyhow::Result<Vec<String>> {
    use clearsight::terrain::gsd;
    let notes = gsd::check(gsd_m, classes.iter().map(|c| (c.name.as_str(), c.height_m)));
    let meaningless: Vec<String> = notes
        .iter()
        .filter(|n| n.meaningless)
        .map(|n| n.sentence(gsd_m))
        .collect();
    if !meaningless.is_empty() && !allow {
        anyhow::bail!(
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
) -> clearsight::Result<()> {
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
fn check_scale(p: &DetectabilityParams, grid: &Grid) -> clearsight::Result<()> {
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
