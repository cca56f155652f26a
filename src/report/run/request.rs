//! What a report is asked to be made of: the inputs, options and output folder, typed
//! and checked before any work starts.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::geometry::items::{Item, Zone};
use crate::io::evidence::signer::Signing;
use crate::io::vector::detector_output::ImportRequest;
use crate::survey::remaining::{DensityGamma, RankBy};
use crate::terrain::job::Method;
use crate::units::Length;
use crate::{Error, Result};

/// Where the detections come from.
#[derive(Debug, Clone)]
pub enum DetectionSource {
    /// A detector output file: GeoJSON, CSV or any OGR source (`--detections`).
    File(PathBuf),
    /// Pixel boxes on image tiles, imported as `clearsight import` does (`--yolo`, `--coco`).
    Import(ImportRequest),
    /// Detections in memory, in the detectability raster's CRS.
    Items(Vec<Item>),
}

/// Where the detectability map comes from.
#[derive(Debug, Clone)]
pub enum MapSource {
    /// A detectability raster made earlier (`--detectability`).
    Raster(PathBuf),
    /// A DSM: the map is made now, as `clearsight detectability` makes it, and kept in
    /// the output folder.
    Dsm(DsmMap),
}

/// A DSM the detectability map is made from.
#[derive(Debug, Clone)]
pub struct DsmMap {
    /// The DSM (`--dsm`, or an OpenDroneMap project's `odm_dem/dsm.tif`).
    pub dsm: PathBuf,
    /// The OpenDroneMap project folder it came from (`--odm`), if any.
    pub project: Option<PathBuf>,
    /// How the map is made (σ, cell, quantile…); the object classes are the model's.
    pub method: Method,
}

impl DsmMap {
    /// The map of `dsm` made with the default settings (`clearsight detectability`'s).
    pub fn new(dsm: impl Into<PathBuf>) -> Self {
        DsmMap {
            dsm: dsm.into(),
            project: None,
            method: Method::default(),
        }
    }
}

/// The settings of a map made from a DSM, as the manifest records them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TerrainRecord {
    /// Gaussian σ of the high-pass, metres.
    pub sigma_m: f64,
    /// Cell side, metres.
    pub cell_m: f64,
    /// Quantile of vegetation height taken as Hv.
    pub quantile: f64,
    /// Least share of a cell's pixels that must be valid.
    pub min_valid: f64,
}

impl From<&Method> for TerrainRecord {
    fn from(m: &Method) -> Self {
        TerrainRecord {
            sigma_m: m.sigma.metres(),
            cell_m: m.cell.metres(),
            quantile: m.quantile,
            min_valid: m.min_valid,
        }
    }
}

/// The zones the figures are given for.
#[derive(Debug, Clone)]
pub enum ZoneSource {
    /// Polygons with a `name` (`--zones`).
    File(PathBuf),
    /// A regular grid of squares of this side (`--grid`); `None`: the default 10 m.
    Grid(Option<Length>),
    /// Zones in memory, in the detectability raster's CRS.
    Zones(Vec<Zone>),
}

/// How the finds are weighed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Weighing {
    /// Through the model's field calibration, else the paper's Table 1.
    #[default]
    Calibrated,
    /// By the map's detectability as it is (`--map-as-is`).
    MapAsIs,
}

/// The CRS of each vector input that declares none (a source's own CRS wins).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct InputCrs {
    /// Every vector input's (`--vector-crs`).
    pub vector: Option<String>,
    /// The detections' (`--detections-crs`).
    pub detections: Option<String>,
    /// The zones' (`--zones-crs`).
    pub zones: Option<String>,
    /// The truth's (`--truth-crs`).
    pub truth: Option<String>,
}

/// The CRS of the GeoJSON layers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutputCrs {
    /// WGS84 longitude/latitude, as RFC 7946 asks.
    #[default]
    Wgs84,
    /// The raster's CRS, with a legacy `crs` member (`--native-crs`).
    Native,
}

/// How the output folder is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Layout {
    /// The outputs in the folder.
    #[default]
    Plain,
    /// A BagIt bag (RFC 8493): the outputs under data/, with tag files (`--bagit`).
    BagIt,
}

/// A report to make: every input, option and the output folder.
#[derive(Debug, Clone)]
pub struct ReportRequest {
    /// The detections.
    pub detections: DetectionSource,
    /// The detectability map.
    pub map: MapSource,
    /// One band of the map (from 1) for every class, values 0–1 (`--band`).
    pub band: Option<usize>,
    /// The zones.
    pub zones: ZoneSource,
    /// Validated reference items (GeoJSON or CSV), for the QA section.
    pub truth: Option<PathBuf>,
    /// Recall model (TOML); `None`: the raster's band metadata, else the paper's curve.
    pub model: Option<PathBuf>,
    /// Detections scoring below this (0–1) are counted but not used.
    pub min_score: f64,
    /// Floor in (0, 1] on each detection's detectability in the Horvitz–Thompson estimate.
    pub min_detectability: f64,
    /// Which figure ranks the zones.
    pub rank_by: RankBy,
    /// How the finds are weighed.
    pub weighing: Weighing,
    /// The density of items in contaminated zones; `None`: fitted to this site's zones.
    pub density_prior: Option<DensityGamma>,
    /// Draws of the field calibration behind every calibrated interval (at least 1000).
    pub draws: usize,
    /// Run (with a warning each) when the calibration was fitted with other map settings.
    pub allow_calibration_mismatch: bool,
    /// Site name; `None`: the folder of the detections, else of the raster.
    pub site: Option<String>,
    /// The CRS of vector inputs that declare none.
    pub input_crs: InputCrs,
    /// The CRS of the GeoJSON layers.
    pub output_crs: OutputCrs,
    /// Reference items per rolling window in the field-recall QA.
    pub window: usize,
    /// Greatest centre distance for a detection to match a reference item.
    pub match_distance: Length,
    /// An orthomosaic to draw under the map, in the map's CRS.
    pub ortho: Option<PathBuf>,
    /// The output folder.
    pub output: PathBuf,
    /// How the output folder is laid out.
    pub layout: Layout,
    /// Also print the report to report.pdf with headless Chromium.
    pub pdf: bool,
    /// Sign the manifest.
    pub signing: Option<Signing>,
    /// Replace outputs that exist (never an input).
    pub force: bool,
}

impl ReportRequest {
    /// A report of `detections` on `map` in a 10 m grid of zones into `output`, with the
    /// command line's defaults for every option.
    pub fn new(detections: DetectionSource, map: MapSource, output: impl Into<PathBuf>) -> Self {
        ReportRequest {
            detections,
            map,
            band: None,
            zones: ZoneSource::Grid(None),
            truth: None,
            model: None,
            min_score: 0.25,
            min_detectability: 0.05,
            rank_by: RankBy::default(),
            weighing: Weighing::default(),
            density_prior: None,
            draws: crate::survey::calibrated::DEFAULT_DRAWS,
            allow_calibration_mismatch: false,
            site: None,
            input_crs: InputCrs::default(),
            output_crs: OutputCrs::default(),
            window: 30,
            match_distance: Length(0.5),
            ortho: None,
            output: output.into(),
            layout: Layout::default(),
            pdf: false,
            signing: None,
            force: false,
        }
    }

    /// Checks the options' ranges.
    ///
    /// # Errors
    /// [`Error::Refused`] naming the option and the fix.
    pub fn validate(&self) -> Result<()> {
        let refuse = |m: String| Err(Error::Refused(m));
        if !(0.0..=1.0).contains(&self.min_score) {
            return refuse(format!(
                "--min-score {}: give a score threshold in 0–1",
                self.min_score
            ));
        }
        if !(self.min_detectability > 0.0 && self.min_detectability <= 1.0) {
            return refuse(format!(
                "--min-detectability {}: give a floor in (0, 1], e.g. 0.05",
                self.min_detectability
            ));
        }
        if self.draws < 1000 {
            return refuse(format!(
                "--draws {}: give at least 1000 draws (the default is {})",
                self.draws,
                crate::survey::calibrated::DEFAULT_DRAWS
            ));
        }
        Ok(())
    }

    /// The detections file, if they come from one.
    pub fn detections_file(&self) -> Option<&Path> {
        match &self.detections {
            DetectionSource::File(p) => Some(p),
            _ => None,
        }
    }

    /// The zones file, if they come from one.
    pub fn zones_file(&self) -> Option<&Path> {
        match &self.zones {
            ZoneSource::File(p) => Some(p),
            _ => None,
        }
    }

    /// The DSM the map is made from, if it is.
    pub fn dsm(&self) -> Option<&DsmMap> {
        match &self.map {
            MapSource::Dsm(d) => Some(d),
            MapSource::Raster(_) => None,
        }
    }

    /// The detectability raster given, if one is.
    pub fn detectability(&self) -> Option<&Path> {
        match &self.map {
            MapSource::Raster(p) => Some(p),
            MapSource::Dsm(_) => None,
        }
    }

    /// Every input file, with the option that names it.
    pub fn input_files(&self) -> Vec<(&'static str, &Path)> {
        let mut v: Vec<(&'static str, &Path)> = Vec::new();
        match &self.detections {
            DetectionSource::File(p) => v.push(("--detections", p)),
            DetectionSource::Import(r) => v.extend(r.paths()),
            DetectionSource::Items(_) => {}
        }
        match &self.map {
            MapSource::Raster(p) => v.push(("--detectability", p)),
            MapSource::Dsm(d) => {
                v.push(("--dsm", &d.dsm));
                v.extend(d.project.as_deref().map(|p| ("--odm", p)));
            }
        }
        v.extend(self.zones_file().map(|p| ("--zones", p)));
        v.extend(self.truth.as_deref().map(|p| ("--truth", p)));
        v.extend(self.model.as_deref().map(|p| ("--model", p)));
        v.extend(self.signing.as_ref().map(|s| ("--sign", s.key.as_path())));
        v.extend(self.ortho.as_deref().map(|p| ("--ortho", p)));
        v
    }
}
