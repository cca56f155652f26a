//! Nothing changes for users unless meant to: the README's quick start and the forecast,
//! programme and field-calibration examples of docs/commands.md, run with `SOURCE_DATE_EPOCH` set, write
//! files whose SHA-256 are those recorded in `tests/golden/outputs.sha256`.
//!
//! A change that alters an output on purpose records the new digests with
//! `CLEARSIGHT_BLESS=1 cargo test --test golden` and says in its commit why each
//! changed file changed. The runs happen in a folder of their own, with the inputs
//! copied under the same relative names the examples use, so no absolute path (which
//! differs between checkouts) reaches an output; two threads fix the work split.

use std::path::{Path, PathBuf};
use std::process::Command;

use sha2::{Digest, Sha256};

mod common;

/// The recorded digests, one `SHA256  path` line per output file, sorted by path.
fn golden_file() -> PathBuf {
    common::root().join("tests/golden/outputs.sha256")
}

/// Runs clearsight in `cwd` with a fixed time and two threads; asserts success.
fn run(cwd: &Path, args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .current_dir(cwd)
        .args(args)
        .env("SOURCE_DATE_EPOCH", "1767225600")
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .expect("run clearsight");
    assert!(
        o.status.success(),
        "clearsight {args:?}:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// `(path relative to base, SHA-256)` of every file under `dir`.
fn digests(base: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            digests(base, &p, out);
        } else {
            let sha = format!("{:x}", Sha256::digest(std::fs::read(&p).unwrap()));
            let rel = p
                .strip_prefix(base)
                .unwrap()
                .to_string_lossy()
                .replace('\\', "/");
            out.push((rel, sha));
        }
    }
}

#[test]
fn the_readme_examples_write_the_recorded_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    common::copy_tree(&common::root().join("samples"), &d.join("samples"));
    let model = "samples/recall-model.toml";
    let demo = |n: &str| format!("samples/demo-site/{n}");
    // The quick start.
    run(
        d,
        &[
            "report",
            "-q",
            "--force",
            "--dsm",
            &demo("dsm.tif"),
            "--yolo",
            &demo("tiles/labels"),
            "--images",
            &demo("tiles/images"),
            "--ortho",
            &demo("ortho.tif"),
            "--zones",
            &demo("zones.geojson"),
            "--truth",
            &demo("truth.geojson"),
            "--model",
            model,
            "--site",
            "Demo site",
            "-o",
            "out/demo-site",
        ],
    );
    // The forecast example.
    run(
        d,
        &[
            "forecast",
            "-q",
            &demo("dsm.tif"),
            "--growth",
            "0.2cm/day",
            "--days",
            "3,7,14,30",
            "--zones",
            &demo("zones.geojson"),
            "--model",
            model,
            "--cut-to",
            "1.5cm",
            "--date",
            "2026-05-14",
            "--site",
            "Demo site",
            "-o",
            "out/demo-forecast",
        ],
    );
    // A programme of the demo report.
    run(
        d,
        &["programme", "-q", "out/demo-site", "-o", "out/programme"],
    );
    // Field calibration from three small QA sites, as docs/commands.md's example does it.
    let mut field = vec![];
    for seed in ["31", "32", "33"] {
        let sim = format!("out/qa{seed}/site");
        run(
            d,
            &[
                "simulate", "-q", "--seed", seed, "--size-m", "12", "--gsd", "0.02", "-o", &sim,
            ],
        );
        let rep = format!("out/qa{seed}/report");
        let f = |n: &str| format!("{sim}/{n}");
        run(
            d,
            &[
                "report",
                "-q",
                "--dsm",
                &f("dsm.tif"),
                "--detections",
                &f("detections.geojson"),
                "--zones",
                &f("zones.geojson"),
                "--truth",
                &f("truth.geojson"),
                "--model",
                model,
                "--site",
                &format!("qa {seed}"),
                "-o",
                &rep,
            ],
        );
        field.push(rep);
    }
    let mut args = vec!["calibrate", "-q"];
    for r in &field {
        args.extend(["--field", r.as_str()]);
    }
    args.extend([
        "--model",
        model,
        "-o",
        "out/field.toml",
        "--plot",
        "out/field.html",
    ]);
    run(d, &args);
    // And a report through that calibration.
    run(
        d,
        &[
            "report",
            "-q",
            "--dsm",
            "out/qa31/site/dsm.tif",
            "--detections",
            "out/qa31/site/detections.geojson",
            "--zones",
            "out/qa31/site/zones.geojson",
            "--model",
            "out/field.toml",
            "-o",
            "out/calibrated",
        ],
    );

    let mut got = vec![];
    digests(d, &d.join("out"), &mut got);
    got.sort();
    let text: String = got.iter().map(|(p, s)| format!("{s}  {p}\n")).collect();
    if std::env::var_os("CLEARSIGHT_BLESS").is_some() {
        std::fs::create_dir_all(golden_file().parent().unwrap()).unwrap();
        std::fs::write(golden_file(), &text).unwrap();
        return;
    }
    let want = std::fs::read_to_string(golden_file())
        .expect("tests/golden/outputs.sha256 (record it with CLEARSIGHT_BLESS=1)");
    let want: Vec<(&str, &str)> = want
        .lines()
        .filter_map(|l| l.split_once("  ").map(|(s, p)| (p, s)))
        .collect();
    let changed: Vec<String> = want
        .iter()
        .filter(|(p, s)| !got.iter().any(|(gp, gs)| gp == p && gs == s))
        .map(|(p, _)| p.to_string())
        .chain(
            got.iter()
                .filter(|(p, _)| !want.iter().any(|(wp, _)| wp == p))
                .map(|(p, _)| format!("{p} (new)")),
        )
        .collect();
    assert!(
        changed.is_empty(),
        "outputs differ from the recorded ones: {changed:?}; if meant, record them with CLEARSIGHT_BLESS=1 cargo test --test golden and say why in the commit"
    );
}
