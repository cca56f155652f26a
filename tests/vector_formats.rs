//! Issue 12, item 1: zones, detections and truth from any OGR source, each in its own
//! CRS. Files are made from the demo site's GeoJSON by the real `ogr2ogr`, and every
//! report must give the figures the GeoJSON gives.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use common::*;
use serde_json::Value;

fn sample(name: &str) -> PathBuf {
    root().join("samples/demo-site").join(name)
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

/// The demo site's detectability raster, made once.
fn raster() -> &'static Path {
    static R: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, p) = R.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("det.tif");
        ok(&[
            "detectability",
            s(&sample("dsm.tif")),
            "--model",
            s(&root().join("samples/recall-model.toml")),
            "-o",
            s(&out),
            "-q",
        ]);
        (dir, out)
    });
    p
}

fn ogr2ogr(args: &[&str]) {
    let out = Command::new("ogr2ogr")
        .args(args)
        .output()
        .expect("ogr2ogr (gdal-bin)");
    assert!(
        out.status.success(),
        "ogr2ogr {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Runs the report with these inputs; returns its summary.
fn report(dir: &Path, tag: &str, detections: &str, zones: &str, extra: &[&str]) -> Value {
    let o = dir.join(tag);
    let model = root().join("samples/recall-model.toml");
    let mut args = vec![
        "report",
        "-q",
        "--detectability",
        s(raster()),
        "--model",
        s(&model),
        "--detections",
        detections,
        "--zones",
        zones,
        "-o",
        s(&o),
    ];
    args.extend_from_slice(extra);
    ok(&args);
    json(&o.join("summary.json"))
}

/// Zone id → (name, found, D̄).
fn figures(sum: &Value) -> Vec<(String, String, u64, f64)> {
    let mut v: Vec<(String, String, u64, f64)> = sum["zones"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| {
            (
                z["id"].as_str().unwrap().to_string(),
                z["name"].as_str().unwrap().to_string(),
                z["estimate"]["n_found"].as_u64().unwrap(),
                z["estimate"]["mean_detectability"].as_f64().unwrap(),
            )
        })
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

fn same_figures(a: &Value, b: &Value, what: &str) {
    let (fa, fb) = (figures(a), figures(b));
    assert_eq!(fa.len(), fb.len(), "{what}");
    for (x, y) in fa.iter().zip(&fb) {
        assert_eq!((&x.0, &x.1, x.2), (&y.0, &y.1, y.2), "{what}");
        assert!(
            (x.3 - y.3).abs() < 1e-6,
            "{what}: {} {} vs {}",
            x.0,
            x.3,
            y.3
        );
    }
}

#[test]
fn zones_in_every_format_give_the_geojson_figures() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dets = sample("detections.geojson");
    let base = report(d, "geojson", s(&dets), s(&sample("zones.geojson")), &[]);
    for (driver, ext) in [
        ("GPKG", "gpkg"),
        ("ESRI Shapefile", "shp"),
        ("KML", "kml"),
        ("LIBKML", "kmz"),
        ("FlatGeobuf", "fgb"),
        ("GML", "gml"),
    ] {
        let f = d.join(format!("zones.{ext}"));
        ogr2ogr(&["-f", driver, s(&f), s(&sample("zones.geojson"))]);
        let sum = report(d, ext, s(&dets), s(&f), &[]);
        same_figures(&base, &sum, driver);
        assert!(
            sum["vector_crs"]["zones"]
                .as_str()
                .unwrap()
                .contains("own CRS"),
            "{driver}: {}",
            sum["vector_crs"]
        );
    }
}

#[test]
fn one_geopackage_holds_every_layer_named_by_file_and_layer() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let gpkg = d.join("site.gpkg");
    ogr2ogr(&[
        "-f",
        "GPKG",
        s(&gpkg),
        s(&sample("zones.geojson")),
        "-nln",
        "zones",
    ]);
    ogr2ogr(&[
        "-f",
        "GPKG",
        "-update",
        s(&gpkg),
        s(&sample("detections.geojson")),
        "-nln",
        "detections",
    ]);
    // Detections in UTM inside the GeoPackage: its own CRS is read.
    ogr2ogr(&[
        "-f",
        "GPKG",
        "-update",
        s(&gpkg),
        s(&sample("truth.geojson")),
        "-nln",
        "truth",
        "-t_srs",
        "EPSG:32636",
    ]);
    let base = report(
        d,
        "geojson",
        s(&sample("detections.geojson")),
        s(&sample("zones.geojson")),
        &["--truth", s(&sample("truth.geojson"))],
    );
    let layer = |l: &str| format!("{}:{l}", gpkg.display());
    let (dl, zl, tl) = (layer("detections"), layer("zones"), layer("truth"));
    let sum = report(d, "gpkg", &dl, &zl, &["--truth", &tl]);
    same_figures(&base, &sum, "GeoPackage layers");
    assert_eq!(
        sum["qa"]["matching"]["overall"],
        base["qa"]["matching"]["overall"]
    );
    // Provenance hashes the GeoPackage file itself.
    let inputs = sum["inputs"].as_array().unwrap();
    assert!(
        inputs
            .iter()
            .any(|i| i["role"] == "zones" && i["path"] == s(&gpkg)),
        "{inputs:?}"
    );
    // Without a layer name, a file of three layers is refused with their names.
    let o = d.join("refused");
    let err = fails(&[
        "report",
        "-q",
        "--detectability",
        s(raster()),
        "--detections",
        s(&gpkg),
        "--zones",
        &zl,
        "-o",
        s(&o),
    ]);
    assert!(
        err.contains("3 layers") && err.contains("detections") && err.contains(":zones"),
        "{err}"
    );
    let err = fails(&[
        "report",
        "-q",
        "--detectability",
        s(raster()),
        "--detections",
        &layer("nope"),
        "--zones",
        &zl,
        "-o",
        s(&o),
    ]);
    assert!(err.contains("no layer 'nope'"), "{err}");
}

#[test]
fn each_input_has_its_own_crs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Detections as a CSV of UTM box corners, zones as plain RFC 7946 GeoJSON: one
    // --vector-crs for both could not be right; --detections-crs is.
    let dets = json(&sample("detections.geojson"));
    let utm = d.join("dets_utm.geojson");
    let csv = d.join("dets.csv");
    ogr2ogr(&[
        "-f",
        "GeoJSON",
        "-t_srs",
        "EPSG:32636",
        "-lco",
        "RFC7946=NO",
        s(&utm),
        s(&sample("detections.geojson")),
    ]);
    let mut rows = String::from("id,class,score,xmin,ymin,xmax,ymax\n");
    for f in json(&utm)["features"].as_array().unwrap() {
        let ring = f["geometry"]["coordinates"][0].as_array().unwrap();
        let xs: Vec<f64> = ring.iter().map(|p| p[0].as_f64().unwrap()).collect();
        let ys: Vec<f64> = ring.iter().map(|p| p[1].as_f64().unwrap()).collect();
        let p = &f["properties"];
        rows.push_str(&format!(
            "{},{},{},{},{},{},{}\n",
            p["id"].as_str().unwrap(),
            p["class"].as_str().unwrap(),
            p["score"],
            xs.iter().cloned().fold(f64::INFINITY, f64::min),
            ys.iter().cloned().fold(f64::INFINITY, f64::min),
            xs.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            ys.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        ));
    }
    std::fs::write(&csv, rows).unwrap();
    assert_eq!(dets["features"].as_array().unwrap().len(), 44);
    let base = report(
        d,
        "geojson",
        s(&sample("detections.geojson")),
        s(&sample("zones.geojson")),
        &[],
    );
    let sum = report(
        d,
        "csv",
        s(&csv),
        s(&sample("zones.geojson")),
        &["--detections-crs", "EPSG:32636"],
    );
    same_figures(&base, &sum, "UTM CSV with WGS84 zones");
    assert!(sum["vector_crs"]["detections"]
        .as_str()
        .unwrap()
        .contains("--detections-crs"));
    assert!(sum["vector_crs"]["zones"]
        .as_str()
        .unwrap()
        .contains("RFC 7946"));
    // --vector-crs is the default for files without a CRS only: the GeoPackage keeps
    // its own.
    let gpkg = d.join("zones.gpkg");
    ogr2ogr(&["-f", "GPKG", s(&gpkg), s(&sample("zones.geojson"))]);
    let sum = report(
        d,
        "default",
        s(&csv),
        s(&gpkg),
        &["--vector-crs", "EPSG:32636"],
    );
    same_figures(
        &base,
        &sum,
        "--vector-crs for the CSV, the GeoPackage's own CRS for zones",
    );
    // A per-input flag that contradicts a file's own CRS is refused.
    let o = d.join("refused");
    let err = fails(&[
        "report",
        "-q",
        "--detectability",
        s(raster()),
        "--detections",
        s(&csv),
        "--detections-crs",
        "EPSG:32636",
        "--zones",
        s(&gpkg),
        "--zones-crs",
        "EPSG:32636",
        "-o",
        s(&o),
    ]);
    assert!(
        err.contains("zones.gpkg") && err.contains("differs from --zones-crs"),
        "{err}"
    );
    // A Shapefile without its .prj declares no CRS: the flag it needs is named.
    let shp = d.join("zones.shp");
    ogr2ogr(&["-f", "ESRI Shapefile", s(&shp), s(&sample("zones.geojson"))]);
    std::fs::remove_file(d.join("zones.prj")).unwrap();
    let err = fails(&[
        "report",
        "-q",
        "--detectability",
        s(raster()),
        "--detections",
        s(&sample("detections.geojson")),
        "--zones",
        s(&shp),
        "-o",
        s(&o),
    ]);
    assert!(
        err.contains("declares no CRS") && err.contains("--zones-crs"),
        "{err}"
    );
    let sum = report(
        d,
        "shp",
        s(&sample("detections.geojson")),
        s(&shp),
        &["--zones-crs", "EPSG:4326"],
    );
    same_figures(&base, &sum, "Shapefile with --zones-crs");
    let roles: Vec<&str> = sum["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["role"].as_str().unwrap())
        .collect();
    assert!(
        roles.contains(&"zones (.dbf)"),
        "the attributes are hashed too: {roles:?}"
    );
}
