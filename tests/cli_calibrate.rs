//! `clearsight calibrate` on CSV files in a fresh temp folder, and the model it writes
//! read back by `clearsight detectability --model`.

use std::fmt::Write as _;
use std::path::Path;
use std::process::{Command, Output};

use clearsight::model::{RecallCurve, RecallModel};
use gdal::Metadata;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sha2::{Digest, Sha256};

const BIN: &str = env!("CARGO_BIN_EXE_clearsight");

fn run(args: &[&str], cwd: &Path) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// `n` results with occlusion uniform in 0–100 and detection drawn from `truth`.
fn results_csv(truth: RecallCurve, n: usize, seed: u64, class: &str) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut s = String::from("file,occlusion_pct,detected,score,class\n");
    for i in 0..n {
        let f: f64 = rng.random_range(0.0..100.0);
        let d = rng.random::<f64>() < truth.recall(f);
        let score = if d {
            format!("{:.3}", truth.recall(f))
        } else {
            String::new()
        };
        let _ = writeln!(s, "img_{i:05}.png,{f:.3},{},{score},{class}", d as u8);
    }
    s
}

fn provenance(path: &Path) -> toml::Table {
    let t: toml::Table = std::fs::read_to_string(path).unwrap().parse().unwrap();
    t["provenance"].as_table().unwrap().clone()
}

#[test]
fn written_model_round_trips_through_detectability() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let truth = RecallCurve { k: -0.2, x0: 30.0 };
    std::fs::write(p.join("results.csv"), results_csv(truth, 800, 11, "PMN-2")).unwrap();
    let out = ok(&run(
        &[
            "calibrate",
            "--results",
            "results.csv",
            "--height",
            "5.4cm",
            "-o",
            "pmn.toml",
            "--plot",
            "fit.html",
        ],
        p,
    ));
    assert!(
        out.contains("binned least squares") && out.contains("maximum likelihood"),
        "{out}"
    );
    let model = RecallModel::from_file(&p.join("pmn.toml")).unwrap();
    assert_eq!(model.classes.len(), 1);
    let c = &model.classes[0];
    assert_eq!(c.name, "PMN-2");
    assert!((c.height_m - 0.054).abs() < 1e-12, "{}", c.height_m);
    let prov = provenance(&p.join("pmn.toml"));
    assert_eq!(prov["method"].as_str(), Some("mle"));
    assert_eq!(prov["mle_k"].as_float(), Some(c.curve.k));
    assert_eq!(prov["n"].as_integer(), Some(800));
    let hash: String = Sha256::digest(std::fs::read(p.join("results.csv")).unwrap())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(prov["results_sha256"].as_str(), Some(hash.as_str()));
    let ci = prov["mle_k_ci95"].as_array().unwrap();
    let (lo, hi) = (ci[0].as_float().unwrap(), ci[1].as_float().unwrap());
    assert!(lo < c.curve.k && c.curve.k < hi);
    assert!(prov.contains_key("binned_r2") && prov.contains_key("binned_lse"));
    let html = std::fs::read_to_string(p.join("fit.html")).unwrap();
    assert!(html.contains("<svg") && !html.contains("<script"));

    ok(&run(
        &["simulate", "--size-m", "4", "--gsd", "0.02", "-o", "site"],
        p,
    ));
    ok(&run(
        &[
            "detectability",
            "site/dsm.tif",
            "--model",
            "pmn.toml",
            "-o",
            "det.tif",
        ],
        p,
    ));
    let ds = gdal::Dataset::open(p.join("det.tif")).unwrap();
    assert_eq!(
        ds.raster_count(),
        3,
        "Hv, then Fcover and detectability of the one class"
    );
    for band in [2, 3] {
        let b = ds.rasterband(band).unwrap();
        assert_eq!(b.metadata_item("CLASS", "").as_deref(), Some("PMN-2"));
        let k: f64 = b.metadata_item("RECALL_K", "").unwrap().parse().unwrap();
        let x0: f64 = b.metadata_item("RECALL_X0", "").unwrap().parse().unwrap();
        let h: f64 = b
            .metadata_item("OBJECT_HEIGHT_M", "")
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!((k, x0, h), (c.curve.k, c.curve.x0, c.height_m));
    }
}

#[test]
fn occlude_then_calibrate_joined_by_file_name() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    let img = image::RgbImage::from_fn(64, 48, |x, y| {
        image::Rgb([40, 100 + ((x + y) % 50) as u8, 30])
    });
    img.save(p.join("base.png")).unwrap();
    image::GrayImage::from_fn(64, 48, |x, y| {
        image::Luma([if (20..44).contains(&x) && (18..30).contains(&y) {
            1
        } else {
            0
        }])
    })
    .save(p.join("base_mask.png"))
    .unwrap();
    ok(&run(
        &[
            "occlude",
            "--image",
            "base.png",
            "--mask",
            "base_mask.png",
            "--count",
            "300",
            "--density",
            "0.002:0.08",
            "--length",
            "4:30",
            "--width",
            "1:3",
            "-o",
            "occ",
        ],
        p,
    ));
    // A stand-in detector: detects with the paper's probability at the image's occlusion.
    let mut r = csv::Reader::from_path(p.join("occ/occlusion.csv")).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut res = String::from("file,detected\n");
    for rec in r.records() {
        let rec = rec.unwrap();
        let f: f64 = rec[6].parse().unwrap();
        let det = rng.random::<f64>() < RecallCurve::PAPER.recall(f);
        let _ = writeln!(res, "occ/images/{},{}", &rec[0], det as u8);
    }
    std::fs::write(p.join("results.csv"), res).unwrap();
    let out = ok(&run(
        &[
            "calibrate",
            "--results",
            "results.csv",
            "--occlusion",
            "occ/occlusion.csv",
            "--class",
            "PFM-1",
            "--method",
            "binned",
            "-o",
            "m.toml",
        ],
        p,
    ));
    assert!(out.contains("300 images"), "{out}");
    let prov = provenance(&p.join("m.toml"));
    assert_eq!(prov["method"].as_str(), Some("binned"));
    assert!(prov.contains_key("occlusion_sha256"));
    let m = RecallModel::from_file(&p.join("m.toml")).unwrap();
    assert_eq!(prov["binned_k"].as_float(), Some(m.classes[0].curve.k));
    assert_eq!(m.classes[0].height_m, 0.02);
}

/// A failing calibration: non-zero exit, every needle in stderr, no output left.
fn fails(p: &Path, results: &str, extra: &[&str], needles: &[&str]) {
    std::fs::write(p.join("bad.csv"), results).unwrap();
    let mut args = vec![
        "calibrate",
        "--results",
        "bad.csv",
        "-o",
        "out.toml",
        "--plot",
        "out.html",
    ];
    args.extend(extra);
    let o = run(&args, p);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{results:?} succeeded");
    assert!(!err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "'{n}' not in: {err}");
    }
    let left: Vec<_> = std::fs::read_dir(p)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("out") || n.starts_with('.'))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

#[test]
fn calibrate_refuses_bad_tables_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    fails(
        p,
        "occlusion,detected\n5,1\n",
        &[],
        &[
            "bad.csv",
            "no column 'occlusion_pct'",
            "columns found: occlusion, detected",
        ],
    );
    fails(
        p,
        "occlusion_pct,found\n5,1\n",
        &[],
        &["bad.csv", "no column 'detected'"],
    );
    fails(
        p,
        "occlusion_pct,detected\n5,1\n7,yes\n",
        &[],
        &["bad.csv line 3", "'detected'", "0 (missed) or 1"],
    );
    fails(
        p,
        "occlusion_pct,detected\n5,1\n120,0\n",
        &[],
        &["bad.csv line 3", "'occlusion_pct'", "0 to 100"],
    );
    fails(
        p,
        "occlusion_pct,detected\n5,1\n50,1\n90,1\n",
        &[],
        &[
            "bad.csv",
            "all 3 outcomes are detected",
            "no curve can be fitted",
        ],
    );
    fails(
        p,
        "occlusion_pct,detected\n5,1\n10,1\n50,0\n90,0\n",
        &[],
        &["perfectly separated", "10 %", "50 %"],
    );
    fails(
        p,
        "occlusion_pct,detected,class\n5,1,A\n50,0,B\n",
        &[],
        &["several classes (A, B)", "--class"],
    );
    fails(
        p,
        "occlusion_pct,detected,class\n5,1,A\n50,0,A\n",
        &["--class", "C"],
        &["no row has class 'C'", "A"],
    );
    fails(p, "occlusion_pct,detected\n", &[], &["no outcomes"]);
    std::fs::write(p.join("occ.csv"), "file,occlusion_pct\na.png,10\n").unwrap();
    fails(
        p,
        "file,detected\nb.png,1\n",
        &["--occlusion", "occ.csv"],
        &["bad.csv line 2", "'b.png' is not in occ.csv"],
    );
    fails(
        p,
        "occlusion_pct,detected\n5,1\n",
        &["--occlusion", "occ.csv"],
        &["no column 'file'"],
    );
    fails(
        p,
        "occlusion_pct,detected\n5,1\n50,0\n",
        &["--height=-2cm"],
        &["--height"],
    );
}

#[test]
fn existing_model_is_replaced_only_with_force_and_never_an_input() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    std::fs::write(
        p.join("results.csv"),
        results_csv(RecallCurve::PAPER, 600, 3, "PFM-1"),
    )
    .unwrap();
    let args = [
        "calibrate",
        "--results",
        "results.csv",
        "--height",
        "2cm",
        "-o",
        "recall.toml",
    ];
    ok(&run(&args, p));
    let first = std::fs::read(p.join("recall.toml")).unwrap();
    let again = run(&args, p);
    assert!(!again.status.success());
    let err = String::from_utf8_lossy(&again.stderr);
    assert!(
        err.contains("recall.toml") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(std::fs::read(p.join("recall.toml")).unwrap(), first);
    let mut forced = vec!["--force"];
    forced.extend_from_slice(&args);
    ok(&run(&forced, p));
    let over = run(
        &[
            "--force",
            "calibrate",
            "--results",
            "results.csv",
            "--height",
            "2cm",
            "-o",
            "results.csv",
        ],
        p,
    );
    assert!(!over.status.success());
    assert!(String::from_utf8_lossy(&over.stderr).contains("results.csv"));
    assert!(std::fs::read_to_string(p.join("results.csv"))
        .unwrap()
        .starts_with("file,occlusion_pct"));
}
