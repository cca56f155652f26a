//! Never lose or corrupt a result: interrupted runs (SIGINT, SIGTERM) and failed writes
//! leave earlier outputs as they were; outputs replace inputs never and earlier outputs
//! only with --force; manifests and `clearsight verify`; byte-identical reruns.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use clearsight::io::evidence::provenance::sha256_file;
use common::*;
use serde_json::Value;

fn sample(name: &str) -> String {
    root()
        .join("samples/demo-site")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Every file in a folder with its digest.
fn digests(dir: &Path) -> Vec<(String, String)> {
    listing(dir)
        .into_iter()
        .map(|n| {
            let h = sha256_file(&dir.join(&n)).unwrap();
            (n, h)
        })
        .collect()
}

/// Starts `clearsight args`, waits until it has a temporary output in `dir`, sends
/// `signal`, and returns the exit code.
fn interrupt(args: &[&str], dir: &Path, signal: &str) -> Option<i32> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !listing(dir).iter().any(|n| n.contains(".partial-")) {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no temporary file appeared"
        );
        assert!(child.try_wait().unwrap().is_none(), "finished too early");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(200));
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args([signal, &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("interrupted"), "{err}");
    out.status.code()
}

#[test]
fn interrupted_runs_leave_earlier_outputs_intact_and_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    ok(&[
        "simulate",
        "--size-m",
        "3",
        "--gsd",
        "0.05",
        "-o",
        s(&site),
        "-q",
    ]);
    let before = digests(&site);
    assert!(before.iter().any(|(n, _)| n == "manifest.json"));
    // A 300 m site at 1 cm takes minutes: it is interrupted while writing its DSM.
    let big = [
        "simulate",
        "--size-m",
        "300",
        "--gsd",
        "0.01",
        "--force",
        "-o",
        s(&site),
        "-q",
    ];
    assert_eq!(interrupt(&big, &site, "-INT"), Some(130));
    assert_eq!(digests(&site), before);
    assert_eq!(interrupt(&big, &site, "-TERM"), Some(143));
    assert_eq!(digests(&site), before);

    // detectability on a large (constant) DSM.
    let dsm = dir.path().join("big.tif");
    let made = Command::new("gdal_create")
        .args([
            "-q", "-outsize", "8000", "8000", "-ot", "Float32", "-burn", "100",
        ])
        .args([
            "-a_srs",
            "EPSG:32636",
            "-a_ullr",
            "500000",
            "5600080",
            "500080",
            "5600000",
        ])
        .args(["-co", "COMPRESS=DEFLATE", "-co", "TILED=YES", s(&dsm)])
        .status()
        .unwrap();
    assert!(made.success());
    let out = dir.path().join("det");
    std::fs::create_dir(&out).unwrap();
    let small = dir.path().join("small.tif");
    write_f32(
        &small,
        64,
        64,
        (0..64 * 64).map(|i| (i % 7) as f32 * 0.01).collect(),
        Some([500_000.0, 0.01, 0.0, 5_600_000.0, 0.0, -0.01]),
        Some(&utm36()),
        None,
    );
    let det = out.join("det.tif");
    ok(&["detectability", s(&small), "-o", s(&det), "-q"]);
    let before = digests(&out);
    let args = ["detectability", s(&dsm), "-o", s(&det), "--force", "-q"];
    assert_eq!(interrupt(&args, &out, "-TERM"), Some(143));
    assert_eq!(digests(&out), before);

    // report --dsm: interrupted while it computes its detectability raster.
    let rep = dir.path().join("rep");
    let args = report_args(s(&rep), &[]);
    assert!(run_env(&args, &[]).status.success());
    let before = digests(&rep);
    let mut again = report_args(s(&rep), &["--force"]);
    let i = again.iter().position(|a| a == "--dsm").unwrap();
    again[i + 1] = s(&dsm).to_string();
    let refs: Vec<&str> = again.iter().map(String::as_str).collect();
    assert_eq!(interrupt(&refs, &rep, "-INT"), Some(130));
    assert_eq!(digests(&rep), before);
}

#[test]
fn write_failures_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    let blocker = dir.path().join("a-file");
    std::fs::write(&blocker, "x").unwrap();
    let small = dir.path().join("dsm.tif");
    write_f32(
        &small,
        64,
        64,
        vec![1.0; 64 * 64],
        Some([500_000.0, 0.01, 0.0, 5_600_000.0, 0.0, -0.01]),
        Some(&utm36()),
        None,
    );
    // A file where a folder is expected.
    let err = fails(&[
        "detectability",
        s(&small),
        "-o",
        s(&blocker.join("det.tif")),
    ]);
    assert!(err.contains("a-file"), "{err}");
    let err = fails(&[
        "simulate",
        "--size-m",
        "3",
        "--gsd",
        "0.05",
        "-o",
        s(&blocker),
    ]);
    assert!(err.contains("a-file"), "{err}");
    // A folder nothing may be written in (/proc refuses new files, even to root).
    let err = fails(&["detectability", s(&small), "-o", "/proc/det.tif"]);
    assert!(
        err.contains("/proc/det.tif") && err.contains("cannot write"),
        "{err}"
    );
    // A full disk: a tiny tmpfs, when this machine lets us mount one.
    let full = dir.path().join("full");
    std::fs::create_dir(&full).unwrap();
    let mounted = Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=16k", "tmpfs", s(&full)])
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|st| st.success());
    if mounted {
        let err = fails(&["simulate", "--size-m", "3", "--gsd", "0.05", "-o", s(&full)]);
        let _ = Command::new("umount").arg(&full).status();
        assert!(
            err.contains("cannot write") || err.contains("space"),
            "{err}"
        );
    } else {
        eprintln!("skipped the full-disk case: cannot mount a tmpfs here");
    }
}

fn report_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<String> {
    let mut v: Vec<String> = [
        "report",
        "--detections",
        &sample("detections.geojson"),
        "--zones",
        &sample("zones.geojson"),
        "--truth",
        &sample("truth.geojson"),
        "--dsm",
        &sample("dsm.tif"),
        "--site",
        "Demo",
        "-o",
        out,
        "-q",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    v.extend(extra.iter().map(|s| s.to_string()));
    v
}

fn run_env(args: &[String], env: &[(&str, &str)]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args(args)
        .envs(env.iter().copied())
        .output()
        .unwrap()
}

#[test]
fn report_bundle_manifest_verify_force_and_byte_identity() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    let epoch = [("SOURCE_DATE_EPOCH", "1700000000")];
    let args = report_args(s(&out), &[]);
    let first = run_env(&args, &epoch);
    assert!(
        first.status.success(),
        "{}",
        String::from_utf8_lossy(&first.stderr)
    );
    let names = [
        "detectability.qml",
        "detectability.tif",
        "detections.geojson",
        "manifest.json",
        "report.gpkg",
        "report.html",
        "report.qgz",
        "summary.json",
        "truth.geojson",
        "zones.csv",
        "zones.geojson",
    ];
    assert_eq!(listing(&out), names);
    let before = digests(&out);

    // The manifest lists every other output with its digest, and every input.
    let m: Value =
        serde_json::from_slice(&std::fs::read(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["tool"], "clearsight");
    assert_eq!(m["version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(m["created"], "2023-11-14T22:13:20Z");
    assert!(m["command"]
        .as_str()
        .unwrap()
        .contains("report --detections"));
    assert_eq!(m["parameters"]["site"]["min_score"], 0.25);
    for (name, hash) in &before {
        if name != "manifest.json" {
            let e = m["outputs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e["path"] == *name);
            assert_eq!(e.unwrap()["sha256"], *hash, "{name}");
        }
    }
    let roles: Vec<&str> = m["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["role"].as_str().unwrap())
        .collect();
    assert_eq!(roles, ["detections", "dsm", "zones", "truth"]);
    assert_eq!(
        m["inputs"][0]["sha256"],
        sha256_file(Path::new(&sample("detections.geojson"))).unwrap()
    );

    // Without --force the earlier outputs are refused; with it, the same bytes come back.
    let again = run_env(&args, &epoch);
    assert_eq!(again.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&again.stderr).contains("--force"));
    let forced = run_env(&report_args(s(&out), &["--force"]), &epoch);
    assert!(
        forced.status.success(),
        "{}",
        String::from_utf8_lossy(&forced.stderr)
    );
    let after = digests(&out);
    for ((n, a), (_, b)) in before.iter().zip(&after) {
        if n == "manifest.json" || n == "summary.json" || n == "report.html" {
            continue; // they hold the command line, which now has --force
        }
        assert_eq!(a, b, "{n} differs between identical runs");
    }
    let copy = dir.path().join("copy");
    std::fs::create_dir(&copy).unwrap();
    for n in listing(&out) {
        std::fs::copy(out.join(&n), copy.join(&n)).unwrap();
    }
    let third = run_env(&report_args(s(&out), &["--force"]), &epoch);
    assert!(third.status.success());
    assert_eq!(digests(&out), digests(&copy), "byte-identical reruns");

    // verify: intact, then one byte changed and one file gone.
    let v = clearsight(&["verify", s(&out)]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
    let v = clearsight(&["verify", s(&out), "--inputs"]);
    assert!(v.status.success());
    assert_eq!(String::from_utf8_lossy(&v.stdout).lines().count(), 10 + 4);
    let mut z = std::fs::read(out.join("zones.geojson")).unwrap();
    z[10] ^= 1;
    std::fs::write(out.join("zones.geojson"), z).unwrap();
    std::fs::remove_file(out.join("summary.json")).unwrap();
    let v = clearsight(&["verify", s(&out)]);
    assert_eq!(v.status.code(), Some(1));
    let stdout = String::from_utf8_lossy(&v.stdout);
    let bad: Vec<&str> = stdout.lines().filter(|l| !l.starts_with("ok")).collect();
    assert_eq!(bad.len(), 2, "{stdout}");
    assert!(
        bad.iter()
            .any(|l| l.starts_with("DIFFERS  output zones.geojson")),
        "{stdout}"
    );
    assert!(
        bad.iter()
            .any(|l| l.starts_with("MISSING  output summary.json")),
        "{stdout}"
    );
    assert!(String::from_utf8_lossy(&v.stderr).contains("2 of 10 files"));
    let err = fails(&["verify", s(dir.path())]);
    assert!(err.contains("manifest"), "{err}");
}

#[test]
fn outputs_never_replace_inputs_even_with_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("rep");
    std::fs::create_dir(&out).unwrap();
    let dets = out.join("detections.geojson");
    std::fs::copy(sample("detections.geojson"), &dets).unwrap();
    let before = std::fs::read(&dets).unwrap();
    let mut args = report_args(s(&out), &["--force"]);
    let i = args.iter().position(|a| a == "--detections").unwrap();
    args[i + 1] = s(&dets).to_string();
    let o = run_env(&args, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        err.contains("over the input given as --detections"),
        "{err}"
    );
    assert_eq!(std::fs::read(&dets).unwrap(), before);
    assert_eq!(listing(&out), ["detections.geojson"]);

    // detectability: the model file is an input too.
    let model = dir.path().join("model.toml");
    std::fs::copy(root().join("samples/recall-model.toml"), &model).unwrap();
    let err = fails(&[
        "detectability",
        &sample("dsm.tif"),
        "--model",
        s(&model),
        "-o",
        s(&model),
        "--force",
    ]);
    assert!(err.contains("--model"), "{err}");
}

#[test]
fn simulate_and_detectability_are_byte_identical_and_verifiable() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    let args: Vec<String> = [
        "simulate",
        "--size-m",
        "4",
        "--gsd",
        "0.02",
        "-o",
        s(&site),
        "-q",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let epoch = [("SOURCE_DATE_EPOCH", "0")];
    assert!(run_env(&args, &epoch).status.success());
    let det = site.join("det.tif");
    let dargs: Vec<String> = [
        "detectability",
        s(&site.join("dsm.tif")),
        "-o",
        s(&det),
        "-q",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    assert!(run_env(&dargs, &epoch).status.success());
    let first = digests(&site);
    let keep: PathBuf = dir.path().join("first");
    std::fs::rename(&site, &keep).unwrap();
    assert!(run_env(&args, &epoch).status.success());
    assert!(run_env(&dargs, &epoch).status.success());
    assert_eq!(digests(&site), first);
    let v = clearsight(&["verify", s(&site.join("det.tif.manifest.json")), "--inputs"]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
    let v = clearsight(&["verify", s(&site)]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
}

/// A DSM given as a VRT mosaic: the manifest records and hashes its source tiles too,
/// and `verify --inputs` notices a tile changed after the run.
#[test]
fn a_vrt_dsm_pins_its_source_tiles_in_the_manifest() {
    let dir = tempfile::tempdir().unwrap();
    let wkt = utm36();
    let tiles = [("west.tif", 500000.0), ("east.tif", 500002.0)];
    let tile = |name: &str, x0: f64, data: Vec<f32>| {
        let gt = [x0, 0.05, 0.0, 5600000.0, 0.0, -0.05];
        write_f32(
            &dir.path().join(name),
            40,
            40,
            data,
            Some(gt),
            Some(&wkt),
            None,
        );
    };
    for (name, x0) in tiles {
        let data = (0..40 * 40)
            .map(|i| 300.0 + ((i * 7919) % 13) as f32 * 0.01)
            .collect();
        tile(name, x0, data);
    }
    let xml = |t: &str| {
        t.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
            .replace('"', "&quot;")
    };
    let sources: String = tiles
        .iter()
        .enumerate()
        .map(|(i, (name, _))| {
            format!(
                r#"<SimpleSource><SourceFilename relativeToVRT="1">{name}</SourceFilename><SourceBand>1</SourceBand><SrcRect xOff="0" yOff="0" xSize="40" ySize="40"/><DstRect xOff="{}" yOff="0" xSize="40" ySize="40"/></SimpleSource>"#,
                40 * i
            )
        })
        .collect();
    let vrt = dir.path().join("mosaic.vrt");
    std::fs::write(
        &vrt,
        format!(
            r#"<VRTDataset rasterXSize="80" rasterYSize="40"><SRS>{}</SRS><GeoTransform>500000, 0.05, 0, 5600000, 0, -0.05</GeoTransform><VRTRasterBand dataType="Float32" band="1">{sources}</VRTRasterBand></VRTDataset>"#,
            xml(&wkt)
        ),
    )
    .unwrap();
    let det = dir.path().join("det.tif");
    // 5 cm tiles: the mosaic, not the GSD, is under test.
    ok(&[
        "detectability",
        s(&vrt),
        "--allow-coarse-gsd",
        "-o",
        s(&det),
        "-q",
    ]);
    let manifest = dir.path().join("det.tif.manifest.json");
    let m: Value = serde_json::from_slice(&std::fs::read(&manifest).unwrap()).unwrap();
    let inputs: Vec<(String, PathBuf, String)> = m["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["role"].as_str().unwrap().to_string(),
                PathBuf::from(e["path"].as_str().unwrap())
                    .canonicalize()
                    .unwrap(),
                e["sha256"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let want: Vec<(String, PathBuf, String)> = std::iter::once(("DSM", vrt.clone()))
        .chain(
            tiles
                .iter()
                .map(|(name, _)| ("DSM data file", dir.path().join(name))),
        )
        .map(|(role, p)| {
            let sha = sha256_file(&p).unwrap();
            (role.to_string(), p.canonicalize().unwrap(), sha)
        })
        .collect();
    assert_eq!(inputs, want);
    let v = clearsight(&["verify", s(&manifest), "--inputs"]);
    assert!(v.status.success(), "{}", String::from_utf8_lossy(&v.stdout));
    // A tile changed after the run: the VRT itself is unchanged, the tile is not.
    tile("east.tif", 500002.0, vec![301.0f32; 40 * 40]);
    let v = clearsight(&["verify", s(&manifest), "--inputs"]);
    assert_eq!(v.status.code(), Some(1));
    let out = String::from_utf8_lossy(&v.stdout);
    let line = out.lines().find(|l| l.contains("east.tif")).unwrap_or("");
    assert!(line.starts_with("DIFFERS"), "{out}");
    assert!(
        out.lines()
            .any(|l| l.starts_with("ok") && l.contains("mosaic.vrt")),
        "{out}"
    );
}
