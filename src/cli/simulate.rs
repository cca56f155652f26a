//! `clearsight simulate`: write a deterministic synthetic survey site.

use std::path::PathBuf;

use anyhow::Context;
use clearsight::geometry::grid::Grid;
use clearsight::io::atomic::PendingFile;
use clearsight::io::raster::{GeoTiffWriter, RasterSpec};
use clearsight::io::targets::check_targets;
use clearsight::io::vector::{
    feature, point, polygon, spatial_ref, stage_feature_collection, wgs84, Reprojector,
};
use clearsight::model::RecallCurve;
use clearsight::report::geojson::obj;
use clearsight::sim::{noise, on_footprint, FieldDetector, Site, MINE_TYPES};
use clearsight::units::Length;
use ndarray::Array2;
use rayon::prelude::*;
use serde_json::json;

use super::bundle::Bundle;
use super::how::How;

mod imagery;

/// Arguments of `clearsight simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Random seed: the same seed gives the same site, byte for byte.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Side of the square site, metres.
    #[arg(long = "size-m", default_value_t = 40.0)]
    pub size_m: f64,
    /// Ground sampling distance (pixel size).
    #[arg(long, default_value = "0.01", value_name = "LENGTH")]
    pub gsd: Length,
    /// EPSG code of the projected (metric) CRS to place the site in.
    #[arg(long, default_value_t = 32636)]
    pub epsg: u32,
    /// Simulate a field detector that departs from its curve as real ones do: logit p =
    /// offset + 0.8 · logit(Recall), the offset drawn per site (seed) from [−1.4, 0.2].
    #[arg(long = "field-departure")]
    pub field_departure: bool,
    /// Also write the orthomosaic (ortho.tif) and the overlapping image tiles a detector
    /// ran on, with the detections as YOLO labels per tile (tiles/).
    #[arg(long)]
    pub imagery: bool,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Top-left corner of the site in its CRS (metres).
const ORIGIN: (f64, f64) = (412_000.0, 5_598_000.0);
const STRIP_ROWS: usize = 256;

/// Runs `clearsight simulate`.
///
/// # Errors
/// Bad parameters, I/O failures.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let quiet = how.quiet;
    let gsd = a.gsd.metres();
    if !(gsd > 0.0 && gsd <= 0.1) {
        anyhow::bail!(
            "--gsd {gsd} m: give a pixel size above 0 and at most 10 cm, e.g. 0.01 or 1cm"
        );
    }
    if !(a.size_m >= 2.0 && a.size_m <= 2000.0) {
        anyhow::bail!("--size-m {}: give a site side from 2 to 2000 m", a.size_m);
    }
    // Made now, removed again if the run fails.
    let folders = clearsight::io::atomic::NewFolders::create(&a.output)
        .with_context(|| format!("cannot create folder {}", a.output.display()))?;
    let mut names = vec![
        "dsm.tif",
        "dsm.qml",
        "truth.geojson",
        "detections.geojson",
        "zones.geojson",
        "manifest.json",
    ];
    if a.imagery {
        names.extend(["ortho.tif", "tiles/data.yaml"]);
    }
    let targets: Vec<PathBuf> = names.iter().map(|n| a.output.join(n)).collect();
    check_targets(
        &[],
        &targets.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        how.force,
    )?;
    let site = Site {
        seed: a.seed,
        size_m: a.size_m,
        gsd_m: gsd,
    };
    let crs = spatial_ref(&format!("EPSG:{}", a.epsg), "--epsg")?;
    if crs.is_geographic() {
        anyhow::bail!(
            "--epsg {}: a geographic CRS; give a projected one in metres (a UTM zone, e.g. 32636)",
            a.epsg
        );
    }
    let n = site.pixels();
    let grid = Grid {
        width: n,
        height: n,
        geotransform: [ORIGIN.0, gsd, 0.0, ORIGIN.1, 0.0, -gsd],
        crs_wkt: crs.to_wkt().context("CRS to WKT")?,
        partial_px: None,
        metres_per_unit: 1.0,
    };
    let field = if a.field_departure {
        FieldDetector::for_site(a.seed)
    } else {
        FieldDetector::SYNTHETIC
    };
    let mines = site.mines_with(&RecallCurve::PAPER, &field);
    let detections = site.detections(&mines);
    let (dsm, heights) = write_dsm(&site, &grid, &mines, &a, quiet)?;

    let to_wgs = Reprojector::new(&crs, &wgs84()?)?;
    let world = |x: f64, y: f64| (ORIGIN.0 + x, ORIGIN.1 - y);
    let mut truth = Vec::new();
    for m in &mines {
        let t = MINE_TYPES[m.kind];
        let p = to_wgs.points(&[world(m.x_m, m.y_m)])?[0];
        let props = obj(json!({
            "id": m.id, "class": t.name, "height_m": t.height_m, "environment": m.environment.name(),
            "true_cover_pct": round(m.true_cover_pct, 2), "p_detect": round(m.p_detect, 4), "detected": m.detected,
        }));
        truth.push(feature(point(p), props));
    }
    let mut dets = Vec::new();
    for d in &detections {
        let (x0, y0, x1, y1) = d.bbox;
        let ring = to_wgs.points(&[
            world(x0, y0),
            world(x1, y0),
            world(x1, y1),
            world(x0, y1),
            world(x0, y0),
        ])?;
        let props = obj(json!({"id": d.id, "class": d.class, "score": round(d.score, 3)}));
        dets.push(feature(polygon(&[ring]), props));
    }
    let mut zones = Vec::new();
    for (i, z) in site.zones().iter().enumerate() {
        let ring: Vec<(f64, f64)> = z.ring.iter().map(|&(x, y)| world(x, y)).collect();
        let props = obj(json!({"id": format!("Z{}", i + 1), "name": z.name}));
        zones.push(feature(polygon(&[to_wgs.points(&ring)?]), props));
    }
    let mut bundle = Bundle::new(
        a.output.join("manifest.json"),
        json!({"seed": a.seed, "size_m": a.size_m, "gsd_m": gsd, "epsg": a.epsg, "field_detector": field, "imagery": a.imagery}),
    );
    bundle.output("dsm", dsm)?;
    bundle.output(
        "style (QGIS) of dsm.tif",
        clearsight::io::styles::stage_sidecar(&a.output.join("dsm.tif"), &dsm_style(heights))?,
    )?;
    if a.imagery {
        bundle.output(
            "orthomosaic",
            imagery::write_ortho(&site, &grid, &mines, &a.output)?,
        )?;
        for (role, f) in imagery::write_tiles(&site, &grid, &mines, &detections, &a.output)? {
            bundle.output(&role, f)?;
        }
    }
    for (role, features) in [("truth", &truth), ("detections", &dets), ("zones", &zones)] {
        let path = a.output.join(format!("{role}.geojson"));
        bundle.output(role, stage_feature_collection(&path, features, None)?)?;
    }
    bundle.commit()?;
    folders.keep();
    if !quiet {
        let found = mines.iter().filter(|m| m.detected).count();
        eprintln!(
            "wrote {}: {n}×{n} px DSM, {} mines ({found} detected), {} detections, {} zones",
            a.output.display(),
            mines.len(),
            detections.len(),
            zones.len()
        );
    }
    Ok(())
}

fn round(v: f64, digits: i32) -> f64 {
    let f = 10f64.powi(digits);
    (v * f).round() / f
}

fn write_dsm(
    site: &Site,
    grid: &Grid,
    mines: &[clearsight::sim::Mine],
    a: &Args,
    quiet: bool,
) -> anyhow::Result<(PendingFile, (f32, f32))> {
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
                    a.seed, a.size_m, site.gsd_m
                ),
            ),
        ],
    };
    let mut w = GeoTiffWriter::create(&a.output.join("dsm.tif"), &spec)?;
    let n = grid.width;
    let gsd = site.gsd_m;
    let pb = crate::clearsight_cli::progress::bar(n as u64, "DSM rows", quiet);
    let mut heights = (f32::INFINITY, f32::NEG_INFINITY);
    for lo in (0..n).step_by(STRIP_ROWS) {
        let hi = (lo + STRIP_ROWS).min(n);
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
        for &v in &block {
            heights = (heights.0.min(v), heights.1.max(v));
        }
        w.write_rows(0, lo, block.view())?;
        pb.set_position(hi as u64);
    }
    pb.finish_and_clear();
    Ok((w.close()?, heights))
}

/// The simulated DSM's style: its heights, from the lowest to the highest, on the
/// detectability ramp's colours.
fn dsm_style((lo, hi): (f32, f32)) -> clearsight::style::Style {
    let (lo, hi) = (f64::from(lo), f64::from(hi).max(f64::from(lo) + 1e-3));
    let stops: Vec<(f64, [u8; 3])> = clearsight::style::ramp::STOPS
        .iter()
        .map(|&(t, c)| (lo + t * (hi - lo), c))
        .collect();
    clearsight::style::raster::band_style(&clearsight::style::raster::BandRamp {
        band: 1,
        title: "height (m)",
        stops: &stops,
        opacity: 1.0,
    })
}
