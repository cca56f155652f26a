//! `report.gpkg`: GDAL's own `ogrinfo` and `gdalinfo` read the GeoPackage the report
//! writes, with the same feature counts as the GeoJSON layers, the same zone names and
//! figures, and the detectability raster cell for cell.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;
use gdal::vector::LayerAccess;
use gdal::{Dataset, Metadata};
use serde_json::Value;

fn json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

fn tool(name: &str, args: &[&str]) -> String {
    let out = Command::new(name)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{name} (GDAL's command-line tools, package gdal-bin): {e}"));
    assert!(
        out.status.success(),
        "{name} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// `Feature Count: N` of one layer, as `ogrinfo -so` prints it.
fn ogr_count(gpkg: &Path, layer: &str) -> usize {
    let text = tool("ogrinfo", &["-so", gpkg.to_str().unwrap(), layer]);
    text.lines()
        .find_map(|l| l.trim().strip_prefix("Feature Count: "))
        .unwrap_or_else(|| panic!("no feature count for {layer}:\n{text}"))
        .trim()
        .parse()
        .unwrap()
}

#[test]
fn ogrinfo_reads_the_geopackage_with_the_geojson_counts() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_site(tmp.path(), 3, 16, "0.0125");
    let out = tmp.path().join("r");
    report_site(
        &s,
        &out,
        &["--truth", s.join("truth.geojson").to_str().unwrap()],
    );
    let gpkg = out.join("report.gpkg");
    let layers = tool("ogrinfo", &["-q", gpkg.to_str().unwrap()]);
    for name in ["zones", "detections", "truth"] {
        assert!(layers.contains(name), "{name} missing:\n{layers}");
        let geojson = json(&out.join(format!("{name}.geojson")));
        let n = geojson["features"].as_array().unwrap().len();
        assert!(n > 0);
        assert_eq!(ogr_count(&gpkg, name), n, "{name}");
    }

    // Zone names and figures survive, in the raster's CRS (UTM 36N).
    let ds = Dataset::open(&gpkg).unwrap();
    let mut zl = ds.layer_by_name("zones").unwrap();
    assert_eq!(zl.spatial_ref().unwrap().auth_code().unwrap(), 32636);
    let geo = json(&out.join("zones.geojson"));
    let mut want: Vec<(String, f64)> = geo["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            (
                f["properties"]["name"].as_str().unwrap().to_string(),
                f["properties"]["expected_total_per_area"].as_f64().unwrap(),
            )
        })
        .collect();
    let mut got: Vec<(String, f64)> = zl
        .features()
        .map(|ft| {
            let name = ft
                .field_as_string(ft.field_index("name").unwrap())
                .unwrap()
                .unwrap();
            let v = ft
                .field_as_double(ft.field_index("expected_total_per_area").unwrap())
                .unwrap()
                .unwrap();
            (name, v)
        })
        .collect();
    want.sort_by(|a, b| a.0.cmp(&b.0));
    got.sort_by(|a, b| a.0.cmp(&b.0));
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        assert_eq!(g.0, w.0);
        assert!(
            (g.1 - w.1).abs() <= 1e-9 * w.1.abs().max(1.0),
            "{g:?} vs {w:?}"
        );
    }

    // Each feature has its own geometry: taken back to WGS84, a feature's envelope is
    // the one of the GeoJSON feature of the same id.
    let mut wgs84 = gdal::spatial_ref::SpatialRef::from_epsg(4326).unwrap();
    wgs84.set_axis_mapping_strategy(gdal::spatial_ref::AxisMappingStrategy::TraditionalGisOrder);
    for name in ["zones", "detections", "truth"] {
        let geo = json(&out.join(format!("{name}.geojson")));
        let want: std::collections::HashMap<String, [f64; 4]> = geo["features"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| {
                let id = f["properties"]["id"].as_str().unwrap().to_string();
                (id, envelope(&f["geometry"]["coordinates"]))
            })
            .collect();
        let mut layer = ds.layer_by_name(name).unwrap();
        let mut seen = 0;
        for ft in layer.features() {
            let id = ft
                .field_as_string(ft.field_index("id").unwrap())
                .unwrap()
                .unwrap();
            let g = ft.geometry().unwrap().transform_to(&wgs84).unwrap();
            let e = g.envelope();
            let got = [e.MinX, e.MinY, e.MaxX, e.MaxY];
            let w = want[&id];
            for (a, b) in got.iter().zip(&w) {
                assert!((a - b).abs() < 1e-9, "{name} {id}: {got:?} vs {w:?}");
            }
            seen += 1;
        }
        assert_eq!(seen, want.len(), "{name}");
        assert!(
            want.len() > 1,
            "{name}: too few features to tell them apart"
        );
    }

    // The raster: gdalinfo sees it; its cells are the reference class's detectability.
    let info = tool("gdalinfo", &[gpkg.to_str().unwrap()]);
    assert!(info.contains("GPKG") && info.contains("Size is"), "{info}");
    let tif = read_bands(&out.join("detectability.tif"));
    let gp = read_bands(&gpkg);
    assert_eq!(gp.len(), 1);
    assert_eq!(gp[0].len(), tif[0].len());
    let summary = json(&out.join("summary.json"));
    let reference = summary["reference_class"].as_str().unwrap();
    let t = Dataset::open(out.join("detectability.tif")).unwrap();
    let band = (1..=t.raster_count())
        .find(|&i| {
            t.rasterband(i).unwrap().description().unwrap() == format!("detectability_{reference}")
        })
        .or_else(|| {
            (1..=t.raster_count()).find(|&i| {
                t.rasterband(i)
                    .unwrap()
                    .description()
                    .unwrap()
                    .starts_with("detectability")
            })
        })
        .unwrap();
    for (a, b) in gp[0].iter().zip(&tif[band - 1]) {
        if *b == -9999.0 {
            assert_eq!(*a, -9999.0);
        } else {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    // The manifest covers it, and verify passes.
    let m = json(&out.join("manifest.json"));
    assert!(m.to_string().contains("report.gpkg"));
    ok(&["verify", out.to_str().unwrap()]);
}

/// xmin, ymin, xmax, ymax of GeoJSON coordinates at any nesting depth.
fn envelope(coords: &Value) -> [f64; 4] {
    match coords.as_array().unwrap().as_slice() {
        [x, y] if x.is_number() => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            [x, y, x, y]
        }
        parts => parts.iter().map(envelope).fold(
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            |a, b| {
                [
                    a[0].min(b[0]),
                    a[1].min(b[1]),
                    a[2].max(b[2]),
                    a[3].max(b[3]),
                ]
            },
        ),
    }
}
