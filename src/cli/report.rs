//! `clearsight report`: detections × detectability → what was missed, per zone, as an
//! HTML evidence report, GeoJSON layers and summary.json. The flags become a
//! [`ReportRequest`]; [`clearsight::report::run()`] does the work.

use std::path::PathBuf;

use clearsight::progress::Progress;
use clearsight::report::run::{
    DetectionSource, DsmMap, Host, InputCrs, Layout, MapSource, OutputCrs, ReportOutputs,
    ReportRequest, Weighing, ZoneSource,
};
use clearsight::survey::remaining::{DensityGamma, RankBy};
use clearsight::units::Length;

use super::detectability::TerrainArgs;
use super::how::How;
use super::import::DetectorArgs;
use super::progress::Shown;
use super::sign::SignArgs;

/// Arguments of `clearsight report`.
#[derive(Debug, clap::Args)]
#[command(
    override_usage = "clearsight report (--detections <DETECTIONS> | --yolo <LABELS_DIR> --images <DIR> | --coco <RESULTS.json> --coco-images <INSTANCES.json> --images <DIR>) (--dsm <DSM> | --detectability <DETECTABILITY> | --odm <DIR>) --output <OUTPUT> [OPTIONS]"
)]
pub struct Args {
    /// Detector output: GeoJSON (Polygon boxes or Points; score/confidence, class/label),
    /// CSV or any OGR source; or pixel boxes on tiles with --yolo / --coco.
    #[arg(help_heading = "Inputs", long, required_unless_present_any = ["yolo", "coco"], conflicts_with_all = ["yolo", "coco"])]
    pub detections: Option<PathBuf>,
    /// Pixel-space detector outputs on image tiles, imported as `clearsight import` does.
    #[command(flatten, next_help_heading = "Inputs")]
    pub detector: DetectorArgs,
    /// A detectability raster made earlier (`clearsight detectability`), or any 0–1 raster with --band.
    #[arg(help_heading = "Inputs", long, required_unless_present_any = ["dsm", "odm"], conflicts_with_all = ["dsm", "odm"])]
    pub detectability: Option<PathBuf>,
    /// A DSM: the detectability map is computed now and kept in the output folder.
    #[arg(help_heading = "Inputs", long, conflicts_with = "odm")]
    pub dsm: Option<PathBuf>,
    /// An OpenDroneMap / WebODM project folder: its odm_dem/dsm.tif as --dsm and its
    /// odm_orthophoto/odm_orthophoto.tif as --ortho (unless --ortho is given).
    #[arg(help_heading = "Inputs", long, value_name = "DIR")]
    pub odm: Option<PathBuf>,
    /// Use this band of --detectability for every class (values 0–1).
    #[arg(help_heading = "Inputs", long)]
    pub band: Option<usize>,
    /// Zones (GeoJSON polygons with a `name`).
    #[arg(help_heading = "Inputs", long, conflicts_with = "grid")]
    pub zones: Option<PathBuf>,
    /// Or a regular grid of square zones of this side (default when no --zones: 10 m).
    #[arg(help_heading = "Inputs", long, value_name = "LENGTH")]
    pub grid: Option<Length>,
    /// Validated reference items (GeoJSON or CSV), for the QA section.
    #[arg(help_heading = "Inputs", long)]
    pub truth: Option<PathBuf>,
    /// Recall model (TOML); default: the raster's band metadata, else the paper's curve.
    #[arg(help_heading = "Inputs", long)]
    pub model: Option<PathBuf>,
    /// Detections scoring below this are counted but not used.
    #[arg(help_heading = "Method", long = "min-score", default_value_t = 0.25)]
    pub min_score: f64,
    /// Floor on each detection's detectability in the Horvitz–Thompson estimate.
    #[arg(
        help_heading = "Method",
        long = "min-detectability",
        default_value_t = 0.05
    )]
    pub min_detectability: f64,
    /// Rank zones by expected remaining per hectare (clearing costs area), expected
    /// remaining, or the probability that at least one remains; ties by the upper end of
    /// the 95 % interval.
    #[arg(help_heading = "Method", long = "rank-by", default_value = "remaining-per-ha", value_parser = ["remaining-per-ha", "remaining", "p-any"])]
    pub rank_by: String,
    /// Trust the map as it is: weigh the finds by the map's detectability, with no field
    /// calibration (by default a model without one of its own is calibrated with the
    /// paper's Table 1).
    #[arg(help_heading = "Method", long = "map-as-is")]
    pub map_as_is: bool,
    /// The density of items in contaminated zones from the non-technical survey, as a
    /// range of items per hectare holding 90 % of zones (e.g. 5-200); by default it is
    /// fitted to this site's zones.
    #[arg(
        help_heading = "Method",
        long = "density-prior",
        value_name = "LOW-HIGH"
    )]
    pub density_prior: Option<String>,
    /// With `--density-prior`: the share of zones that hold no item at all (0 to below
    /// 1; by default 0, every zone contaminated at the range's densities).
    #[arg(
        help_heading = "Method",
        long = "density-empty",
        value_name = "SHARE",
        requires = "density_prior"
    )]
    pub density_empty: Option<f64>,
    /// Draws of the field calibration behind every calibrated interval (seeded).
    #[arg(help_heading = "Method", long, default_value_t = clearsight::survey::calibrated::DEFAULT_DRAWS)]
    pub draws: usize,
    /// Run even when the model's field calibration was fitted on maps made with other
    /// settings (cell, σ, --min-valid, object heights, curves) than this report's; the
    /// report then warns of each.
    #[arg(help_heading = "Method", long = "allow-calibration-mismatch")]
    pub allow_calibration_mismatch: bool,
    /// Site name for the report.
    #[arg(help_heading = "Inputs", long)]
    pub site: Option<String>,
    /// CRS of every vector input that declares none (CSV, GeoJSON without a `crs`
    /// member, a Shapefile without .prj), e.g. EPSG:32636; a source's own CRS wins.
    #[arg(help_heading = "Inputs", long = "vector-crs")]
    pub vector_crs: Option<String>,
    /// CRS of the detections file when it declares none (overrides --vector-crs for it).
    #[arg(help_heading = "Inputs", long = "detections-crs")]
    pub detections_crs: Option<String>,
    /// CRS of the zones file when it declares none.
    #[arg(help_heading = "Inputs", long = "zones-crs")]
    pub zones_crs: Option<String>,
    /// CRS of the truth file when it declares none.
    #[arg(help_heading = "Inputs", long = "truth-crs")]
    pub truth_crs: Option<String>,
    /// Write GeoJSON in the raster's CRS (with a legacy `crs` member) instead of WGS84.
    #[arg(help_heading = "Outputs", long = "native-crs")]
    pub native_crs: bool,
    /// Items per rolling window in the field-recall QA.
    #[arg(help_heading = "Method", long, default_value_t = 30)]
    pub window: usize,
    /// Greatest centre distance for a detection to match a reference item.
    #[arg(
        help_heading = "Method",
        long = "match-distance",
        default_value = "0.5m",
        value_name = "LENGTH"
    )]
    pub match_distance: Length,
    /// An orthomosaic (any GDAL raster: RGB(A), grey, 8- or 16-bit) to draw under the
    /// map, in the map's CRS; only the part under the map is read, at map size.
    #[arg(help_heading = "Inputs", long, value_name = "FILE")]
    pub ortho: Option<PathBuf>,
    /// Output folder.
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
    /// Detectability parameters for --dsm.
    #[command(flatten, next_help_heading = "Method")]
    pub terrain: TerrainArgs,
    /// Signing the bundle.
    #[command(flatten, next_help_heading = "Evidence")]
    pub signing: SignArgs,
    /// Write the output folder as a BagIt bag (RFC 8493): the outputs under data/, with
    /// bagit.txt, bag-info.txt and SHA-256 manifests, for archives.
    #[arg(help_heading = "Outputs", long)]
    pub bagit: bool,
    /// Also print the report to report.pdf (A4) with headless Chromium.
    #[arg(help_heading = "Outputs", long)]
    pub pdf: bool,
}

/// Runs `clearsight report`.
///
/// # Errors
/// Bad input (named), I/O failures; nothing half-written.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let request = request(&a, how.force)?;
    let host = Console { quiet: how.quiet };
    let written = clearsight::report::run(&request, &host)?;
    print_written(&written, how.quiet);
    super::print_warnings(
        &written.warnings,
        how.quiet,
        Some("summary.json and report.html"),
    );
    super::free_at_exit(written);
    Ok(())
}

/// The request the flags make.
///
/// # Errors
/// A bad option value, an ODM project without a DSM, an unusable key.
pub fn request(a: &Args, force: bool) -> anyhow::Result<ReportRequest> {
    let (mut dsm, mut ortho) = (a.dsm.clone(), a.ortho.clone());
    if let Some(dir) = &a.odm {
        let project = clearsight::io::raster::project::odm_project(dir)?;
        dsm = Some(project.dsm);
        ortho = ortho.or(project.ortho);
    }
    let detections = match (&a.detections, a.detector.request()?) {
        (Some(d), _) => DetectionSource::File(d.clone()),
        (None, Some(r)) => DetectionSource::Import(r),
        (None, None) => anyhow::bail!("give --detections FILE, or --yolo / --coco with --images"),
    };
    let map = match (dsm, &a.detectability) {
        (Some(dsm), _) => MapSource::Dsm(DsmMap {
            dsm,
            project: a.odm.clone(),
            method: a.terrain.method(),
        }),
        (None, Some(d)) => MapSource::Raster(d.clone()),
        (None, None) => anyhow::bail!("give --detectability RASTER or --dsm DSM"),
    };
    let mut r = ReportRequest::new(detections, map, a.output.clone());
    r.signing = a.signing.signing()?;
    r.band = a.band;
    r.zones = match &a.zones {
        Some(z) => ZoneSource::File(z.clone()),
        None => ZoneSource::Grid(a.grid),
    };
    r.truth.clone_from(&a.truth);
    r.model.clone_from(&a.model);
    (r.min_score, r.min_detectability) = (a.min_score, a.min_detectability);
    r.rank_by = a.rank_by.parse::<RankBy>().map_err(anyhow::Error::msg)?;
    r.weighing = match a.map_as_is {
        true => Weighing::MapAsIs,
        false => Weighing::Calibrated,
    };
    r.density_prior = (a.density_prior.as_deref())
        .map(|text| DensityGamma::parse_prior(text, a.density_empty))
        .transpose()
        .map_err(anyhow::Error::msg)?;
    r.draws = a.draws;
    r.allow_calibration_mismatch = a.allow_calibration_mismatch;
    r.site.clone_from(&a.site);
    r.input_crs = InputCrs {
        vector: a.vector_crs.clone(),
        detections: a.detections_crs.clone(),
        zones: a.zones_crs.clone(),
        truth: a.truth_crs.clone(),
    };
    r.output_crs = match a.native_crs {
        true => OutputCrs::Native,
        false => OutputCrs::Wgs84,
    };
    (r.window, r.match_distance) = (a.window, a.match_distance);
    r.ortho = ortho;
    r.layout = match a.bagit {
        true => Layout::BagIt,
        false => Layout::Plain,
    };
    (r.pdf, r.force) = (a.pdf, force);
    Ok(r)
}

/// The terminal's side of a report: progress lines and the map's progress bar on
/// stderr, unless `quiet`.
struct Console {
    quiet: bool,
}

impl Host for Console {
    fn progress(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    fn map_progress(&self) -> Box<dyn Progress + '_> {
        Box::new(Shown::new(self.quiet))
    }
}

/// Says what was written and removed, and where to look.
fn print_written(w: &ReportOutputs, quiet: bool) {
    if quiet {
        return;
    }
    eprintln!("wrote {}: {}", w.folder.display(), w.files.join(", "));
    if !w.removed.is_empty() {
        eprintln!(
            "removed the earlier run's {}, which this run does not write",
            w.removed.join(", ")
        );
    }
    eprintln!("open {}", w.report().display());
}
