//! Replays the fuzzers' interesting inputs (`tests/fuzz_corpus/<target>/`, kept small:
//! a minimised selection of what libFuzzer found, plus any crash once fixed) through the
//! same parsers as the fuzz targets in `fuzz/`: each must give a value or an error.

use std::path::{Path, PathBuf};

use clearsight::geometry::join::ZoneIndex;
use clearsight::io::vector::features::{items_from_geojson, zones_from_geojson, ReadOptions};
use clearsight::io::vector::items_csv::items_from_csv;
use clearsight::model::RecallModel;
use clearsight::units::parse_length_m;
use gdal::spatial_ref::SpatialRef;

fn corpus(target: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_corpus")
        .join(target);
    let mut v: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .map(|p| {
            let b = std::fs::read(&p).unwrap();
            (p, b)
        })
        .collect();
    v.sort();
    assert!(!v.is_empty(), "{} is empty", dir.display());
    v
}

fn utm() -> SpatialRef {
    SpatialRef::from_epsg(32636).unwrap()
}

#[test]
fn geojson_items_corpus() {
    let t = utm();
    let opts = ReadOptions::new(&t, "--vector-crs", None, None);
    for (p, b) in corpus("geojson_items") {
        if let Ok(text) = std::str::from_utf8(&b) {
            let _ = items_from_geojson(text, &p, opts);
        }
    }
}

#[test]
fn geojson_zones_corpus() {
    let t = utm();
    let opts = ReadOptions::new(&t, "--vector-crs", None, Some("EPSG:32636"));
    for (p, b) in corpus("geojson_zones") {
        if let Ok(text) = std::str::from_utf8(&b) {
            if let Ok((zones, _)) = zones_from_geojson(text, &p, opts) {
                let idx = ZoneIndex::new(&zones);
                for z in &zones {
                    let (a, b, c, d) = z.bbox();
                    let _ = idx.zones_at(0.5 * (a + c), 0.5 * (b + d));
                }
            }
        }
    }
}

#[test]
fn csv_items_corpus() {
    let t = utm();
    let opts = ReadOptions::new(&t, "--vector-crs", None, None);
    for (p, b) in corpus("csv_items") {
        let _ = items_from_csv(b.as_slice(), &p, opts);
    }
}

#[test]
fn model_toml_corpus() {
    for (p, b) in corpus("model_toml") {
        if let Ok(text) = std::str::from_utf8(&b) {
            if let Ok(m) = RecallModel::from_toml_str(text, &p.display().to_string()) {
                let again = RecallModel::from_toml_str(&m.to_toml(None), "round trip").unwrap();
                assert_eq!(again.classes.len(), m.classes.len(), "{}", p.display());
            }
        }
    }
}

#[test]
fn length_corpus() {
    for (p, b) in corpus("length") {
        if let Ok(text) = std::str::from_utf8(&b) {
            if let Ok(m) = parse_length_m(text) {
                assert!(m.is_finite(), "{}", p.display());
            }
        }
    }
}
