//! Issue 10, item 6: nothing clearsight reports may depend on the order of the features
//! in its input files. Permuting the detections, the truth and the zones of a site leaves
//! every output byte-identical, once the input files' own digests (which must differ)
//! are set aside.

mod common;

use std::path::Path;
use std::process::Command;
use std::sync::OnceLock;

use common::*;
use proptest::prelude::*;
use serde_json::{json, Value};

fn sample(name: &str) -> std::path::PathBuf {
    root().join("samples/demo-site").join(name)
}

/// The demo site's detectability raster, made once for all cases.
fn raster() -> &'static Path {
    static R: OnceLock<(tempfile::TempDir, std::path::PathBuf)> = OnceLock::new();
    let (_, p) = R.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("detectability.tif");
        let model = root().join("samples/recall-model.toml");
        ok(&[
            "detectability",
            sample("dsm.tif").to_str().unwrap(),
            "--model",
            model.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "-q",
        ]);
        (dir, out)
    });
    p
}

fn features(name: &str) -> (Value, Vec<Value>) {
    let v: Value = serde_json::from_slice(&std::fs::read(sample(name)).unwrap()).unwrap();
    let f = v["features"].as_array().unwrap().clone();
    (v, f)
}

/// Writes `base` with its features replaced by `order` of them.
fn write_permuted(path: &Path, base: &Value, feats: &[Value], order: &[usize]) {
    let mut v = base.clone();
    v["features"] = json!(order.iter().map(|&i| feats[i].clone()).collect::<Vec<_>>());
    std::fs::write(path, serde_json::to_vec(&v).unwrap()).unwrap();
}

/// Runs the report in `dir` on `dir/in/*.geojson`, with relative paths so that the
/// command line is the same for every permutation; returns each output's bytes.
fn run(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let raster = raster();
    let model = root().join("samples/recall-model.toml");
    let out = Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .current_dir(dir)
        .env("SOURCE_DATE_EPOCH", "1700000000")
        .args(["report", "-q", "-o", "out", "--site", "Permuted"])
        .args(["--detections", "in/detections.geojson"])
        .args(["--truth", "in/truth.geojson", "--zones", "in/zones.geojson"])
        .arg("--detectability")
        .arg(raster)
        .arg("--model")
        .arg(&model)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let o = dir.join("out");
    listing(&o)
        .into_iter()
        .map(|name| {
            let bytes = std::fs::read(o.join(&name)).unwrap();
            (name, bytes)
        })
        .collect()
}

/// The SHA-256 of each input file in `dir/in`, as lowercase hex.
fn digests(dir: &Path) -> Vec<String> {
    ["detections", "truth", "zones"]
        .iter()
        .map(|n| {
            let p = dir.join("in").join(format!("{n}.geojson"));
            clearsight::io::evidence::provenance::sha256_file(&p).unwrap()
        })
        .collect()
}

/// The unpermuted files' digests and outputs (the folder lives as long as the tests).
struct Reference {
    _dir: tempfile::TempDir,
    digests: Vec<String>,
    outputs: Vec<(String, Vec<u8>)>,
}

fn reference() -> &'static Reference {
    static R: OnceLock<Reference> = OnceLock::new();
    R.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("in")).unwrap();
        for name in ["detections", "truth", "zones"] {
            let (base, feats) = features(&format!("{name}.geojson"));
            let order: Vec<usize> = (0..feats.len()).collect();
            let p = dir.path().join("in").join(format!("{name}.geojson"));
            write_permuted(&p, &base, &feats, &order);
        }
        let outputs = run(dir.path());
        let digests = digests(dir.path());
        Reference {
            _dir: dir,
            digests,
            outputs,
        }
    })
}

fn permutation(n: usize) -> impl Strategy<Value = Vec<usize>> {
    Just((0..n).collect::<Vec<usize>>()).prop_shuffle()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 6, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn permuted_inputs_give_identical_outputs(
        det_order in permutation(features("detections.geojson").1.len()),
        truth_order in permutation(features("truth.geojson").1.len()),
        zone_order in permutation(features("zones.geojson").1.len()),
    ) {
        let Reference { digests: ref_digests, outputs: ref_outputs, .. } = reference();
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("in")).unwrap();
        for (name, order) in [("detections", &det_order), ("truth", &truth_order), ("zones", &zone_order)] {
            let (base, feats) = features(&format!("{name}.geojson"));
            write_permuted(&dir.path().join("in").join(format!("{name}.geojson")), &base, &feats, order);
        }
        let mine = digests(dir.path());
        let outputs = run(dir.path());
        prop_assert_eq!(outputs.len(), ref_outputs.len());
        for ((name, bytes), (ref_name, ref_bytes)) in outputs.iter().zip(ref_outputs) {
            prop_assert_eq!(name, ref_name);
            if name.ends_with(".gpkg") || name.ends_with(".qgz") {
                // Binary, and free of the inputs' digests: byte for byte.
                prop_assert!(bytes == ref_bytes, "{} differs", name);
                continue;
            }
            // The input files' digests are the one thing that must differ.
            let mut text = String::from_utf8_lossy(bytes).into_owned();
            for (a, b) in mine.iter().zip(ref_digests) {
                text = text.replace(a.as_str(), b.as_str());
            }
            // The page quotes each input's digest by its first 12 hex digits.
            for (a, b) in mine.iter().zip(ref_digests) {
                text = text.replace(&a[..12], &b[..12]);
            }
            if name == "manifest.json" {
                // The manifest lists the outputs' digests: equal where the outputs are
                // byte-identical; summary.json and report.html quote the input digests,
                // so theirs differ and their text is compared below instead.
                let v: Value = serde_json::from_str(&text).unwrap();
                let r: Value = serde_json::from_slice(ref_bytes).unwrap();
                prop_assert_eq!(&v["inputs"], &r["inputs"]);
                let layers = |m: &Value| -> Vec<Value> {
                    m["outputs"].as_array().unwrap().iter()
                        .filter(|o| o["path"].as_str().is_some_and(|p| p.ends_with(".geojson")))
                        .cloned().collect()
                };
                prop_assert_eq!(layers(&v).len(), 3);
                prop_assert_eq!(layers(&v), layers(&r));
                continue;
            }
            prop_assert!(text.as_bytes() == ref_bytes.as_slice(), "{} differs", name);
        }
    }
}

/// The case: 80 truth items sharing few cells, so that many tie in predicted
/// detectability; the field-recall fit is the same whatever the file's order.
#[test]
fn tied_predictions_give_one_fit_whatever_the_order() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (x0, y0) = (500_000.0, 5_600_000.0);
    // Vegetation that varies by cell: 0.5 m cells, spikes on a share of each cell that
    // grows with the cell's column.
    let (n, gsd) = (400usize, 0.01);
    let data = (0..n)
        .flat_map(|r| (0..n).map(move |c| (c, r)))
        .map(|(c, r)| {
            let share = c / 50; // 0..8 tenths
            let on = (c * 7 + r * 13) % 10 < share;
            100.0 + if on { 0.06 } else { 0.0 }
        })
        .collect();
    let gt = [x0, gsd, 0.0, y0 + n as f64 * gsd, 0.0, -gsd];
    write_f32(
        &d.join("dsm.tif"),
        n,
        n,
        data,
        Some(gt),
        Some(&utm36()),
        None,
    );
    // 80 items, ten per cell column, in one row of cells; every other one found.
    let mut truth = Vec::new();
    let mut dets = Vec::new();
    for k in 0..80 {
        let col = k / 10;
        let x = x0 + 0.5 * col as f64 + 0.05 + 0.04 * (k % 10) as f64;
        let y = y0 + 2.25;
        truth.push(
            json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [x, y]},
                          "properties": {"id": format!("t{k:02}"), "class": "PFM-1"}}),
        );
        if (k * 7) % 3 == 0 {
            dets.push(json!({"type": "Feature", "geometry": {"type": "Point", "coordinates": [x, y]},
                             "properties": {"id": format!("d{k:02}"), "class": "PFM-1", "score": 0.9}}));
        }
    }
    let write = |name: &str, feats: &[Value]| {
        let fc = json!({"type": "FeatureCollection",
                        "crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32636"}},
                        "features": feats});
        std::fs::write(d.join(name), fc.to_string()).unwrap();
    };
    write("dets.geojson", &dets);
    let fit = |tag: &str, t: &[Value]| {
        write("truth.geojson", t);
        let o = d.join(tag);
        ok(&[
            "report",
            "-q",
            "-o",
            o.to_str().unwrap(),
            "--dsm",
            d.join("dsm.tif").to_str().unwrap(),
            "--detections",
            d.join("dets.geojson").to_str().unwrap(),
            "--truth",
            d.join("truth.geojson").to_str().unwrap(),
            "--match-distance",
            "0.01",
            "--window",
            "30",
        ]);
        let v: Value =
            serde_json::from_slice(&std::fs::read(o.join("summary.json")).unwrap()).unwrap();
        v["qa"]["field"].clone()
    };
    let forward = fit("a", &truth);
    let mut reversed = truth.clone();
    reversed.reverse();
    let backward = fit("b", &reversed);
    let mut interleaved: Vec<Value> = truth
        .iter()
        .step_by(2)
        .chain(truth.iter().skip(1).step_by(2))
        .cloned()
        .collect();
    interleaved.rotate_left(17);
    let mixed = fit("c", &interleaved);
    assert!(forward["fit_pct"]["slope"].is_number(), "{forward}");
    assert_eq!(forward, backward);
    assert_eq!(forward, mixed);
}
