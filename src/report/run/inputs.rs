//! Reading the report's inputs: the detectability map (made now from a DSM, or given),
//! the recall model, the detections (a file, an import of pixel boxes, or in memory),
//! the zones and the truth, each in the raster's CRS, with the files read, the CRS
//! notes and the warnings in the order the report records them.

use std::cell::RefCell;
use std::path::{Path, PathBuf};

use crate::error::Context;
use crate::field::settings::MapSettings;
use crate::geometry::grid::Grid;
use crate::geometry::items::{grid_zones, Item, Zone};
use crate::import::ImportStats;
use crate::io::atomic::PendingFile;
use crate::io::raster::ortho::check_crs;
use crate::io::raster::{open_raster, raster_crs_wkt, read_all_bands, BandData};
use crate::io::vector::detector_output::{detection_features, import_detections, ImportRequest};
use crate::io::vector::features::{items_in_crs, read_items, read_zones, ReadNotes, ReadOptions};
use crate::io::vector::ogr::Source;
use crate::io::vector::spatial_ref;
use crate::model::RecallModel;
use crate::report::page::MapBackdrop;
use crate::terrain::job::{execute, reference_band, Job};
use crate::units::Length;
use crate::{Error, Result};

use super::backdrop::backdrop;
use super::host::Host;
use super::layers::model_from_bands;
use super::request::{DetectionSource, DsmMap, MapSource, ReportRequest, ZoneSource};
use super::settings;

/// Everything read from the inputs.
pub(super) struct Inputs {
    pub grid: Grid,
    pub bands: Vec<BandData>,
    pub model: RecallModel,
    pub detections: Vec<Item>,
    pub zones: Vec<Zone>,
    pub truth: Option<Vec<Item>>,
    pub warnings: Vec<String>,
    pub files: Vec<(String, PathBuf)>,
    pub crs_notes: Vec<(String, String)>,
    /// What an import of pixel boxes read and merged (with --yolo / --coco).
    pub import: Option<ImportStats>,
    /// What the map draws under and around the analysis (`--ortho`, the CRS).
    pub backdrop: MapBackdrop,
    /// Outputs already made (the detectability raster with --dsm), not yet committed.
    pub staged: RefCell<Vec<PendingFile>>,
    /// With --dsm, the band of the reference class's detectability in the raster made
    /// (from 1), which its `.qml` shows.
    pub made_band: Option<usize>,
    /// The settings of the map (cell, σ, valid share, classes).
    pub map_settings: MapSettings,
}

/// The detectability raster: given, or made now from the DSM into `output`.
struct Map {
    raster: PathBuf,
    staged: Vec<PendingFile>,
    notes: Vec<String>,
    made_band: Option<usize>,
}

/// The map the report reads, made from the DSM when one is given (its file recorded).
fn map(
    req: &ReportRequest,
    output: &Path,
    model: &RecallModel,
    host: &dyn Host,
    files: &mut Vec<(String, PathBuf)>,
) -> Result<Map> {
    match &req.map {
        MapSource::Dsm(d) => {
            files.push(("dsm".into(), d.dsm.clone()));
            made_map(d, model, &output.join("detectability.tif"), host)
                .context(format!("computing detectability from {}", d.dsm.display()))
        }
        MapSource::Raster(r) => {
            files.push(("detectability".into(), r.clone()));
            Ok(Map {
                raster: r.clone(),
                staged: vec![],
                notes: vec![],
                made_band: None,
            })
        }
    }
}

/// The detectability map of `model`'s classes made from `d` as `clearsight
/// detectability` makes it, staged at `output` (not committed: the report commits it
/// with its other outputs), its progress shown through `host`.
fn made_map(d: &DsmMap, model: &RecallModel, output: &Path, host: &dyn Host) -> Result<Map> {
    let job = Job::new(
        (d.dsm.clone(), 1),
        output.to_path_buf(),
        None,
        &d.method,
        model,
    );
    let (plan, staged, notes) = execute(&job, &mut *host.map_progress())?;
    Ok(Map {
        raster: staged[0].path().to_path_buf(),
        staged,
        notes,
        made_band: Some(reference_band(&plan, &model.default_class)),
    })
}

/// Reads every input of `req`, the map made into `output` from a DSM.
///
/// # Errors
/// Bad input, named with the fix.
pub(super) fn read_inputs(req: &ReportRequest, output: &Path, host: &dyn Host) -> Result<Inputs> {
    let mut files = req
        .detections_file()
        .map(|d| source_files("detections", d))
        .unwrap_or_default();
    let user_model = req
        .model
        .as_deref()
        .map(RecallModel::from_file)
        .transpose()?;
    if let Some(o) = &req.ortho {
        // Before the detectability map is computed from a DSM: refuse early.
        let r = match &req.map {
            MapSource::Dsm(d) => &d.dsm,
            MapSource::Raster(r) => r,
        };
        check_crs(o, &raster_crs_wkt(r, &open_raster(r)?))?;
    }
    let made = map(
        req,
        output,
        &user_model.clone().unwrap_or_default(),
        host,
        &mut files,
    )?;
    let bands = read_all_bands(&made.raster)?;
    let grid = bands[0].grid.clone();
    let model = match user_model {
        Some(m) => m,
        None => model_from_bands(&bands).unwrap_or_default(),
    };
    if let Some(m) = &req.model {
        files.push(("model".into(), m.clone()));
    }
    let srs = spatial_ref(&grid.crs_wkt, &format!("{}: CRS", made.raster.display()))?;
    let mut read = read_vectors(req, &grid, &srs, host, files)?;
    let mut warnings = made.notes;
    warnings.append(&mut read.warnings);
    if let Some(o) = &req.ortho {
        read.files.push(("ortho".into(), o.clone()));
    }
    let backdrop = backdrop(req.ortho.as_deref(), &grid, &srs, &mut warnings)?;
    let map_settings = settings::map_settings(&made.raster, &grid, &model)?;
    Ok(Inputs {
        map_settings,
        grid,
        bands,
        model,
        detections: read.detections,
        zones: read.zones,
        truth: read.truth,
        warnings,
        files: read.files,
        crs_notes: read.crs_notes,
        import: read.import,
        backdrop,
        staged: RefCell::new(made.staged),
        made_band: made.made_band,
    })
}

/// The vector inputs, read in the raster's CRS, with what reading them adds.
struct Vectors {
    detections: Vec<Item>,
    zones: Vec<Zone>,
    truth: Option<Vec<Item>>,
    warnings: Vec<String>,
    files: Vec<(String, PathBuf)>,
    crs_notes: Vec<(String, String)>,
    import: Option<ImportStats>,
}

/// Reads the detections here and the zones and truth on a thread of their own; errors,
/// notes and files keep the order detections, zones, truth (after `files`).
fn read_vectors(
    req: &ReportRequest,
    grid: &Grid,
    srs: &gdal::spatial_ref::SpatialRef,
    host: &dyn Host,
    mut files: Vec<(String, PathBuf)>,
) -> Result<Vectors> {
    let crs = &req.input_crs;
    let (read_dets, others) = std::thread::scope(|scope| {
        let others = scope.spawn(|| read_zones_and_truth(req, grid));
        let dopts = ReadOptions::new(
            srs,
            "--detections-crs",
            crs.detections.as_deref(),
            crs.vector.as_deref(),
        );
        let read_dets = read_detections(req, dopts, &mut files, host);
        let others = others
            .join()
            .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        (read_dets, others)
    });
    let (detections, dn, import) = read_dets?;
    let mut warnings = dn.warnings;
    let mut crs_notes = vec![("detections".to_string(), dn.crs)];
    let (zones, truth) = others?;
    for part in [Some(zones.0), truth.0].into_iter().flatten() {
        files.extend(part.files);
        warnings.extend(part.warnings);
        if let Some(note) = part.crs_note {
            crs_notes.push(note);
        }
    }
    Ok(Vectors {
        detections,
        zones: zones.1,
        truth: truth.1,
        warnings,
        files,
        crs_notes,
        import,
    })
}

/// The detections: from their file, the pixel boxes imported (whose files join
/// `files`), or in memory, in the raster's CRS, with the import's statistics.
fn read_detections(
    req: &ReportRequest,
    dopts: ReadOptions,
    files: &mut Vec<(String, PathBuf)>,
    host: &dyn Host,
) -> Result<(Vec<Item>, ReadNotes, Option<ImportStats>)> {
    match &req.detections {
        DetectionSource::File(d) => {
            let (items, notes) = read_items(d, dopts)?;
            Ok((items, notes, None))
        }
        DetectionSource::Import(r) => imported(r, dopts, files, host),
        DetectionSource::Items(items) => Ok((items.clone(), in_memory(), None)),
    }
}

/// What reading inputs given in memory notes.
fn in_memory() -> ReadNotes {
    ReadNotes {
        crs: "given in memory, in the raster's CRS".into(),
        warnings: vec![],
    }
}

/// The pixel boxes of `req` imported, in the raster's CRS.
fn imported(
    req: &ImportRequest,
    dopts: ReadOptions,
    files: &mut Vec<(String, PathBuf)>,
    host: &dyn Host,
) -> Result<(Vec<Item>, ReadNotes, Option<ImportStats>)> {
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
    host.progress(&imported.stats.sentence());
    Ok((items, notes, Some(imported.stats)))
}

/// What reading a vector input adds to the report's inputs: its files, warnings and
/// CRS note.
#[derive(Default)]
struct InputNotes {
    files: Vec<(String, PathBuf)>,
    warnings: Vec<String>,
    crs_note: Option<(String, String)>,
}

/// The zones and the truth, in the raster's CRS, with what reading each adds.
type ZonesAndTruth = (
    (InputNotes, Vec<Zone>),
    (Option<InputNotes>, Option<Vec<Item>>),
);

/// Reads the zones (or makes the grid's squares) and the truth in the CRS of `grid`.
fn read_zones_and_truth(req: &ReportRequest, grid: &Grid) -> Result<ZonesAndTruth> {
    // A GDAL spatial reference of its own: the caller's cannot cross threads.
    let srs = spatial_ref(&grid.crs_wkt, "raster CRS")?;
    let crs = &req.input_crs;
    let zones = zones(req, grid, &srs)?;
    let truth = match &req.truth {
        Some(t) => {
            let opts = ReadOptions::new(
                &srs,
                "--truth-crs",
                crs.truth.as_deref(),
                crs.vector.as_deref(),
            );
            let (items, tn) = read_items(t, opts)?;
            let notes = InputNotes {
                files: source_files("truth", t),
                warnings: tn
                    .warnings
                    .into_iter()
                    .filter(|w| !w.contains("score"))
                    .collect(),
                crs_note: Some(("truth".into(), tn.crs)),
            };
            (Some(notes), Some(items))
        }
        None => (None, None),
    };
    Ok((zones, truth))
}

/// The zones: read, the grid's squares, or in memory.
fn zones(
    req: &ReportRequest,
    grid: &Grid,
    srs: &gdal::spatial_ref::SpatialRef,
) -> Result<(InputNotes, Vec<Zone>)> {
    let crs = &req.input_crs;
    match &req.zones {
        ZoneSource::File(z) => {
            let opts = ReadOptions::new(
                srs,
                "--zones-crs",
                crs.zones.as_deref(),
                crs.vector.as_deref(),
            );
            let (zones, zn) = read_zones(z, opts)?;
            if zones.is_empty() {
                return Err(Error::Refused(format!(
                    "{}: no usable zone polygon; give Polygon features, or use --grid 10m",
                    z.display()
                )));
            }
            let notes = InputNotes {
                files: source_files("zones", z),
                warnings: zn.warnings,
                crs_note: Some(("zones".into(), zn.crs)),
            };
            Ok((notes, zones))
        }
        ZoneSource::Grid(side) => {
            let side = side.map_or(10.0, Length::metres);
            if !(side.is_finite() && side >= grid.pixel_size_m()) {
                return Err(Error::Refused(format!(
                    "--grid {side} m: give a zone side of at least one cell ({} m)",
                    grid.pixel_size_m()
                )));
            }
            let zones = grid_zones(grid.bounds(), side / grid.metres_per_unit);
            Ok((InputNotes::default(), zones))
        }
        ZoneSource::Zones(z) => Ok((InputNotes::default(), z.clone())),
    }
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
