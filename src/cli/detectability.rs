//! `clearsight detectability`: DSM → cell raster of Hv, Fcover and detectability. The
//! work is [`clearsight::terrain::job`]'s; this file asks for it and records the outputs.

use std::path::{Path, PathBuf};

use clearsight::io::atomic::NewFolders;
use clearsight::io::evidence::provenance::Prehash;
use clearsight::io::raster::DsmReader;
use clearsight::io::styles::{sidecar_path, stage_sidecar};
use clearsight::io::targets::check_targets;
use clearsight::style::raster::{band_style, BandRamp};
use clearsight::terrain::job::{
    classes, execute, output_folders, reference_band, vegetation_height_style, Executed, Job,
    Method,
};
use clearsight::units::{Length, ZUnit};

use super::bundle::Bundle;
use super::how::How;
use super::progress::Shown;

/// Arguments of `clearsight detectability`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The DSM (GeoTIFF or any GDAL raster in a metric CRS).
    pub dsm: PathBuf,
    /// Recall model (TOML): its classes give the bands (height and curve each).
    #[arg(help_heading = "Inputs", long)]
    pub model: Option<PathBuf>,
    /// DSM band to read.
    #[arg(help_heading = "Inputs", long, default_value_t = 1)]
    pub band: usize,
    /// Object height Ho (metres, or with a unit: 2cm, 20mm); repeat for several. Default 2, 4, 6, 8 cm
    /// (without --model). Uses the paper's recall curve.
    #[arg(
        help_heading = "Method",
        long = "object-height",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub object_heights: Vec<Length>,
    /// Method parameters.
    #[command(flatten, next_help_heading = "Method")]
    pub terrain: TerrainArgs,
    /// Output GeoTIFF (cell resolution).
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
    /// Also write the full-resolution vegetation height (DSM high-pass) here.
    #[arg(
        help_heading = "Outputs",
        long = "vegetation-height",
        value_name = "TIF"
    )]
    pub vegetation_height: Option<PathBuf>,
    /// Print, on stderr, the thread time of each stage (decode, blur, quantile, cover
    /// counts, write, hash) in seconds and nanoseconds per DSM pixel.
    #[arg(help_heading = "Outputs", long)]
    pub timings: bool,
}

/// The detectability method's parameters (shared by `detectability` and `report --dsm`).
#[derive(Debug, Clone, clap::Args)]
pub struct TerrainArgs {
    /// Gaussian σ of the high-pass.
    #[arg(long, default_value = "0.125m", value_name = "LENGTH")]
    pub sigma: Length,
    /// Cell side.
    #[arg(long, default_value = "0.5m", value_name = "LENGTH")]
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
    /// Use the exact truncated Gaussian kernel (cost grows with σ) instead of the fast one
    /// (a blur on a coarser grid, or Deriche's recursive filter below 24 px: constant
    /// cost; Hv within a fraction of a millimetre of the exact one).
    #[arg(long = "exact-gaussian")]
    pub exact_gaussian: bool,
    /// The unit the DSM's heights are in (m, cm, mm, ft, us-ft): overrides the band's
    /// unit tag and the CRS's vertical unit, when they are missing or wrong.
    #[arg(long = "z-unit", value_name = "UNIT")]
    pub z_unit: Option<ZUnit>,
    /// Make the map even when the DSM's pixel is coarser than an object is tall (its
    /// foliar cover then counts height noise; see "GSD" in docs/commands.md). Warned about.
    #[arg(long = "allow-coarse-gsd")]
    pub allow_coarse_gsd: bool,
}

impl TerrainArgs {
    /// The method's settings these flags ask for.
    pub fn method(&self) -> Method {
        Method {
            sigma: self.sigma,
            cell: self.cell,
            quantile: self.quantile,
            min_valid: self.min_valid,
            tile_cells: self.tile_cells,
            exact_gaussian: self.exact_gaussian,
            z_unit: self.z_unit,
            allow_coarse_gsd: self.allow_coarse_gsd,
        }
    }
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
    let job = Job::new(
        (a.dsm, a.band),
        a.output,
        a.vegetation_height,
        &a.terrain.method(),
        &model,
    );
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
    let executed = execute(&job, &mut Shown::new(how.quiet))?;
    let (title, warnings) = record(
        &job,
        &default_class,
        &inputs,
        &mut hashes,
        &manifest,
        executed,
    )?;
    folders.into_iter().for_each(NewFolders::keep);
    if a.timings {
        print_timings(&job.dsm, job.band, started.elapsed())?;
    }
    if !how.quiet {
        eprintln!(
            "wrote {} ({title}) and {}",
            job.output.display(),
            manifest.display()
        );
    }
    super::print_warnings(&warnings, how.quiet, None);
    Ok(())
}

/// Records the inputs and the staged outputs in the manifest, stages the styles and
/// commits them all. Returns what the raster holds, in words, and the run's warnings.
fn record(
    job: &Job,
    default_class: &str,
    inputs: &[(&str, &Path)],
    hashes: &mut Prehash,
    manifest: &Path,
    (plan, files, warnings): Executed,
) -> anyhow::Result<(String, Vec<String>)> {
    let mut bundle = Bundle::new(
        manifest.to_path_buf(),
        serde_json::to_value(job.manifest_parameters(&plan))?,
    );
    for (role, path) in inputs {
        bundle.input_from(
            role.trim_start_matches("the ").trim_start_matches("--"),
            path,
            hashes,
        )?;
    }
    let mut files = files.into_iter();
    bundle.output("detectability", files.next().expect("the cell raster"))?;
    let band = reference_band(&plan, default_class);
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
    let said = format!(
        "{} bands: {}; its QGIS style, showing {title}: {}",
        plan.band_names().len(),
        plan.band_names().join(", "),
        sidecar_path(&job.output).display(),
    );
    Ok((said, warnings))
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
