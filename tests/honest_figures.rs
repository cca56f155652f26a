//! Issue 10: figures that came out wrong while the run succeeded. One regression test
//! per case, each through the real binary on GeoTIFFs written with GDAL, checked against
//! a figure computed independently (by hand, or from the written layers).

mod common;

use std::path::{Path, PathBuf};

use common::*;
use gdal::raster::Buffer;
use gdal::{DriverManager, Metadata};
use serde_json::{json, Value};

/// South-west corner of every test raster, UTM 36N.
const X0: f64 = 500_000.0;
const Y0: f64 = 5_600_000.0;
const UTM: &str = "urn:ogc:def:crs:EPSG::32636";

/// Recall(0) of the paper's curve: the detectability of bare ground.
fn bare() -> f64 {
    clearsight::model::RecallCurve::PAPER.recall(0.0)
}

fn json_file(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A north-up DSM `cols × rows` at `gsd` metres with its north-west corner at
/// (X0, Y0 + rows · gsd); `z(col, row)` gives each value.
fn dsm(
    path: &Path,
    cols: usize,
    rows: usize,
    gsd: f64,
    nodata: Option<f64>,
    z: impl Fn(usize, usize) -> f32,
) {
    let data = (0..rows)
        .flat_map(|r| (0..cols).map(move |c| (c, r)))
        .map(|(c, r)| z(c, r))
        .collect();
    let gt = [X0, gsd, 0.0, Y0 + rows as f64 * gsd, 0.0, -gsd];
    write_f32(path, cols, rows, data, Some(gt), Some(&utm36()), nodata);
}

/// A GeoJSON FeatureCollection in UTM 36N (legacy `crs` member).
fn collection(path: &Path, features: Vec<Value>) {
    let fc = json!({
        "type": "FeatureCollection",
        "crs": {"type": "name", "properties": {"name": UTM}},
        "features": features,
    });
    std::fs::write(path, fc.to_string()).unwrap();
}

/// A point feature at (X0 + x, Y0 + y).
fn point(id: &str, class: &str, score: f64, x: f64, y: f64) -> Value {
    json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [X0 + x, Y0 + y]},
           "properties": {"id": id, "class": class, "score": score}})
}

/// A rectangular zone [x0, x1] × [y0, y1] (metres from the south-west corner).
fn rect_zone(id: &str, x0: f64, y0: f64, x1: f64, y1: f64) -> Value {
    let ring = [(x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0)]
        .iter()
        .map(|(x, y)| json!([X0 + x, Y0 + y]))
        .collect::<Vec<_>>();
    json!({"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [ring]},
           "properties": {"id": id, "name": id}})
}

/// Runs `report` with `args` into `dir/out`; returns the summary.
fn report(dir: &Path, out: &str, args: &[&str]) -> Value {
    let o = dir.join(out);
    let mut all = vec!["report", "-q", "-o", o.to_str().unwrap()];
    all.extend_from_slice(args);
    ok(&all);
    json_file(&o.join("summary.json"))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn zone<'a>(summary: &'a Value, id: &str) -> &'a Value {
    summary["zones"]
        .as_array()
        .unwrap()
        .iter()
        .find(|z| z["id"] == id)
        .unwrap_or_else(|| panic!("zone {id} missing"))
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Item 1: a 100 m² zone with 10 m² imaged, bare, nothing found. The unimaged 90 m²
/// count as detectability 0: D̄ = 0.1 × Recall(0), and the bound follows from it.
#[test]
fn unimaged_ground_counts_as_unseen() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // 10 m × 1 m at 2 cm, flat with a gentle slope: bare ground everywhere.
    dsm(&d.join("dsm.tif"), 500, 50, 0.02, None, |c, _| {
        100.0 + 0.001 * c as f32
    });
    collection(&d.join("dets.geojson"), vec![]);
    collection(
        &d.join("zones.geojson"),
        vec![rect_zone("Z", 0.0, -4.5, 10.0, 5.5)],
    );
    let sum = report(
        d,
        "out",
        &[
            "--dsm",
            s(&d.join("dsm.tif")),
            "--detections",
            s(&d.join("dets.geojson")),
            "--zones",
            s(&d.join("zones.geojson")),
        ],
    );
    let z = zone(&sum, "Z");
    let e = &z["estimate"];
    assert!((f(&e["area_m2"]) - 100.0).abs() < 1e-6);
    assert!((f(&e["imaged_fraction"]) - 0.1).abs() < 1e-9, "{e}");
    let want = 0.1 * bare();
    assert!((f(&e["mean_detectability"]) - want).abs() < 1e-6, "{e}");
    // ⌊ln 0.05 / ln(1 − D̄)⌋, computed here.
    let bound = (0.05f64.ln() / (1.0 - want).ln()).floor();
    assert_eq!(f(&e["upper_bound"]["count"]), bound);
    assert!(bound >= 28.0);
    assert!((f(&e["p_miss"]) - (1.0 - want)).abs() < 1e-6);
    // The imaged part's own statistics stay those of bare ground.
    assert!((f(&z["layers"]["detectability"]["summary"]["mean"]) - bare()).abs() < 1e-6);
    let warnings = sum["warnings"].to_string();
    assert!(warnings.contains("not fully imaged"), "{warnings}");
    let page = std::fs::read_to_string(d.join("out/report.html")).unwrap();
    assert!(page.contains("<th>imaged</th>") && page.contains("10.0 %"));
}

/// Item 2: ten 6.1 cm items where the 2 cm reference is poorly seen: each is divided by
/// its own class's D̄, so n/D̄ ≈ 10 / 0.99, not 10 / 0.04.
#[test]
fn found_items_are_divided_by_their_own_class() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Spikes of 6 cm on 60 % of the pixels (a fixed hash pattern): vegetation above
    // 2 cm covers most of each cell, nothing reaches 6.1 cm above the smoothed surface.
    let spike = |c: usize, r: usize| (c.wrapping_mul(7919) ^ r.wrapping_mul(104_729)) % 10 < 6;
    dsm(&d.join("dsm.tif"), 400, 400, 0.01, None, |c, r| {
        100.0 + if spike(c, r) { 0.06 } else { 0.0 }
    });
    std::fs::write(
        d.join("model.toml"),
        "default_class = \"PFM-1\"\n[[class]]\nname = \"PFM-1\"\nheight = \"2cm\"\nk = -0.132379\nx0 = 35.80863\n[[class]]\nname = \"PMA-2\"\nheight = \"6.1cm\"\nk = -0.132379\nx0 = 35.80863\n",
    )
    .unwrap();
    let dets = (0..10)
        .map(|i| point(&format!("d{i}"), "PMA-2", 0.9, 0.3 + 0.35 * i as f64, 2.0))
        .collect();
    collection(&d.join("dets.geojson"), dets);
    collection(
        &d.join("zones.geojson"),
        vec![rect_zone("Z", 0.0, 0.0, 4.0, 4.0)],
    );
    let sum = report(
        d,
        "out",
        &[
            "--dsm",
            s(&d.join("dsm.tif")),
            "--model",
            s(&d.join("model.toml")),
            "--detections",
            s(&d.join("dets.geojson")),
            "--zones",
            s(&d.join("zones.geojson")),
        ],
    );
    // D̄ per class from the written raster: the zone is the raster, cells all whole.
    let bands = read_bands(&d.join("out/detectability.tif"));
    let mean = |b: &[f64]| b.iter().sum::<f64>() / b.len() as f64;
    let (d_ref, d_own) = (mean(&bands[2]), mean(&bands[4]));
    assert!(d_ref < 0.2 && d_own > 0.95, "{d_ref} {d_own}");
    let e = &zone(&sum, "Z")["estimate"];
    assert!((f(&e["mean_detectability"]) - d_ref).abs() < 1e-6);
    assert!(
        (f(&e["per_area_expected_total"]) - 10.0 / d_own).abs() < 1e-4,
        "{e}"
    );
    assert!((f(&e["effective_detectability"]) - d_own).abs() < 1e-6);
    let bound = f(&e["upper_bound"]["count"]);
    assert!((10.0..=12.0).contains(&bound), "{bound}");
    // Horvitz–Thompson uses the same own-class detectabilities and agrees.
    let ht = f(&e["horvitz_thompson"]["expected_total"]);
    assert!((ht - 10.0 / d_own).abs() < 0.2, "HT {ht}");
}

/// Writes a DSM whose right half is hidden by a per-dataset mask band (values 0
/// under it) and its twin with the right half as nodata instead.
fn masked_twins(d: &Path) -> (PathBuf, PathBuf) {
    let (cols, rows, gsd) = (200usize, 100usize, 0.01);
    let z = |c: usize, r: usize| {
        if c >= cols / 2 {
            0.0
        } else {
            100.0 + 0.02 * ((c * 31 + r * 17) % 5) as f32
        }
    };
    let twin = d.join("nodata.tif");
    dsm(&twin, cols, rows, gsd, Some(-9999.0), |c, r| {
        if c >= cols / 2 {
            -9999.0
        } else {
            z(c, r)
        }
    });
    let masked = d.join("masked.tif");
    dsm(&masked, cols, rows, gsd, None, z);
    let mut ds = gdal::Dataset::open_ex(
        &masked,
        gdal::DatasetOptions {
            open_flags: gdal::GdalOpenFlags::GDAL_OF_UPDATE,
            ..Default::default()
        },
    )
    .unwrap();
    let mut band = ds.rasterband(1).unwrap();
    band.create_mask_band(true).unwrap();
    let mut mask = band.open_mask_band().unwrap();
    let m: Vec<u8> = (0..rows)
        .flat_map(|_| (0..cols).map(|c| if c >= cols / 2 { 0 } else { 255 }))
        .collect();
    mask.write((0, 0), (cols, rows), &mut Buffer::new((cols, rows), m))
        .unwrap();
    ds.flush_cache().unwrap();
    (masked, twin)
}

/// Item 3: a GDAL mask band hides pixels exactly as nodata does: the masked DSM and its
/// nodata twin give the same raster, bit for bit.
#[test]
fn mask_bands_are_honoured_like_nodata() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (masked, twin) = masked_twins(d);
    let out = |name: &str, input: &Path| {
        let o = d.join(name);
        ok(&[
            "detectability",
            s(input),
            "-o",
            s(&o),
            "-q",
            "--sigma",
            "0.05",
            "--cell",
            "0.1",
        ]);
        read_bands(&o)
    };
    let (a, b) = (out("m.tif", &masked), out("n.tif", &twin));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert!(x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits()));
    }
    // Hv beside the masked half is a few centimetres, not the 100 m step to the 0s.
    let hv = &a[0];
    let valid: Vec<f64> = hv.iter().copied().filter(|&v| v != -9999.0).collect();
    assert_eq!(valid.len(), hv.len() / 2, "the masked half is nodata");
    assert!(
        valid.iter().all(|&v| v < 0.1),
        "max Hv {:?}",
        valid.iter().cloned().fold(0.0, f64::max)
    );
}

/// Item 4: a 101 × 101 px DSM at 1 cm is 1.0201 m², not three 0.5 m cells squared; a
/// detection 0.29 m beyond its east edge is outside, though inside the last cell.
#[test]
fn partial_edge_cells_are_clipped_to_the_dsm() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dsm(&d.join("dsm.tif"), 101, 101, 0.01, None, |c, r| {
        100.0 + 0.0005 * (c + r) as f32
    });
    collection(
        &d.join("dets.geojson"),
        vec![
            point("in", "PFM-1", 0.9, 0.5, 0.5),
            point("beyond", "PFM-1", 0.9, 1.01 + 0.29, 0.5),
        ],
    );
    let sum = report(
        d,
        "out",
        &[
            "--dsm",
            s(&d.join("dsm.tif")),
            "--detections",
            s(&d.join("dets.geojson")),
            "--grid",
            "10",
            "--min-valid",
            "0.0001",
        ],
    );
    let site = &sum["site_figures"]["estimate"];
    assert!((f(&site["area_m2"]) - 1.0201).abs() < 1e-9, "{site}");
    assert_eq!(sum["counts"]["outside_raster"], 1);
    assert_eq!(sum["counts"]["used"], 1);
    let dets = json_file(&d.join("out/detections.geojson"));
    let beyond = dets["features"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["properties"]["id"] == "beyond")
        .unwrap();
    assert_eq!(beyond["properties"]["status"], "outside_raster");
    // Bare ground, every cell valid (a single pixel suffices at min-valid 0.0001): D̄
    // over the site is Recall(0), and the one grid zone is the site.
    assert!((f(&site["mean_detectability"]) - bare()).abs() < 1e-6);
    assert!((f(&zone(&sum, "A1")["estimate"]["area_m2"]) - 1.0201).abs() < 1e-9);
}

/// Item 5: with `--grid`, a detection on a corner or an edge of the grid is in one zone,
/// and the zones' counts add up to the site's.
#[test]
fn points_on_shared_zone_edges_count_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dsm(&d.join("dsm.tif"), 400, 400, 0.05, None, |c, r| {
        100.0 + 0.001 * (c + 2 * r) as f32
    });
    // The grid runs from the north-west corner (X0, Y0 + 20): lines at 10 m.
    collection(
        &d.join("dets.geojson"),
        vec![
            point("corner", "PFM-1", 0.9, 10.0, 10.0),
            point("edge-x", "PFM-1", 0.9, 10.0, 5.0),
            point("edge-y", "PFM-1", 0.9, 15.0, 10.0),
            point("inside", "PFM-1", 0.9, 3.0, 3.0),
        ],
    );
    let sum = report(
        d,
        "out",
        &[
            "--dsm",
            s(&d.join("dsm.tif")),
            "--detections",
            s(&d.join("dets.geojson")),
            "--grid",
            "10",
            // 5 cm pixels: zone edges, not the GSD, are under test.
            "--allow-coarse-gsd",
        ],
    );
    let zones = sum["zones"].as_array().unwrap();
    assert_eq!(zones.len(), 4);
    let total: u64 = zones
        .iter()
        .map(|z| z["estimate"]["n_found"].as_u64().unwrap())
        .sum();
    assert_eq!(total, 4);
    assert_eq!(sum["site_figures"]["estimate"]["n_found"], 4);
    let dets = json_file(&d.join("out/detections.geojson"));
    for feat in dets["features"].as_array().unwrap() {
        let zs = feat["properties"]["zones"].as_array().unwrap();
        assert_eq!(zs.len(), 1, "{}", feat["properties"]);
    }
    // Half-open like the pixels: the corner (10, 10) belongs to the zone south-east
    // of it in map terms, i.e. east of the line x = 10 and north of y = 10.
    let in_zone = |id: &str| {
        dets["features"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["properties"]["id"] == id)
            .unwrap()["properties"]["zones"][0]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert_eq!(in_zone("corner"), "B2");
    assert_eq!(in_zone("edge-x"), "B2");
    assert_eq!(in_zone("edge-y"), "B2");
    assert_eq!(in_zone("inside"), "B1");
}

/// Item 7: truth outside the raster is reported apart and left out of recall, as the
/// detections outside it are.
#[test]
fn truth_outside_the_raster_is_left_out_of_recall() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    dsm(&d.join("dsm.tif"), 200, 200, 0.01, None, |c, r| {
        100.0 + 0.0005 * (c + r) as f32
    });
    let t = |id: &str, x: f64| {
        json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [X0 + x, Y0 + 1.0]},
               "properties": {"id": id, "class": "PFM-1"}})
    };
    collection(&d.join("truth.geojson"), vec![t("in", 1.0), t("off", 2.05)]);
    collection(
        &d.join("dets.geojson"),
        vec![
            point("d-in", "PFM-1", 0.9, 1.0, 1.0),
            point("d-off", "PFM-1", 0.9, 2.05, 1.0),
        ],
    );
    let sum = report(
        d,
        "out",
        &[
            "--dsm",
            s(&d.join("dsm.tif")),
            "--detections",
            s(&d.join("dets.geojson")),
            "--truth",
            s(&d.join("truth.geojson")),
            "--grid",
            "10",
        ],
    );
    let qa = &sum["qa"];
    assert_eq!(
        qa["matching"]["overall"]["recall"], 1.0,
        "{}",
        qa["matching"]
    );
    assert_eq!(qa["matching"]["overall"]["false_negatives"], 0);
    assert_eq!(qa["outside_raster"], 1);
    let truth = json_file(&d.join("out/truth.geojson"));
    let off = truth["features"]
        .as_array()
        .unwrap()
        .iter()
        .find(|f| f["properties"]["id"] == "off")
        .unwrap();
    assert_eq!(off["properties"]["status"], "outside_raster");
    assert_eq!(off["properties"]["found"], false);
}

/// Item 8: a model whose curve differs from the raster's is applied to the raster's
/// Fcover bands, never silently ignored; without Fcover, or for another height, it is
/// refused with the fix.
#[test]
fn a_model_that_disagrees_with_the_raster_is_applied_or_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let spike = |c: usize, r: usize| (c * 13 + r * 7) % 10 < 3;
    dsm(&d.join("dsm.tif"), 300, 300, 0.01, None, |c, r| {
        100.0 + if spike(c, r) { 0.05 } else { 0.0 }
    });
    let raster = d.join("det.tif");
    std::fs::write(
        d.join("paper.toml"),
        "default_class = \"PFM-1\"\n[[class]]\nname = \"PFM-1\"\nheight = \"2cm\"\nk = -0.132379\nx0 = 35.80863\n",
    )
    .unwrap();
    let m = d.join("paper.toml");
    ok(&[
        "detectability",
        s(&d.join("dsm.tif")),
        "--model",
        s(&m),
        "-o",
        s(&raster),
        "-q",
    ]);
    std::fs::write(
        d.join("steep.toml"),
        "default_class = \"PFM-1\"\n[[class]]\nname = \"PFM-1\"\nheight = \"2cm\"\nk = -0.5\nx0 = 20.0\n",
    )
    .unwrap();
    collection(&d.join("dets.geojson"), vec![]);
    let args = |r: &Path, m: &str| {
        vec![
            "--detectability".to_string(),
            s(r).to_string(),
            "--model".into(),
            s(&d.join(m)).to_string(),
            "--detections".into(),
            s(&d.join("dets.geojson")).to_string(),
            "--grid".into(),
            "10".into(),
        ]
    };
    let a = args(&raster, "steep.toml");
    let a: Vec<&str> = a.iter().map(String::as_str).collect();
    let sum = report(d, "out", &a);
    // D̄ from the raster's Fcover through the model's curve, computed here.
    let bands = read_bands(&raster);
    let steep = clearsight::model::RecallCurve { k: -0.5, x0: 20.0 };
    let want = bands[1]
        .iter()
        .map(|&c| steep.recall(c as f32 as f64) as f32 as f64)
        .sum::<f64>()
        / bands[1].len() as f64;
    let paper = bands[2].iter().sum::<f64>() / bands[2].len() as f64;
    let got = f(&sum["site_figures"]["estimate"]["mean_detectability"]);
    assert!(
        (got - want).abs() < 1e-6,
        "{got} vs {want} (raster's curve: {paper})"
    );
    assert!(
        (want - paper).abs() > 0.01,
        "the test needs curves that differ"
    );
    assert_eq!(sum["model"]["classes"][0]["curve"]["k"], -0.5);
    assert!(sum["warnings"].to_string().contains("recomputed"));

    // Without the Fcover band: refused, naming the band and the fix.
    let no_cover = d.join("det_only.tif");
    let driver = DriverManager::get_driver_by_name("GTiff").unwrap();
    let src = gdal::Dataset::open(&raster).unwrap();
    let copy = src
        .create_copy(&driver, &no_cover, &gdal::cpl::CslStringList::new())
        .unwrap();
    drop(copy);
    // Rename the Fcover band's description so no Fcover band is found.
    {
        let ds = gdal::Dataset::open_ex(
            &no_cover,
            gdal::DatasetOptions {
                open_flags: gdal::GdalOpenFlags::GDAL_OF_UPDATE,
                ..Default::default()
            },
        )
        .unwrap();
        ds.rasterband(2)
            .unwrap()
            .set_description("something_else")
            .unwrap();
    }
    let a = args(&no_cover, "steep.toml");
    let mut all = vec!["report", "-q", "-o"];
    let o = d.join("refused");
    all.push(s(&o));
    all.extend(a.iter().map(String::as_str));
    let err = fails(&all);
    assert!(
        err.contains("no Fcover band") && err.contains("--model"),
        "{err}"
    );
    assert!(!o.join("summary.json").exists());

    // Another height than the band's: refused.
    std::fs::write(
        d.join("tall.toml"),
        "default_class = \"PFM-1\"\n[[class]]\nname = \"PFM-1\"\nheight = \"5cm\"\nk = -0.132379\nx0 = 35.80863\n",
    )
    .unwrap();
    let a = args(&raster, "tall.toml");
    let mut all = vec!["report", "-q", "-o", s(&o)];
    all.extend(a.iter().map(String::as_str));
    let err = fails(&all);
    assert!(err.contains("tall") && err.contains("5cm"), "{err}");
}

/// Item 9: a detection on a nodata cell counts in Horvitz–Thompson at the floor, so
/// N̂ is never below the number found.
#[test]
fn horvitz_thompson_counts_every_find() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A 2 m square with a 1 m nodata hole in the north-east quarter.
    dsm(&d.join("dsm.tif"), 200, 200, 0.01, Some(-9999.0), |c, r| {
        if c >= 100 && r < 100 {
            -9999.0
        } else {
            100.0 + 0.0005 * (c + r) as f32
        }
    });
    collection(
        &d.join("dets.geojson"),
        vec![
            point("seen", "PFM-1", 0.9, 0.5, 0.5),
            point("hole", "PFM-1", 0.9, 1.5, 1.5),
        ],
    );
    let sum = report(
        d,
        "out",
        &[
            "--dsm",
            s(&d.join("dsm.tif")),
            "--detections",
            s(&d.join("dets.geojson")),
            "--grid",
            "10",
        ],
    );
    let ht = &sum["site_figures"]["estimate"]["horvitz_thompson"];
    assert_eq!(ht["n_used"], 2);
    assert_eq!(ht["n_no_value"], 1);
    let want = 1.0 / bare() + 1.0 / 0.05;
    assert!((f(&ht["expected_total"]) - want).abs() < 1e-4, "{ht}");
    assert_eq!(sum["counts"]["no_detectability"], 1);
}

/// `report` over a tilted 100 × 100 DSM with no detections and `zones`, into `out`
/// under `d`; it must fail: its stderr.
fn report_refusing_zones(d: &Path, zones: Vec<Value>, out: &Path) -> String {
    dsm(&d.join("dsm.tif"), 100, 100, 0.02, None, |c, r| {
        100.0 + 0.001 * (c + r) as f32
    });
    collection(&d.join("dets.geojson"), vec![]);
    collection(&d.join("zones.geojson"), zones);
    fails(&[
        "report",
        "-q",
        "-o",
        s(out),
        "--dsm",
        s(&d.join("dsm.tif")),
        "--detections",
        s(&d.join("dets.geojson")),
        "--zones",
        s(&d.join("zones.geojson")),
    ])
}

/// Zones are told apart by id (figures and geometry are joined on it): two zones with
/// one id are refused, naming both, and nothing is written.
#[test]
fn duplicate_zone_ids_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let mut b = rect_zone("A", 1.0, 0.0, 2.0, 1.0);
    b["properties"]["name"] = "Second".into();
    let o = d.join("out");
    let err = report_refusing_zones(d, vec![rect_zone("A", 0.0, 0.0, 1.0, 1.0), b], &o);
    assert!(
        err.contains("zones.geojson") && err.contains("'A'") && err.contains("Second"),
        "{err}"
    );
    assert!(!o.join("summary.json").exists() && !o.join("detectability.tif").exists());
}

/// The outputs name the ground outside every zone `outside` and the whole site `site`:
/// a zone of the input with either id would share its row and its seeds, so it is
/// refused, naming the file, the feature and the fix, and nothing is written.
#[test]
fn zone_ids_the_outputs_reserve_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for id in ["outside", "site"] {
        let zones = vec![
            rect_zone("A", 0.0, 0.0, 1.0, 1.0),
            rect_zone(id, 1.0, 0.0, 2.0, 1.0),
        ];
        let o = d.join(format!("out-{id}"));
        let err = report_refusing_zones(d, zones, &o);
        assert!(
            err.contains("zones.geojson")
                && err.contains("zone feature 2")
                && err.contains(&format!("the id '{id}'"))
                && err.contains("give it another 'id'"),
            "{err}"
        );
        assert!(!o.join("summary.json").exists());
    }
}
