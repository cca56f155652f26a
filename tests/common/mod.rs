//! Helpers shared by the integration tests: running the real binary, writing small
//! GeoTIFFs through GDAL, reading bands back.
#![allow(dead_code)]

pub mod chromium;
pub mod qgis;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use gdal::raster::Buffer;
use gdal::spatial_ref::SpatialRef;
use gdal::{Dataset, DriverManager};

/// Runs `clearsight` with arguments.
pub fn clearsight(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args(args)
        .output()
        .expect("run clearsight")
}

/// Runs `clearsight` and asserts success.
pub fn ok(args: &[&str]) -> Output {
    let out = clearsight(args);
    assert!(
        out.status.success(),
        "clearsight {:?} failed:\n{}",
        args,
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `clearsight`, asserts failure with exit code 1 and returns stderr.
pub fn fails(args: &[&str]) -> String {
    let out = clearsight(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(1),
        "clearsight {args:?} should fail; stderr:\n{err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
    err
}

/// The repository's root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A UTM zone 36N WKT.
pub fn utm36() -> String {
    SpatialRef::from_epsg(32636).unwrap().to_wkt().unwrap()
}

/// Writes a one-band Float32 GeoTIFF (`rows × cols` row-major data).
pub fn write_f32(
    path: &Path,
    cols: usize,
    rows: usize,
    data: Vec<f32>,
    gt: Option<[f64; 6]>,
    wkt: Option<&str>,
    nodata: Option<f64>,
) {
    let driver = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = driver
        .create_with_band_type::<f32, _>(path, cols, rows, 1)
        .unwrap();
    if let Some(gt) = gt {
        ds.set_geo_transform(&gt).unwrap();
    }
    if let Some(w) = wkt {
        ds.set_projection(w).unwrap();
    }
    let mut band = ds.rasterband(1).unwrap();
    band.set_no_data_value(nodata).unwrap();
    let mut buf = Buffer::new((cols, rows), data);
    band.write((0, 0), (cols, rows), &mut buf).unwrap();
}

/// A new Float32 GeoTIFF of `size` (columns, rows) in UTM 36N at 1 cm, with `nodata`
/// and creation options `options`, nothing written yet.
pub fn tiff_at_1cm(
    path: &Path,
    size: (usize, usize),
    nodata: Option<f64>,
    options: &[(&str, &str)],
) -> Dataset {
    let driver = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut opts = gdal::cpl::CslStringList::new();
    for (k, v) in options {
        opts.set_name_value(k, v).unwrap();
    }
    let mut ds = driver
        .create_with_band_type_with_options::<f32, _>(path, size.0, size.1, 1, &opts)
        .unwrap();
    ds.set_geo_transform(&[500_000.0, 0.01, 0.0, 5_600_000.0, 0.0, -0.01])
        .unwrap();
    ds.set_projection(&utm36()).unwrap();
    ds.rasterband(1).unwrap().set_no_data_value(nodata).unwrap();
    ds
}

/// Writes `data` (`size` = columns, rows, row-major) as a [`tiff_at_1cm`] GeoTIFF.
pub fn write_tiff_at_1cm(
    path: &Path,
    size: (usize, usize),
    data: Vec<f32>,
    nodata: Option<f64>,
    options: &[(&str, &str)],
) {
    let ds = tiff_at_1cm(path, size, nodata, options);
    let mut buf = Buffer::new(size, data);
    ds.rasterband(1)
        .unwrap()
        .write((0, 0), size, &mut buf)
        .unwrap();
}

/// A property test's configuration: `cases` cases (or `PROPTEST_CASES`) from a fixed
/// seed (or `PROPTEST_RNG_SEED`), so that every run tries the same inputs; failures are
/// not written to files.
pub fn proptest_config(cases: u32) -> proptest::test_runner::Config {
    use proptest::test_runner::{Config, RngSeed};
    Config {
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|c| c.parse().ok())
            .unwrap_or(cases),
        rng_seed: RngSeed::Fixed(
            std::env::var("PROPTEST_RNG_SEED")
                .ok()
                .and_then(|s| s.parse().ok())
                .unwrap_or(20240612),
        ),
        failure_persistence: None,
        max_shrink_iters: 256,
        ..Config::default()
    }
}

/// Reads every band of a raster as f64, row-major.
pub fn read_bands(path: &Path) -> Vec<Vec<f64>> {
    let ds = Dataset::open(path).unwrap();
    let (w, h) = ds.raster_size();
    (1..=ds.raster_count())
        .map(|i| {
            let b = ds.rasterband(i).unwrap();
            b.read_as::<f64>((0, 0), (w, h), (w, h), None)
                .unwrap()
                .into_shape_and_vec()
                .1
        })
        .collect()
}

/// Files in a folder (names), sorted.
pub fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Simulates a site (`seed`, side `size_m` metres, pixel `gsd`) in `dir/site`.
pub fn small_site(dir: &Path, seed: u32, size_m: u32, gsd: &str) -> PathBuf {
    let site = dir.join("site");
    ok(&[
        "simulate",
        "--seed",
        &seed.to_string(),
        "--size-m",
        &size_m.to_string(),
        "--gsd",
        gsd,
        "-q",
        "-o",
        site.to_str().unwrap(),
    ]);
    site
}

/// Runs `report` on a simulated site (its DSM, detections and zones, plus `extra`)
/// into `out`, and asserts success.
pub fn report_site(site: &Path, out: &Path, extra: &[&str]) -> Output {
    let f = |n: &str| site.join(n).to_string_lossy().into_owned();
    let (dsm, det, zones) = (f("dsm.tif"), f("detections.geojson"), f("zones.geojson"));
    let mut args = vec![
        "report",
        "-q",
        "--dsm",
        &dsm,
        "--detections",
        &det,
        "--zones",
        &zones,
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    ok(&args)
}

/// Copies the folder `from` into `to`, recursively.
pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let target = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &target);
        } else {
            std::fs::copy(e.path(), target).unwrap();
        }
    }
}

/// Even-odd ray cast: the independent point-in-polygon of the tests that judge zones.
pub fn inside(ring: &[(f64, f64)], x: f64, y: f64) -> bool {
    let mut odd = false;
    for i in 0..ring.len() {
        let ((ax, ay), (bx, by)) = (ring[i], ring[(i + 1) % ring.len()]);
        if (ay > y) != (by > y) && x < ax + (y - ay) / (by - ay) * (bx - ax) {
            odd = !odd;
        }
    }
    odd
}

/// A GeoJSON ring's positions as `(x, y)`.
pub fn ring(positions: &[serde_json::Value]) -> Vec<(f64, f64)> {
    positions
        .iter()
        .map(|v| (v[0].as_f64().unwrap(), v[1].as_f64().unwrap()))
        .collect()
}

/// A figure per ha as the page writes it: two significant figures from 10 up (through
/// scientific notation's rounding), one decimal below.
pub fn per_ha_text(v: f64) -> String {
    if v.abs() >= 10.0 {
        let rounded: f64 = format!("{v:.1e}").parse().unwrap();
        format!("{rounded:.0}")
    } else {
        format!("{v:.1}")
    }
}
