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

/// The first column of each row of an SQL query on a GeoPackage, as text.
fn column(ds: &Dataset, sql: &str) -> Vec<String> {
    let mut rows = ds
        .execute_sql(sql, None, gdal::vector::sql::Dialect::DEFAULT)
        .unwrap()
        .unwrap_or_else(|| panic!("no rows: {sql}"));
    rows.features()
        .map(|f| f.field_as_string(0).unwrap().unwrap_or_default())
        .collect()
}

/// The spatial index (bulk-loaded, not inserted row by row) passes SQLite's own
/// `rtreecheck`, holds every feature once, finds through GDAL's spatial filter exactly
/// the features a full scan finds, and stays in step when a GIS edits the layer: the
/// triggers that keep it up to date are all in place.
#[test]
fn the_spatial_index_finds_what_a_full_scan_finds_and_follows_edits() {
    let tmp = tempfile::tempdir().unwrap();
    let s = small_site(tmp.path(), 5, 16, "0.0125");
    // 3000 detections (a quarter of them boxes), enough for a tree of three levels
    // (51 cells a node), in the raster's CRS.
    let dsm = Dataset::open(s.join("dsm.tif")).unwrap();
    let gt = dsm.geo_transform().unwrap();
    let (w, h) = dsm.raster_size();
    let (x0, y1) = (gt[0], gt[3]);
    let (x1, y0) = (gt[0] + gt[1] * w as f64, gt[3] + gt[5] * h as f64);
    let n = 3000;
    let feats: Vec<Value> = (0..n)
        .map(|i| {
            // A low-discrepancy scatter (golden-ratio steps), with some points stacked.
            let u = ((i / 3) as f64 * 0.618_033_988_75).fract();
            let v = ((i / 3) as f64 * 0.754_877_666_25).fract();
            let (x, y) = (x0 + u * (x1 - x0) * 0.99, y0 + v * (y1 - y0) * 0.99);
            // Every fourth a box, whose corners test both roundings of the index.
            let geometry = match i % 4 {
                0 => serde_json::json!({"type": "Polygon", "coordinates": [[
                    [x, y], [x + 0.07, y], [x + 0.07, y + 0.05], [x, y + 0.05], [x, y]]]}),
                _ => serde_json::json!({"type": "Point", "coordinates": [x, y]}),
            };
            serde_json::json!({
                "type": "Feature",
                "properties": {"id": format!("D{i}"), "class": "PMN-2", "score": 0.9},
                "geometry": geometry,
            })
        })
        .collect();
    let det = tmp.path().join("many.geojson");
    let collection = serde_json::json!({
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": "EPSG:32636"}},
        "features": feats,
    });
    std::fs::write(&det, collection.to_string()).unwrap();
    let out = tmp.path().join("r");
    let f = |n: &str| s.join(n).to_string_lossy().into_owned();
    ok(&[
        "report",
        "-q",
        "--dsm",
        &f("dsm.tif"),
        "--detections",
        det.to_str().unwrap(),
        "--zones",
        &f("zones.geojson"),
        "--truth",
        &f("truth.geojson"),
        "-o",
        out.to_str().unwrap(),
    ]);
    let gpkg = out.join("report.gpkg");
    let ds = Dataset::open(&gpkg).unwrap();
    for name in ["zones", "detections", "truth"] {
        let rtree = format!("rtree_{name}_geom");
        assert_eq!(
            column(&ds, &format!("SELECT rtreecheck('{rtree}')")),
            ["ok"]
        );
        let indexed = column(&ds, &format!("SELECT count(*) FROM \"{rtree}\""));
        let features = column(&ds, &format!("SELECT count(*) FROM \"{name}\""));
        assert_eq!(indexed, features, "{name}");
        // Every feature once: as many distinct ids as features.
        let distinct = column(&ds, &format!("SELECT count(DISTINCT id) FROM \"{rtree}\""));
        assert_eq!(distinct, features, "{name}");
        let definition = column(
            &ds,
            &format!(
                "SELECT definition FROM gpkg_extensions \
                 WHERE extension_name = 'gpkg_rtree_index' AND table_name = '{name}'"
            ),
        );
        assert_eq!(
            definition,
            ["http://www.geopackage.org/spec120/#extension_rtree"]
        );
    }
    assert_eq!(
        column(
            &ds,
            "SELECT max(length(data)) FROM rtree_detections_geom_node"
        ),
        column(
            &ds,
            "SELECT length(data) FROM rtree_detections_geom_node WHERE nodeno = 1"
        ),
        "every node as long as the root"
    );
    let depth = column(
        &ds,
        "SELECT hex(substr(data, 1, 2)) FROM rtree_detections_geom_node WHERE nodeno = 1",
    );
    assert_eq!(
        depth,
        ["0002"],
        "3000 entries: root, one level of nodes, leaves"
    );
    // Each entry's box holds its feature's envelope (rounded outwards, never inwards).
    for name in ["zones", "detections", "truth"] {
        let outside = column(
            &ds,
            &format!(
                "SELECT count(*) FROM \"{name}\" d JOIN \"rtree_{name}_geom\" r ON r.id = d.fid \
                 WHERE r.minx > ST_MinX(d.geom) OR r.maxx < ST_MaxX(d.geom) \
                 OR r.miny > ST_MinY(d.geom) OR r.maxy < ST_MaxY(d.geom)"
            ),
        );
        assert_eq!(outside, ["0"], "{name}");
    }

    // GDAL's spatial filter (the R-tree, then each envelope) against a full scan.
    let mut layer = ds.layer_by_name("detections").unwrap();
    let boxes: Vec<(u64, gdal::vector::Envelope)> = layer
        .features()
        .map(|f| (f.fid().unwrap(), f.geometry().unwrap().envelope()))
        .collect();
    assert_eq!(boxes.len(), n);
    assert_eq!(
        boxes.iter().filter(|(_, e)| e.MaxX > e.MinX).count(),
        n / 4,
        "a quarter are boxes"
    );
    for k in 0..12 {
        let (a, b) = ((k as f64 * 0.37).fract(), (k as f64 * 0.53).fract());
        let (qx0, qy0) = (x0 + a * (x1 - x0) * 0.8, y0 + b * (y1 - y0) * 0.8);
        let side = (x1 - x0) * (0.02 + 0.03 * k as f64);
        let q = [qx0, qy0, qx0 + side, qy0 + side];
        let mut want: Vec<u64> = boxes
            .iter()
            .filter(|(_, e)| e.MinX <= q[2] && e.MaxX >= q[0] && e.MinY <= q[3] && e.MaxY >= q[1])
            .map(|b| b.0)
            .collect();
        layer.set_spatial_filter_rect(q[0], q[1], q[2], q[3]);
        let mut got: Vec<u64> = layer.features().map(|f| f.fid().unwrap()).collect();
        layer.clear_spatial_filter();
        want.sort_unstable();
        got.sort_unstable();
        assert!(!want.is_empty(), "query {k} finds nothing: make it larger");
        assert_eq!(got, want, "query {k}: {q:?}");
    }
    drop(ds);

    // Edits in a GIS: a new feature is indexed, a deleted one leaves the index.
    let ds = Dataset::open_ex(
        &gpkg,
        gdal::DatasetOptions {
            open_flags: gdal::GdalOpenFlags::GDAL_OF_UPDATE | gdal::GdalOpenFlags::GDAL_OF_VECTOR,
            ..Default::default()
        },
    )
    .unwrap();
    let (mx, my) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let fid = {
        let layer = ds.layer_by_name("detections").unwrap();
        let mut ft = gdal::vector::Feature::new(layer.defn()).unwrap();
        ft.set_geometry(gdal::vector::Geometry::from_wkt(&format!("POINT ({mx} {my})")).unwrap())
            .unwrap();
        ft.create(&layer).unwrap();
        ft.fid().unwrap()
    };
    let found = column(
        &ds,
        &format!(
            "SELECT id FROM rtree_detections_geom WHERE minx <= {mx} AND maxx >= {mx} \
             AND miny <= {my} AND maxy >= {my} AND id = {fid}"
        ),
    );
    assert_eq!(found, [fid.to_string()], "the new feature is indexed");
    ds.execute_sql(
        "DELETE FROM detections WHERE fid = 1",
        None,
        gdal::vector::sql::Dialect::DEFAULT,
    )
    .unwrap();
    assert_eq!(
        column(
            &ds,
            "SELECT count(*) FROM rtree_detections_geom WHERE id = 1"
        ),
        ["0"],
        "a deleted feature leaves the index"
    );
    assert_eq!(
        column(&ds, "SELECT rtreecheck('rtree_detections_geom')"),
        ["ok"]
    );
}
