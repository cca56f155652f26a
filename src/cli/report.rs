//! `clearsight report`: detections × detectability → what was missed, per zone, as an
//! HTML evidence report, GeoJSON layers and summary.json.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use clearsight::geometry::grid::Grid;
use clearsight::geometry::items::{grid_zones, Item, Zone};
use clearsight::import::ImportStats;
use clearsight::io::atomic::{NewFolders, PendingFile};
use clearsight::io::raster::ortho::check_crs;
use clearsight::io::raster::{open_raster, read_all_bands, BandData};
use clearsight::io::targets::check_targets;
use clearsight::io::vector::detector_output::{
    detection_features, import_detections, ImportRequest,
};
use clearsight::io::vector::features::{
    items_in_crs, read_items, read_zones, ReadNotes, ReadOptions,
};
use clearsight::io::vector::ogr::Source;
use clearsight::io::vector::spatial_ref;
use clearsight::model::RecallModel;
use clearsight::report::map::MAX_MARKERS;
use clearsight::report::page::MapBackdrop;
use clearsight::survey::calibrated::FieldModel;
use clearsight::survey::field_qa::field_qa;
use clearsight::survey::matching::MatchParams;
use clearsight::survey::qa::QaParams;
use clearsight::survey::remaining::{DensityGamma, Hyper, RankBy};
use clearsight::survey::site::CalibrationSource;
use clearsight::survey::site::{analyse, ClassLayer, Layers, SiteAnalysis, SiteParams};
use clearsight::survey::zone::EstimateParams;
use clearsight::terrain::surroundings::neighbour_median;
use clearsight::units::Length;

use super::detectability::{execute, reference_band, Job, TerrainArgs};
use super::how::How;
use super::import::DetectorArgs;
use super::sign::SignArgs;

mod backdrop;
mod layers;
mod placement;
mod settings;
mod stale;
mod write;
use backdrop::backdrop;
use layers::{class_layers, model_from_bands};
use write::{write_outputs, Staged};

/// Arguments of `clearsight report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Detector output: GeoJSON (Polygon boxes or Points; score/confidence, class/label),
    /// CSV or any OGR source; or pixel boxes on tiles with --yolo / --coco.
    #[arg(long, required_unless_present_any = ["yolo", "coco"], conflicts_with_all = ["yolo", "coco"])]
    pub detections: Option<PathBuf>,
    /// Pixel-space detector outputs on image tiles, imported as `clearsight import` does.
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// A detectability raster made earlier (`clearsight detectability`), or any 0–1 raster with --band.
    #[arg(long, required_unless_present_any = ["dsm", "odm"], conflicts_with_all = ["dsm", "odm"])]
    pub detectability: Option<PathBuf>,
    /// A DSM: the detectability map is computed now and kept in the output folder.
    #[arg(long, conflicts_with = "odm")]
    pub dsm: Option<PathBuf>,
    /// An OpenDroneMap / WebODM project folder: its odm_dem/dsm.tif as --dsm and its
    /// odm_orthophoto/odm_orthophoto.tif as --ortho (unless --ortho is given).
    #[arg(long, value_name = "DIR")]
    pub odm: Option<PathBuf>,
    /// Use this band of --detectability for every class (values 0–1).
    #[arg(long)]
    pub band: Option<usize>,
    /// Zones (GeoJSON polygons with a `name`).
    #[arg(long, conflicts_with = "grid")]
    pub zones: Option<PathBuf>,
    /// Or a regular grid of square zones of this side (default when no --zones: 10 m).
    #[arg(long, value_name = "LENGTH")]
    pub grid: Option<Length>,
    /// Validated reference items (GeoJSON or CSV), for the QA section.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Recall model (TOML); default: the raster's band metadata, else the paper's curve.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Detections scoring below this are counted but not used.
    #[arg(long = "min-score", default_value_t = 0.25)]
    pub min_score: f64,
    /// Floor on each detection's detectability in the Horvitz–Thompson estimate.
    #[arg(long = "min-detectability", default_value_t = 0.05)]
    pub min_detectability: f64,
    /// Rank zones by expected remaining per hectare (clearing costs area), expected
    /// remaining, or the probability that at least one remains; ties by the upper end of
    /// the 95 % interval.
    #[arg(long = "rank-by", default_value = "remaining-per-ha", value_parser = ["remaining-per-ha", "remaining", "p-any"])]
    pub rank_by: String,
    /// Trust the map as it is: weigh the finds by the map's detectability, with no field
    /// calibration (by default a model without one of its own is calibrated with the
    /// paper's Table 1).
    #[arg(long = "map-as-is")]
    pub map_as_is: bool,
    /// The density of items in contaminated zones from the non-technical survey, as a
    /// range of items per hectare holding 90 % of zones (e.g. 5-200); by default it is
    /// fitted to this site's zones.
    #[arg(long = "density-prior", value_name = "LOW-HIGH")]
    pub density_prior: Option<String>,
    /// Draws of the field calibration behind every calibrated interval (seeded).
    #[arg(long, default_value_t = clearsight::survey::calibrated::DEFAULT_DRAWS)]
    pub draws: usize,
    /// Run even when the model's field calibration was fitted on maps made with other
    /// settings (cell, σ, --min-valid, object heights, curves) than this report's; the
    /// report then warns of each.
    #[arg(long = "allow-calibration-mismatch")]
    pub allow_calibration_mismatch: bool,
    /// Site name for the report.
    #[arg(long)]
    pub site: Option<String>,
    /// CRS of every vector input that declares none (CSV, GeoJSON without a `crs`
    /// member, a Shapefile without .prj), e.g. EPSG:32636; a source's own CRS wins.
    #[arg(long = "vector-crs")]
    pub vector_crs: Option<String>,
    /// CRS of the detections file when it declares none (overrides --vector-crs for it).
    #[arg(long = "detections-crs")]
    pub detections_crs: Option<String>,
    /// CRS of the zones file when it declares none.
    #[arg(long = "zones-crs")]
    pub zones_crs: Option<String>,
    /// CRS of the truth file when it declares none.
    #[arg(long = "truth-crs")]
    pub truth_crs: Option<String>,
    /// Write GeoJSON in the raster's CRS (with a legacy `crs` member) instead of WGS84.
    #[arg(long = "native-crs")]
    pub native_crs: bool,
    /// Items per rolling window in the field-recall QA.
    #[arg(long, default_value_t = 30)]
    pub window: usize,
    /// Greatest centre distance for a detection to match a reference item.
    #[arg(long = "match-distance", default_value = "0.5", value_name = "LENGTH")]
    pub match_distance: Length,
    /// An orthomosaic (any GDAL raster: RGB(A), grey, 8- or 16-bit) to draw under the
    /// map, in the map's CRS; only the part under the map is read, at map size.
    #[arg(long, value_name = "FILE")]
    pub ortho: Option<PathBuf>,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Detectability parameters for --dsm.
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// Signing the bundle.
    #[command(flatten)]
    pub signing: SignArgs,
    /// Write the output folder as a BagIt bag (RFC 8493): the outputs under data/, with
    /// bagit.txt, bag-info.txt and SHA-256 manifests, for archives.
    #[arg(long)]
    pub bagit: bool,
    /// Also print the report to report.pdf (A4) with headless Chromium.
    #[arg(long)]
    pub pdf: bool,
    /// The bag's root with --bagit (the outputs then go to its data/).
    #[arg(skip)]
    pub bag_root: Option<PathBuf>,
}

/// Everything read from the inputs.
struct Inputs {
    grid: Grid,
    bands: Vec<BandData>,
    model: RecallModel,
    detections: Vec<Item>,
    zones: Vec<Zone>,
    truth: Option<Vec<Item>>,
    warnings: Vec<String>,
    files: Vec<(String, PathBuf)>,
    crs_notes: Vec<(String, String)>,
    /// What an import of pixel boxes read and merged (with --yolo / --coco).
    import: Option<clearsight::import::ImportStats>,
    /// What the map draws under and around the analysis (`--ortho`, the CRS).
    backdrop: MapBackdrop,
    /// Outputs already made (the detectability raster with --dsm), not yet committed.
    staged: std::cell::RefCell<Vec<PendingFile>>,
    /// With --dsm, the band of the reference class's detectability in the raster made
    /// (from 1), which its `.qml` shows.
    made_band: Option<usize>,
    /// The settings of the map (cell, σ, valid share, classes).
    map_settings: clearsight::field::settings::MapSettings,
}

/// Runs `clearsight report`.
///
/// # Errors
/// Bad input (named), I/O failures; nothing half-written.
pub fn run(mut a: Args, how: How) -> anyhow::Result<()> {
    let quiet = how.quiet;
    if let Some(dir) = &a.odm {
        let project = clearsight::io::raster::project::odm_project(dir)?;
        a.dsm = Some(project.dsm);
        a.ortho = a.ortho.take().or(project.ortho);
    }
    if a.bagit {
        a.bag_root = Some(a.output.clone());
        a.output = a.output.join("data");
    }
    if !(0.0..=1.0).contains(&a.min_score) {
        bail!("--min-score {}: give a score threshold in 0–1", a.min_score);
    }
    if !(a.min_detectability > 0.0 && a.min_detectability <= 1.0) {
        bail!(
            "--min-detectability {}: give a floor in (0, 1], e.g. 0.05",
            a.min_detectability
        );
    }
    a.signing.key()?;
    if a.pdf {
        clearsight::io::evidence::pdf::find_chromium(&a.output.join("report.pdf"))?;
    }
    let outputs = output_names(&a);
    let mut targets: Vec<PathBuf> = outputs.iter().map(|n| a.output.join(n)).collect();
    if a.bag_root.is_some() && a.output.is_dir() {
        // A file of an earlier bag that this run does not write would stay in data/,
        // outside the new manifests: the bag would not validate.
        let stale: Vec<String> = std::fs::read_dir(&a.output)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| !outputs.iter().any(|o| o == n))
            // An earlier report's own file that this run does not rewrite goes with --force.
            .filter(|n| !(how.force && stale::may_write(n)))
            .collect();
        if !stale.is_empty() {
            bail!(
                "{}: holds files this report would not rewrite ({}); give --bagit a new folder, or remove them, so that the bag lists exactly its payload",
                a.output.display(),
                stale.join(", ")
            );
        }
    }
    if let Some(root) = &a.bag_root {
        targets.extend(
            clearsight::io::evidence::bagit::TAG_FILES
                .iter()
                .map(|n| root.join(n)),
        );
    }
    check_targets(
        &input_files(&a),
        &targets.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        how.force,
    )?;
    let folders = NewFolders::create(&a.output)
        .with_context(|| format!("cannot create output folder {}", a.output.display()))?;
    let mut inputs = read_inputs(&a, quiet)?;
    let (layers_owned, band_notes) = class_layers(&a, &inputs.model, &mut inputs.bands)?;
    let inputs = inputs;
    let calibration_notes = settings::check_calibration(
        &inputs.model,
        a.model.as_deref(),
        &inputs.map_settings,
        a.allow_calibration_mismatch,
    )?;
    let reference = layers_owned
        .iter()
        .position(|(c, _, _)| c.name == inputs.model.default_class)
        .unwrap_or(0);
    let hv = inputs.bands.iter().find(|b| b.description == "hv_m");
    if a.draws < 1000 {
        bail!(
            "--draws {}: give at least 1000 draws (the default is {})",
            a.draws,
            clearsight::survey::calibrated::DEFAULT_DRAWS
        );
    }
    let (own, source) = match (&inputs.model.field_calibration, a.map_as_is) {
        (_, true) => (None, CalibrationSource::MapAsIs),
        (Some(c), false) => (Some(c), CalibrationSource::Field),
        (None, false) => (None, CalibrationSource::Table1),
    };
    let table1 = match source {
        CalibrationSource::Table1 => Some(
            clearsight::field::table1::calibration(&inputs.model.default_class, hv.is_some())
                .context("fitting the default calibration to the paper's Table 1")?,
        ),
        _ => None,
    };
    let field = own.or(table1.as_ref()).map(|c| FieldModel::new(c, a.draws));
    if own.is_some() && hv.is_none() && own.is_some_and(|c| c.method.uses_hv()) {
        bail!("the model's field calibration uses Hv, but the detectability raster has no hv_m band: make the raster with `clearsight detectability`, or give the DSM with --dsm");
    }
    let hv_around = hv.map(|b| neighbour_median(b.values.view()));
    let layers = Layers {
        grid: &inputs.grid,
        classes: layers_owned
            .iter()
            .map(|(c, d, f)| ClassLayer {
                class: c.clone(),
                detectability: inputs.bands[*d].values.view(),
                fcover: f.map(|i| inputs.bands[i].values.view()),
            })
            .collect(),
        reference,
        hv: hv.map(|b| b.values.view()),
        hv_around: hv_around.as_ref().map(|a| a.view()),
        field: field.as_ref(),
    };
    let rank_by: RankBy = a.rank_by.parse().map_err(anyhow::Error::msg)?;
    let density = match &a.density_prior {
        None => Hyper::EmpiricalBayes(Default::default()),
        Some(text) => Hyper::Given(density_prior(text)?),
    };
    let params = SiteParams {
        min_score: a.min_score,
        estimate: EstimateParams {
            min_detectability: a.min_detectability,
            ..Default::default()
        },
        rank_by,
        density,
        calibration: source,
    };
    let analysis = analyse(&layers, &inputs.detections, &inputs.zones, &params)
        .map_err(|e| placement::explain(e, &a, &inputs.grid, &inputs.zones, &inputs.detections))?;
    let reference_name = layers.classes[reference].class.name.clone();
    let mut warnings = inputs.warnings.clone();
    warnings.extend(band_notes);
    let places = placement::where_outside(&analysis, &inputs.zones, &inputs.grid);
    warnings.extend(analysis_warnings(
        &analysis,
        &reference_name,
        &params,
        places,
    ));
    if let Some(c) = &inputs.model.field_calibration {
        warnings.extend(c.warnings.iter().map(|w| format!("field calibration: {w}")));
    }
    warnings.extend(calibration_notes);
    let markers = inputs.detections.len() + inputs.truth.as_ref().map_or(0, Vec::len);
    if markers > MAX_MARKERS {
        warnings.push(format!(
            "the map draws an evenly spaced {} of {markers} markers so that it stays readable; every detection is in detections.geojson and counted in the figures",
            markers.div_ceil(markers.div_ceil(MAX_MARKERS))
        ));
    }
    let qa = match &inputs.truth {
        Some(t) => {
            if a.window == 0 {
                bail!("--window 0: give the number of reference items per rolling window, e.g. 30");
            }
            let mp = MatchParams {
                tolerance_m: a.match_distance.metres(),
                metres_per_unit: inputs.grid.metres_per_unit,
                ..Default::default()
            };
            let q = field_qa(
                &layers,
                &analysis,
                t,
                &mp,
                &QaParams {
                    window: a.window,
                    n_bins: 10,
                },
            );
            if q.outside_raster > 0 {
                warnings.push(format!("{} reference items lie outside the raster and are left out of matching and recall (listed with status outside_raster in truth.geojson)", q.outside_raster));
            }
            if analysis.outside.is_some() {
                let index = clearsight::geometry::join::ZoneIndex::new(&inputs.zones);
                let (mut all, mut missed) = (0, 0);
                for t in q
                    .truth
                    .iter()
                    .filter(|t| t.status == clearsight::survey::field_qa::TruthStatus::Used)
                {
                    let (x, y) = t.item.footprint.centre();
                    if index.zones_at(x, y).is_empty() {
                        all += 1;
                        missed += usize::from(!t.found);
                    }
                }
                if all > 0 {
                    warnings.push(format!("{all} reference items lie outside every zone ({missed} of them missed): they are in the 'outside zones' row and the site's figures, not in any zone's"));
                }
            }
            for (class, n) in &q.unknown_classes {
                warnings.push(format!("{n} reference items of class '{class}', which the model does not know, are predicted with the {reference_name} detectability"));
            }
            if q.field.rolling.is_none() {
                warnings.push(format!("only {} reference items with a prediction: fewer than the rolling window of {}, so no rolling curve", q.field.n_items, a.window));
            }
            Some(q)
        }
        None => None,
    };
    let staged = Staged {
        inputs: &inputs,
        layers: &layers,
        analysis: &analysis,
        qa: qa.as_ref(),
        params: &params,
        warnings: &warnings,
    };
    write_outputs(&a, staged)?;
    folders.keep();
    let removed = match how.force {
        true => stale::remove_stale(&a.output, a.bag_root.as_deref(), &outputs)?,
        false => vec![],
    };
    if !quiet {
        eprintln!("wrote {}: {}", a.output.display(), outputs.join(", "));
        if !removed.is_empty() {
            eprintln!(
                "removed the earlier run's {}, which this run does not write",
                removed.join(", ")
            );
        }
        eprintln!("open {}", a.output.join("report.html").display());
    }
    super::print_warnings(&warnings, quiet, Some("summary.json and report.html"));
    // Every output is committed: no staged file is left for a drop to remove.
    debug_assert!(inputs.staged.borrow().is_empty());
    super::free_at_exit((inputs, analysis, qa, hv_around));
    Ok(())
}

/// The files `report` writes in OUT_DIR.
fn output_names(a: &Args) -> Vec<&'static str> {
    let mut v = vec![
        "report.html",
        "summary.json",
        "zones.geojson",
        "zones.csv",
        "detections.geojson",
        "report.gpkg",
    ];
    if a.truth.is_some() {
        v.push("truth.geojson");
    }
    if a.dsm.is_some() {
        v.push("detectability.tif");
        v.push("detectability.qml");
    }
    v.push("report.qgz");
    if a.pdf {
        v.push("report.pdf");
    }
    v.push("manifest.json");
    if a.signing.sign.is_some() {
        v.push("manifest.json.minisig");
    }
    v
}

/// Every input file, with the option that names it.
fn input_files(a: &Args) -> Vec<(&'static str, &Path)> {
    fn opt<'a>(role: &'static str, p: &'a Option<PathBuf>) -> Option<(&'static str, &'a Path)> {
        p.as_deref().map(|p| (role, p))
    }
    opt("--detections", &a.detections)
        .into_iter()
        .chain(a.detector.paths())
        .chain(opt("--detectability", &a.detectability))
        .chain(opt("--dsm", &a.dsm))
        .chain(opt("--odm", &a.odm))
        .chain(opt("--zones", &a.zones))
        .chain(opt("--truth", &a.truth))
        .chain(opt("--model", &a.model))
        .chain(opt("--sign", &a.signing.sign))
        .chain(opt("--ortho", &a.ortho))
        .collect()
}

fn read_inputs(a: &Args, quiet: bool) -> anyhow::Result<Inputs> {
    let mut files = a
        .detections
        .as_ref()
        .map(|d| source_files("detections", d))
        .unwrap_or_default();
    let import_req = a.detector.request()?;
    let user_model = a.model.as_deref().map(RecallModel::from_file).transpose()?;
    let mut staged = Vec::new();
    let mut dsm_notes = Vec::new();
    let mut made_band = None;
    if let (Some(o), Some(r)) = (&a.ortho, a.dsm.as_ref().or(a.detectability.as_ref())) {
        // Before the detectability map is computed from --dsm: refuse early.
        check_crs(
            o,
            &clearsight::io::raster::raster_crs_wkt(r, &open_raster(r)?),
        )?;
    }
    let raster = match (&a.dsm, &a.detectability) {
        (Some(dsm), _) => {
            files.push(("dsm".into(), dsm.clone()));
            let model = user_model.clone().unwrap_or_default();
            let out = a.output.join("detectability.tif");
            let job = Job {
                dsm: dsm.clone(),
                band: 1,
                output: out.clone(),
                vegetation_height: None,
                params: a.terrain.params(model.classes.clone()),
                detector: model.detector.clone(),
                tile_cells: a.terrain.tile_cells,
                z_unit: a.terrain.z_unit,
                allow_coarse_gsd: a.terrain.allow_coarse_gsd,
            };
            let (plan, files, notes) = execute(&job, quiet)
                .with_context(|| format!("computing detectability from {}", dsm.display()))?;
            made_band = Some(reference_band(&plan, &model.default_class));
            staged = files;
            dsm_notes = notes;
            staged[0].path().to_path_buf()
        }
        (None, Some(d)) => {
            files.push(("detectability".into(), d.clone()));
            d.clone()
        }
        (None, None) => bail!("give --detectability RASTER or --dsm DSM"),
    };
    let bands = read_all_bands(&raster)?;
    let grid = bands[0].grid.clone();
    let model = match user_model {
        Some(m) => m,
        None => model_from_bands(&bands).unwrap_or_default(),
    };
    if let Some(m) = &a.model {
        files.push(("model".into(), m.clone()));
    }
    let srs = spatial_ref(&grid.crs_wkt, &format!("{}: CRS", raster.display()))?;
    let vector_crs = a.vector_crs.as_deref();
    let (dcrs, zcrs, tcrs) = (
        a.detections_crs.as_deref(),
        a.zones_crs.as_deref(),
        a.truth_crs.as_deref(),
    );
    // Zones and truth are read on a thread of their own while the detections are read
    // here; errors, notes and files keep the order detections, zones, truth.
    let (read_dets, others) = std::thread::scope(|scope| {
        let others = scope.spawn(|| read_zones_and_truth(a, &grid, zcrs, tcrs));
        let dopts = ReadOptions::new(&srs, "--detections-crs", dcrs, vector_crs);
        let read_dets = read_detections(a, import_req.as_ref(), dopts, &mut files, quiet);
        let others = others
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (read_dets, others)
    });
    let (detections, dn, import) = read_dets?;
    let mut warnings = dsm_notes;
    warnings.extend(dn.warnings);
    let mut crs_notes = vec![("detections".to_string(), dn.crs)];
    let (zones, truth) = others?;
    for part in [Some(zones.0), truth.0].into_iter().flatten() {
        files.extend(part.files);
        warnings.extend(part.warnings);
        if let Some(note) = part.crs_note {
            crs_notes.push(note);
        }
    }
    let (zones, truth) = (zones.1, truth.1);
    if let Some(o) = &a.ortho {
        files.push(("ortho".into(), o.clone()));
    }
    let backdrop = backdrop(a.ortho.as_deref(), &grid, &srs, &mut warnings)?;
    let map_settings = settings::map_settings(&raster, &grid, &model)?;
    Ok(Inputs {
        map_settings,
        grid,
        bands,
        model,
        detections,
        zones,
        truth,
        warnings,
        files,
        crs_notes,
        import,
        backdrop,
        staged: std::cell::RefCell::new(staged),
        made_band,
    })
}

/// The detections: --detections, or the --yolo / --coco boxes imported (whose files
/// join `files`), in the raster's CRS, with the import's statistics.
fn read_detections(
    a: &Args,
    import_req: Option<&ImportRequest>,
    dopts: ReadOptions,
    files: &mut Vec<(String, PathBuf)>,
    quiet: bool,
) -> anyhow::Result<(Vec<Item>, ReadNotes, Option<ImportStats>)> {
    match (&a.detections, import_req) {
        (Some(d), _) => {
            let (items, notes) = read_items(d, dopts)?;
            Ok((items, notes, None))
        }
        (None, Some(req)) => {
            let imported = import_detections(req)?;
            files.extend(imported.inputs.iter().cloned());
            let features = detection_features(&imported);
            let (items, mut notes) = items_in_crs(
                &features,
                imported.crs.clone(),
                imported.crs_note.clone(),
                &req.images,
                dopts,
            )?;
            notes
                .warnings
                .splice(0..0, imported.warnings.iter().cloned());
            if !quiet {
                eprintln!("{}", imported.stats.sentence());
            }
            Ok((items, notes, Some(imported.stats)))
        }
        (None, None) => bail!("give --detections FILE, or --yolo / --coco with --images"),
    }
}

/// What reading a vector input adds to the report's inputs: its files, warnings and
/// CRS note.
#[derive(Default)]
struct InputNotes {
    files: Vec<(String, PathBuf)>,
    warnings: Vec<String>,
    crs_note: Option<(String, String)>,
}

/// The zones (--zones, or --grid squares) and --truth, in the raster's CRS, with what
/// reading each adds.
type ZonesAndTruth = (
    (InputNotes, Vec<Zone>),
    (Option<InputNotes>, Option<Vec<Item>>),
);

/// Reads --zones (or makes the --grid squares) and --truth in the CRS of `grid`.
fn read_zones_and_truth(
    a: &Args,
    grid: &Grid,
    zcrs: Option<&str>,
    tcrs: Option<&str>,
) -> anyhow::Result<ZonesAndTruth> {
    // A GDAL spatial reference of its own: the caller's cannot cross threads.
    let srs = spatial_ref(&grid.crs_wkt, "raster CRS")?;
    let vector_crs = a.vector_crs.as_deref();
    let mut zone_notes = InputNotes::default();
    let mut truth_notes = None;
    let zones = match &a.zones {
        Some(z) => {
            let (zones, zn) =
                read_zones(z, ReadOptions::new(&srs, "--zones-crs", zcrs, vector_crs))?;
            zone_notes = InputNotes {
                files: source_files("zones", z),
                warnings: zn.warnings,
                crs_note: Some(("zones".into(), zn.crs)),
            };
            if zones.is_empty() {
                bail!(
                    "{}: no usable zone polygon; give Polygon features, or use --grid 10m",
                    z.display()
                );
            }
            zones
        }
        None => {
            let side = a.grid.map_or(10.0, Length::metres);
            if !(side.is_finite() && side >= grid.pixel_size_m()) {
                bail!(
                    "--grid {side} m: give a zone side of at least one cell ({} m)",
                    grid.pixel_size_m()
                );
            }
            grid_zones(grid.bounds(), side / grid.metres_per_unit)
        }
    };
    let truth = match &a.truth {
        Some(t) => {
            let (items, tn) =
                read_items(t, ReadOptions::new(&srs, "--truth-crs", tcrs, vector_crs))?;
            truth_notes = Some(InputNotes {
                files: source_files("truth", t),
                warnings: tn
                    .warnings
                    .into_iter()
                    .filter(|w| !w.contains("score"))
                    .collect(),
                crs_note: Some(("truth".into(), tn.crs)),
            });
            Some(items)
        }
        None => None,
    };
    Ok(((zone_notes, zones), (truth_notes, truth)))
}

/// The files a vector input reads (a Shapefile's sidecars too), with their roles.
fn source_files(role: &str, arg: &Path) -> Vec<(String, PathBuf)> {
    Source::parse(arg)
        .files()
        .into_iter()
        .enumerate()
        .map(|(i, f)| {
            let r = match (i, f.extension()) {
                (0, _) | (_, None) => role.to_string(),
                (_, Some(e)) => format!("{role} (.{})", e.to_string_lossy()),
            };
            (r, f)
        })
        .collect()
}

/// The analysis's warnings; `(zones, detections)` say where those outside the raster
/// lie ([`placement::where_outside`]).
fn analysis_warnings(
    a: &SiteAnalysis,
    reference: &str,
    p: &SiteParams,
    (zones_at, detections_at): (String, String),
) -> Vec<String> {
    let mut w = Vec::new();
    let c = &a.counts;
    if c.below_min_score > 0 {
        w.push(format!("{} of {} detections score below --min-score {} and are not used (drawn dashed on the map)", c.below_min_score, c.total, p.min_score));
    }
    if c.outside_raster > 0 {
        w.push(format!(
            "{} detections lie outside the detectability raster and are not used{detections_at}",
            c.outside_raster
        ));
    }
    for (class, n) in &c.unknown_classes {
        w.push(format!("{n} detections of class '{class}', which the model does not know, use the {reference} detectability"));
    }
    if c.no_detectability > 0 {
        w.push(format!("{} used detections lie on nodata cells: counted as found, at the Horvitz–Thompson floor of {}", c.no_detectability, p.estimate.min_detectability));
    }
    let partial: Vec<String> = a
        .zones
        .iter()
        .filter_map(|z| {
            let f = z.estimate.imaged_fraction?;
            (f < 0.99).then(|| format!("{} ({:.0} %)", z.name, 100.0 * f))
        })
        .collect();
    if !partial.is_empty() {
        w.push(format!(
            "{} zones were not fully imaged; their unimaged ground counts as detectability 0 (imaged share in brackets): {}",
            partial.len(),
            partial.join(", ")
        ));
    }
    if let Some(o) = a.outside.as_ref().filter(|o| o.estimate.n_found > 0) {
        w.push(format!(
            "{} used detections lie outside every zone ({:.0} m² of the raster is in no zone): they count in the 'outside zones' row and in the site's figures; draw zones over that ground if it is to be cleared",
            o.estimate.n_found, o.estimate.area_m2
        ));
    }
    let floored = a.site.estimate.horvitz_thompson.n_floored;
    if floored > 0 {
        w.push(format!("{floored} detections had detectability below --min-detectability {} and were floored to it", p.estimate.min_detectability));
    }
    if !a.zones_outside.is_empty() {
        w.push(format!(
            "{} zones do not overlap the raster at all and are left out: {}{zones_at}",
            a.zones_outside.len(),
            a.zones_outside.join(", ")
        ));
    }
    w
}

/// `--density-prior LOW-HIGH`: items per hectare holding the central 90 % of the
/// contaminated zones' densities.
fn density_prior(text: &str) -> anyhow::Result<DensityGamma> {
    let bad = || {
        anyhow::anyhow!(
            "--density-prior {text}: give a range of items per hectare as LOW-HIGH, e.g. 5-200 (0 < LOW < HIGH)"
        )
    };
    let (lo, hi) = text.split_once('-').ok_or_else(bad)?;
    let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
    let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
    DensityGamma::from_range_per_ha(lo, hi)
        .map_err(|e| anyhow::anyhow!("--density-prior {text}: {e}"))
}
