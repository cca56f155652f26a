//! A synthetic survey site written out: dsm.tif (with its QGIS style), truth.geojson,
//! detections.geojson, zones.geojson and, when asked, the orthomosaic and the image
//! tiles with YOLO labels, staged for the caller to record in a manifest and commit.
//! What `clearsight simulate` runs.

use std::path::PathBuf;

use ndarray::Array2;
use rayon::prelude::*;
use serde::Serialize;

use super::{imagery, noise, on_footprint, Detection, FieldDetector, Mine, Site, MINE_TYPES};
use crate::error::{refuse, Context, Result};
use crate::geometry::grid::Grid;
use crate::io::atomic::{NewFolders, PendingFile};
use crate::io::raster::{GeoTiffWriter, RasterSpec};
use crate::io::targets::check_targets;
use crate::io::vector::{
    feature_of, point, polygon, spatial_ref, stage_feature_collection, wgs84, Reprojector,
};
use crate::model::RecallCurve;
use crate::progress::Progress;

/// What a synthetic site is asked for.
#[derive(Debug, Clone)]
pub struct SimulateRequest {
    /// Random seed: the same seed gives the same site, byte for byte.
    pub seed: u64,
    /// Side of the square site, metres (2–2000).
    pub size_m: f64,
    /// Pixel size, metres (above 0, at most 0.1).
    pub gsd_m: f64,
    /// EPSG code of the projected CRS.
    pub epsg: u32,
    /// A field detector that departs from its curve ([`FieldDetector::for_site`]).
    pub field_departure: bool,
    /// Also the orthomosaic and the image tiles.
    pub imagery: bool,
    /// Output folder.
    pub output: PathBuf,
    /// Replace outputs that exist.
    pub force: bool,
}

/// The parameters a simulated site's manifest records.
#[derive(Debug, Clone, Serialize)]
pub struct SimulateParameters {
    /// Random seed.
    pub seed: u64,
    /// Side of the site, metres.
    pub size_m: f64,
    /// Pixel size, metres.
    pub gsd_m: f64,
    /// EPSG code.
    pub epsg: u32,
    /// The simulated detector.
    pub field_detector: FieldDetector,
    /// Whether imagery was written.
    pub imagery: bool,
}

/// A true mine's properties in truth.geojson.
#[derive(Debug, Clone, Serialize)]
pub struct TruthProperties<'a> {
    /// Mine id.
    pub id: &'a str,
    /// Its class.
    pub class: &'a str,
    /// Its height, metres.
    pub height_m: f64,
    /// The environment it lies in.
    pub environment: &'a str,
    /// Foliar cover above it, percent (2 decimals).
    pub true_cover_pct: f64,
    /// The probability the detector found it (4 decimals).
    pub p_detect: f64,
    /// Whether it did.
    pub detected: bool,
}

/// A detection's properties in detections.geojson.
#[derive(Debug, Clone, Serialize)]
pub struct DetectionProperties<'a> {
    /// Detection id.
    pub id: &'a str,
    /// Its class.
    pub class: &'a str,
    /// Its score (3 decimals).
    pub score: f64,
}

/// A zone's properties in zones.geojson.
#[derive(Debug, Clone, Serialize)]
pub struct ZoneProperties<'a> {
    /// Zone id (Z1, Z2…).
    pub id: String,
    /// Zone name.
    pub name: &'a str,
}

/// What [`write_site`] staged.
pub struct SiteFiles {
    /// The parameters the manifest records.
    pub parameters: SimulateParameters,
    /// The staged outputs with their roles, in the manifest's order.
    pub files: Vec<(String, PendingFile)>,
    /// The output folder, if this run made it: keep it once the files are committed.
    pub folders: NewFolders,
    /// One line saying what was written.
    pub said: String,
}

/// Top-left corner of the site in its CRS (metres).
const ORIGIN: (f64, f64) = (412_000.0, 5_598_000.0);
/// Rows of the DSM computed and written at a time.
const STRIP_ROWS: usize = 256;

impl SimulateRequest {
    /// The files written, in the output folder.
    fn names(&self) -> Vec<&'static str> {
        let mut names = vec![
            "dsm.tif",
            "dsm.qml",
            "truth.geojson",
            "detections.geojson",
            "zones.geojson",
            "manifest.json",
        ];
        if self.imagery {
            names.extend(["ortho.tif", "tiles/data.yaml"]);
        }
        names
    }
}

/// Writes the synthetic site of `r`, staged.
///
/// # Errors
/// Bad parameters, outputs that exist (without `force`), I/O failures.
pub fn write_site(r: &SimulateRequest, progress: &mut dyn Progress) -> Result<SiteFiles> {
    let gsd = r.gsd_m;
    if !(gsd > 0.0 && gsd <= 0.1) {
        refuse!("--gsd {gsd} m: give a pixel size above 0 and at most 10 cm, e.g. 0.01 or 1cm");
    }
    if !(r.size_m >= 2.0 && r.size_m <= 2000.0) {
        refuse!("--size-m {}: give a site side from 2 to 2000 m", r.size_m);
    }
    // Made now, removed again if the run fails.
    let folders = NewFolders::create(&r.output)
        .with_context(|| format!("cannot create folder {}", r.output.display()))?;
    let targets: Vec<PathBuf> = r.names().iter().map(|n| r.output.join(n)).collect();
    check_targets(
        &[],
        &targets.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        r.force,
    )?;
    let site = Site {
        seed: r.seed,
        size_m: r.size_m,
        gsd_m: gsd,
    };
    let (crs, grid) = site_grid(r, &site)?;
    let field = if r.field_departure {
        FieldDetector::for_site(r.seed)
    } else {
        FieldDetector::SYNTHETIC
    };
    let mines = site.mines_with(&RecallCurve::PAPER, &field);
    let detections = site.detections(&mines);
    let (dsm, heights) = write_dsm(&site, &grid, &mines, r, progress)?;
    let mut files = vec![
        ("dsm".to_string(), dsm),
        (
            "style (QGIS) of dsm.tif".to_string(),
            crate::io::styles::stage_sidecar(&r.output.join("dsm.tif"), &dsm_style(heights))?,
        ),
    ];
    if r.imagery {
        files.push((
            "orthomosaic".into(),
            imagery::write_ortho(&site, &grid, &mines, &r.output)?,
        ));
        files.extend(imagery::write_tiles(
            &site,
            &grid,
            &mines,
            &detections,
            &r.output,
        )?);
    }
    let vectors = stage_vectors(r, (&site, &mines, &detections), &crs, &mut files)?;
    let found = mines.iter().filter(|m| m.detected).count();
    let n = grid.width;
    let said = format!(
        "{n}×{n} px DSM, {} mines ({found} detected), {} detections, {} zones",
        mines.len(),
        detections.len(),
        vectors[2].len()
    );
    Ok(SiteFiles {
        parameters: SimulateParameters {
            seed: r.seed,
            size_m: r.size_m,
            gsd_m: gsd,
            epsg: r.epsg,
            field_detector: field,
            imagery: r.imagery,
        },
        files,
        folders,
        said,
    })
}

/// The site's CRS and pixel grid.
fn site_grid(r: &SimulateRequest, site: &Site) -> Result<(gdal::spatial_ref::SpatialRef, Grid)> {
    let crs = spatial_ref(&format!("EPSG:{}", r.epsg), "--epsg")?;
    if crs.is_geographic() {
        refuse!(
            "--epsg {}: a geographic CRS; give a projected one in metres (a UTM zone, e.g. 32636)",
            r.epsg
        );
    }
    let n = site.pixels();
    let grid = Grid {
        width: n,
        height: n,
        geotransform: [ORIGIN.0, site.gsd_m, 0.0, ORIGIN.1, 0.0, -site.gsd_m],
        crs_wkt: crs.to_wkt().context("CRS to WKT")?,
        partial_px: None,
        metres_per_unit: 1.0,
    };
    Ok((crs, grid))
}

/// Stages truth.geojson, detections.geojson and zones.geojson after `files`; returns
/// their features.
fn stage_vectors(
    r: &SimulateRequest,
    (site, mines, detections): (&Site, &[Mine], &[Detection]),
    crs: &gdal::spatial_ref::SpatialRef,
    files: &mut Vec<(String, PendingFile)>,
) -> Result<[Vec<serde_json::Value>; 3]> {
    let to_wgs = Reprojector::new(crs, &wgs84()?)?;
    let vectors = vectors(site, mines, detections, &to_wgs)?;
    for (role, features) in ["truth", "detections", "zones"].into_iter().zip(&vectors) {
        let path = r.output.join(format!("{role}.geojson"));
        files.push((
            role.to_string(),
            stage_feature_collection(&path, features, None)?,
        ));
    }
    Ok(vectors)
}

/// A site position (metres right and down from its corner) in its CRS.
fn world(x: f64, y: f64) -> (f64, f64) {
    (ORIGIN.0 + x, ORIGIN.1 - y)
}

/// The truth, detections and zones as WGS84 features.
fn vectors(
    site: &Site,
    mines: &[Mine],
    detections: &[Detection],
    to_wgs: &Reprojector,
) -> Result<[Vec<serde_json::Value>; 3]> {
    let mut truth = Vec::new();
    for m in mines {
        let t = MINE_TYPES[m.kind];
        let p = to_wgs.points(&[world(m.x_m, m.y_m)])?[0];
        let props = TruthProperties {
            id: &m.id,
            class: t.name,
            height_m: t.height_m,
            environment: m.environment.name(),
            true_cover_pct: round(m.true_cover_pct, 2),
            p_detect: round(m.p_detect, 4),
            detected: m.detected,
        };
        truth.push(feature_of(point(p), &props)?);
    }
    let mut dets = Vec::new();
    for d in detections {
        let (x0, y0, x1, y1) = d.bbox;
        let ring = to_wgs.points(&[
            world(x0, y0),
            world(x1, y0),
            world(x1, y1),
            world(x0, y1),
            world(x0, y0),
        ])?;
        let props = DetectionProperties {
            id: &d.id,
            class: &d.class,
            score: round(d.score, 3),
        };
        dets.push(feature_of(polygon(&[ring]), &props)?);
    }
    let mut zones = Vec::new();
    for (i, z) in site.zones().iter().enumerate() {
        let ring: Vec<(f64, f64)> = z.ring.iter().map(|&(x, y)| world(x, y)).collect();
        let props = ZoneProperties {
            id: format!("Z{}", i + 1),
            name: &z.name,
        };
        zones.push(feature_of(polygon(&[to_wgs.points(&ring)?]), &props)?);
    }
    Ok([truth, dets, zones])
}

/// `v` rounded to `digits` decimals.
fn round(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (v * f).round() / f
}

/// Writes dsm.tif strip by strip; returns it staged and its lowest and highest height.
fn write_dsm(
    site: &Site,
    grid: &Grid,
    mines: &[Mine],
    r: &SimulateRequest,
    progress: &mut dyn Progress,
) -> Result<(PendingFile, (f32, f32))> {
    let spec = RasterSpec {
        grid: grid.clone(),
        band_names: vec!["dsm_m".into()],
        band_metadata: vec![vec![("UNITS".into(), "m".into())]],
        metadata: vec![
            (
                "CLEARSIGHT_VERSION".into(),
                env!("CARGO_PKG_VERSION").into(),
            ),
            (
                "SIMULATED".into(),
                format!(
                    "clearsight simulate --seed {} --size-m {} --gsd {}",
                    r.seed, r.size_m, site.gsd_m
                ),
            ),
        ],
    };
    let mut w = GeoTiffWriter::create(&r.output.join("dsm.tif"), &spec)?;
    let n = grid.width;
    progress.start("DSM rows", n as u64);
    let mut heights = (f32::INFINITY, f32::NEG_INFINITY);
    for lo in (0..n).step_by(STRIP_ROWS) {
        let hi = (lo + STRIP_ROWS).min(n);
        let block = dsm_block(site, mines, (lo, hi), n);
        for &v in &block {
            heights = (heights.0.min(v), heights.1.max(v));
        }
        w.write_rows(0, lo, block.view())?;
        progress.set(hi as u64);
    }
    progress.finish();
    Ok((w.close()?, heights))
}

/// Rows `lo..hi` of the DSM, `n` pixels wide.
fn dsm_block(site: &Site, mines: &[Mine], (lo, hi): (usize, usize), n: usize) -> Array2<f32> {
    let gsd = site.gsd_m;
    let (y_lo, y_hi) = (lo as f64 * gsd - 0.1, hi as f64 * gsd + 0.1);
    let near: Vec<_> = mines
        .iter()
        .filter(|m| m.y_m > y_lo && m.y_m < y_hi)
        .collect();
    let mut block = Array2::<f32>::zeros((hi - lo, n));
    block
        .axis_iter_mut(ndarray::Axis(0))
        .into_par_iter()
        .enumerate()
        .for_each(|(j, mut row)| {
            let y = (lo + j) as f64 * gsd + 0.5 * gsd;
            for (i, v) in row.iter_mut().enumerate() {
                let x = i as f64 * gsd + 0.5 * gsd;
                let ground = site.ground(x, y);
                let mut above = site.reconstructed_vegetation(x, y);
                for m in &near {
                    if on_footprint(m, x, y) {
                        above = above.max(MINE_TYPES[m.kind].height_m);
                    }
                }
                // Photogrammetric noise of about ±1 mm.
                let jitter =
                    0.002 * (noise::lattice(site.seed ^ 0xA0, i as i64, (lo + j) as i64) - 0.5);
                *v = (ground + above + jitter) as f32;
            }
        });
    block
}

/// The simulated DSM's style: its heights, from the lowest to the highest, on the
/// detectability ramp's colours.
fn dsm_style((lo, hi): (f32, f32)) -> crate::style::Style {
    let (lo, hi) = (f64::from(lo), f64::from(hi).max(f64::from(lo) + 1e-3));
    let stops: Vec<(f64, [u8; 3])> = crate::style::ramp::STOPS
        .iter()
        .map(|&(t, c)| (lo + t * (hi - lo), c))
        .collect();
    crate::style::raster::band_style(&crate::style::raster::BandRamp {
        band: 1,
        title: "height (m)",
        stops: &stops,
        opacity: 1.0,
    })
}
