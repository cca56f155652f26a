//! The interval of what remains holds the truth on the simulator's default mode (false
//! positives, its own field recall), calibrated through `calibrate --field` on other
//! seeds: the small-scale twin of `bench/sites_remaining`.

mod common;

use std::path::{Path, PathBuf};

use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// Simulates seed `seed` (16 m at 2 cm, default mode) and reports it with its truth and
/// `extra` flags into `dir/NAME`.
fn site(dir: &Path, seed: u64, name: &str, model: &Path, extra: &[&str]) -> PathBuf {
    let sim = dir.join(format!("sim{seed}"));
    if !sim.join("manifest.json").exists() {
        common::ok(&[
            "simulate",
            "-q",
            "--seed",
            &seed.to_string(),
            "--size-m",
            "16",
            "--gsd",
            "0.02",
            "-o",
            s(&sim),
        ]);
    }
    let rep = dir.join(format!("{name}{seed}"));
    let (dsm, det, zones, truth) = (
        sim.join("dsm.tif"),
        sim.join("detections.geojson"),
        sim.join("zones.geojson"),
        sim.join("truth.geojson"),
    );
    let mut args = vec![
        "report",
        "-q",
        "--dsm",
        s(&dsm),
        "--detections",
        s(&det),
        "--zones",
        s(&zones),
        "--truth",
        s(&truth),
        "--model",
        s(model),
        "-o",
        s(&rep),
    ];
    args.extend_from_slice(extra);
    common::ok(&args);
    rep
}

/// `(zones, held, nothing-found zones, of them held)` of a report against its truth.
fn judge(rep: &Path) -> (usize, usize, usize, usize) {
    let summary = json(&rep.join("summary.json"));
    let truth = json(&rep.join("truth.geojson"));
    let missed: Vec<(f64, f64)> = truth["features"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["properties"]["status"] == "used" && t["properties"]["found"] == false)
        .map(|t| {
            let c = &t["geometry"]["coordinates"];
            (c[0].as_f64().unwrap(), c[1].as_f64().unwrap())
        })
        .collect();
    let geo = json(&rep.join("zones.geojson"));
    let mut tally = (0, 0, 0, 0);
    for z in summary["zones"].as_array().unwrap() {
        let id = z["id"].as_str().unwrap();
        let g = geo["features"]
            .as_array()
            .unwrap()
            .iter()
            .find(|f| f["properties"]["id"] == id)
            .unwrap();
        let ring = common::ring(g["geometry"]["coordinates"][0][0].as_array().unwrap());
        let left = missed
            .iter()
            .filter(|&&(x, y)| common::inside(&ring, x, y))
            .count() as u64;
        let i = &z["estimate"]["remaining"]["interval_95"];
        let held = i[0].as_u64().unwrap() <= left && left <= i[1].as_u64().unwrap();
        tally.0 += 1;
        tally.1 += held as usize;
        if z["estimate"]["n_found"] == 0 {
            tally.2 += 1;
            tally.3 += held as usize;
        }
    }
    tally
}

#[test]
fn intervals_of_what_remains_hold_on_the_default_simulator() {
    let dir = tempfile::tempdir().unwrap();
    let base = common::root().join("samples/recall-model.toml");
    let mut args = vec!["calibrate".to_string(), "-q".into()];
    for seed in 41..49 {
        let qa = site(dir.path(), seed, "qa", &base, &["--map-as-is"]);
        args.push("--field".into());
        args.push(s(&qa).into());
    }
    let model = dir.path().join("field.toml");
    args.extend([
        "--model".into(),
        s(&base).into(),
        "-o".into(),
        s(&model).into(),
    ]);
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    common::ok(&refs);
    let mut all = (0, 0, 0, 0);
    for seed in 49..57 {
        let rep = site(dir.path(), seed, "test", &model, &[]);
        let t = judge(&rep);
        all = (all.0 + t.0, all.1 + t.1, all.2 + t.2, all.3 + t.3);
    }
    // 40 zones: a true 95 % coverage falls below 85 % with probability about 0.4 %.
    assert!(all.0 >= 40, "{all:?}");
    assert!(
        all.1 as f64 >= 0.85 * all.0 as f64,
        "held in {} of {} zones",
        all.1,
        all.0
    );
    if all.2 > 0 {
        assert!(
            all.3 as f64 >= 0.8 * all.2 as f64,
            "nothing found: held in {} of {}",
            all.3,
            all.2
        );
    }
}
