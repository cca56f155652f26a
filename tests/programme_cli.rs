//! `clearsight batch` and `clearsight programme` end to end on simulated sites: every
//! site run once, resumed, sharded and interrupted; the programme's ranking and pooled
//! recall checked against each site's own files; tampered, mixed and foreign folders
//! refused.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{clearsight, fails, ok};
use gdal::vector::LayerAccess;
use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap()
}

/// Simulates sites `sim1…simN` (20 m, 2 cm) in `dir`, a detector that departs from its
/// curve as field detectors do.
fn simulate(dir: &Path, n: u32) {
    for seed in 1..=n {
        ok(&[
            "simulate",
            "-q",
            "--seed",
            &seed.to_string(),
            "--size-m",
            "20",
            "--gsd",
            "0.02",
            "--field-departure",
            "-o",
            s(&dir.join(format!("sim{seed}"))),
        ]);
    }
}

/// A site list of `names` over `sim1…`, with truth on every site.
fn site_list(dir: &Path, names: &[&str]) -> PathBuf {
    let mut text = String::from("name,dsm,detections,zones,truth\n");
    for (i, n) in names.iter().enumerate() {
        let sim = format!("sim{}", i + 1);
        text.push_str(&format!(
            "{n},{sim}/dsm.tif,{sim}/detections.geojson,{sim}/zones.geojson,{sim}/truth.geojson\n"
        ));
    }
    let p = dir.join("sites.csv");
    std::fs::write(&p, text).unwrap();
    p
}

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    let o = clearsight(args);
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// Every file under `dir`, recursively, relative names.
fn tree(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).unwrap().display().to_string());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn batch_runs_every_site_resumes_and_reports_the_failing_one() {
    let dir = tempfile::tempdir().unwrap();
    simulate(dir.path(), 3);
    let csv = site_list(dir.path(), &["alpha", "beta", "gamma"]);
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("delta,sim9/dsm.tif,sim1/detections.geojson,,\n");
    std::fs::write(&csv, text).unwrap();
    let out = dir.path().join("out");
    let (code, stdout, stderr) = run(&["batch", s(&csv), "-o", s(&out), "--jobs", "2"]);
    assert_eq!(
        code,
        Some(1),
        "one site failed: exit status 1\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("FAILED")
            && stdout.contains("delta: line 5: column dsm: no such file sim9/dsm.tif"),
        "{stdout}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    for site in ["alpha", "beta", "gamma"] {
        ok(&["verify", s(&out.join(site))]);
    }
    assert!(
        !out.join("delta").exists(),
        "a failed site leaves no folder"
    );

    // The batch's report is the report: same figures as running it by hand.
    let by_hand = dir.path().join("by-hand");
    let sim = dir.path().join("sim2");
    let truth = sim.join("truth.geojson");
    common::report_site(&sim, &by_hand, &["--truth", s(&truth), "--site", "beta"]);
    assert_eq!(
        json(&out.join("beta/summary.json"))["zones"],
        json(&by_hand.join("summary.json"))["zones"]
    );

    // A programme over the batch names the site that failed instead of leaving it out.
    let err = fails(&["programme", "-o", s(&dir.path().join("p")), s(&out)]);
    assert!(
        err.contains("delta") && err.contains("no manifest.json"),
        "{err}"
    );

    // Resumed: nothing to do for the sites that verify, however OUT is spelled.
    let out_again = dir.path().join(".").join("out");
    let (code, stdout, _) = run(&["batch", s(&csv), "-o", s(&out_again)]);
    assert_eq!(code, Some(1));
    assert_eq!(stdout.matches("skipped").count(), 3, "{stdout}");
    // A changed input re-runs its site only.
    let truth = dir.path().join("sim2/truth.geojson");
    let mut t = std::fs::read(&truth).unwrap();
    t.extend_from_slice(b"\n");
    std::fs::write(&truth, t).unwrap();
    let (_, stdout, _) = run(&["batch", s(&csv), "-o", s(&out)]);
    assert!(
        stdout.contains("done     [") && stdout.contains("beta in"),
        "{stdout}"
    );
    assert_eq!(stdout.matches("skipped").count(), 2, "{stdout}");
    // Other report options re-run every site, which the batch may replace.
    let (_, stdout, _) = run(&["batch", s(&csv), "-o", s(&out), "--", "--min-score", "0.3"]);
    assert_eq!(stdout.matches("done     [").count(), 3, "{stdout}");
    assert_eq!(
        json(&out.join("alpha/summary.json"))["parameters"]["min_score"],
        0.3
    );
    let status = json(&out.join(".batch/status-1-of-1.json"));
    assert_eq!(status["sites"].as_array().unwrap().len(), 4);
    assert_eq!(status["sites"][3]["status"], "failed");
}

#[test]
fn shards_run_each_site_once_and_refuse_to_overlap() {
    let dir = tempfile::tempdir().unwrap();
    simulate(dir.path(), 3);
    let csv = site_list(dir.path(), &["a", "b", "c"]);
    let out = dir.path().join("out");
    let mut seen: Vec<String> = Vec::new();
    // Both shards at once, as a job array starts them.
    let shards: Vec<std::process::Child> = ["1/2", "2/2"]
        .iter()
        .map(|shard| {
            Command::new(env!("CARGO_BIN_EXE_clearsight"))
                .args(["-q", "batch", s(&csv), "-o", s(&out), "--shard", shard])
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for c in shards {
        let o = c.wait_with_output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for shard in ["1/2", "2/2"] {
        let status = json(&out.join(format!(".batch/status-{}-of-2.json", &shard[..1])));
        for site in status["sites"].as_array().unwrap() {
            assert_eq!(site["status"], "done");
            seen.push(site["site"].as_str().unwrap().to_string());
        }
    }
    seen.sort();
    assert_eq!(seen, ["a", "b", "c"], "each site in exactly one shard");
    // An appended row keeps every earlier row in its shard: accepted.
    let mut text = std::fs::read_to_string(&csv).unwrap();
    text.push_str("d,sim1/dsm.tif,sim1/detections.geojson,,\n");
    std::fs::write(&csv, text).unwrap();
    ok(&["batch", "-q", s(&csv), "-o", s(&out), "--shard", "2/2"]);
    assert!(
        out.join("d/manifest.json").is_file(),
        "row 4 falls to shard 2"
    );
    let before = tree(&out);
    let err = fails(&["batch", s(&csv), "-o", s(&out), "--shard", "1/3"]);
    assert!(
        err.contains("split into 2 shards") && err.contains("overlap"),
        "{err}"
    );
    // A changed site list would move sites between shards.
    let csv2 = site_list(dir.path(), &["a", "x", "c", "d"]);
    let err = fails(&["batch", s(&csv2), "-o", s(&out), "--shard", "2/2"]);
    assert!(err.contains("site list changed"), "{err}");
    assert_eq!(tree(&out), before, "a refused shard writes nothing");
    for bad in ["0/2", "3/2", "2", "a/b"] {
        let (code, _, err) = run(&["batch", s(&csv), "-o", s(&out), "--shard", bad]);
        assert_ne!(code, Some(0), "--shard {bad}");
        assert!(err.contains("1 ≤ I ≤ N"), "{bad}: {err}");
    }
}

#[test]
fn bad_site_lists_and_options_are_refused_before_any_site_runs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let csv = dir.path().join("sites.csv");
    std::fs::write(
        &csv,
        "name,dsm,detections\nnorth,a.tif,a.geojson\nNorth,b.tif,b.geojson\n",
    )
    .unwrap();
    let err = fails(&["batch", s(&csv), "-o", s(&out)]);
    assert!(err.contains("line 3") && err.contains("repeats"), "{err}");
    std::fs::write(&csv, "name,dsm,detections\nup/down,a.tif,a.geojson\n").unwrap();
    let err = fails(&["batch", s(&csv), "-o", s(&out)]);
    assert!(
        err.contains("column 'name'") && err.contains("path separator"),
        "{err}"
    );
    std::fs::write(
        &csv,
        "name,dsm,detections,weather\nn,a.tif,a.geojson,rain\n",
    )
    .unwrap();
    let err = fails(&["batch", s(&csv), "-o", s(&out)]);
    assert!(err.contains("unknown column 'weather'"), "{err}");
    std::fs::write(&csv, "name,dsm,detections\nn,a.tif,a.geojson\n").unwrap();
    let err = fails(&["batch", s(&csv), "-o", s(&out), "--", "--dsm=x.tif"]);
    assert!(err.contains("comes from the site list"), "{err}");
    assert!(!out.exists(), "nothing written");
    let err = fails(&["batch", s(&dir.path().join("none.csv")), "-o", s(&out)]);
    assert!(err.contains("none.csv"), "{err}");
}

#[test]
fn an_interrupted_batch_stops_its_sites_and_leaves_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    simulate(dir.path(), 2);
    let csv = site_list(dir.path(), &["a", "b"]);
    let out = dir.path().join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args(["batch", s(&csv), "-o", s(&out), "--jobs", "2"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until a site's report has a temporary output: the batch is mid-site.
    let start = Instant::now();
    while !tree(&out).iter().any(|n| n.contains(".partial-")) {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no temporary file appeared"
        );
        assert!(child.try_wait().unwrap().is_none(), "finished too early");
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap()
        .success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(143),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let left = tree(&out);
    assert!(!left.iter().any(|n| n.contains(".partial-")), "{left:?}");
    // No site's process outlives the batch: nothing appears afterwards.
    std::thread::sleep(Duration::from_millis(500));
    assert_eq!(tree(&out), left);
    // And the batch resumes to completion.
    ok(&["batch", s(&csv), "-o", s(&out)]);
    ok(&["verify", s(&out.join("b"))]);
}

/// Three report folders from `sim1…sim3` (truth on each), by batch.
fn three_reports(dir: &Path) -> PathBuf {
    simulate(dir, 3);
    let csv = site_list(dir, &["north", "east", "south"]);
    let out = dir.join("reports");
    ok(&["batch", s(&csv), "-o", s(&out)]);
    out
}

/// Expected remaining per ha from a zone's report properties, independently of the
/// programme's reader (none of these sites is calibrated).
/// A zone's expected remaining per ha as its report wrote it (∞: not imaged).
fn per_ha(p: &Value) -> f64 {
    match p["remaining_expected"].as_f64() {
        Some(u) => u / (p["area_m2"].as_f64().unwrap() / 1e4),
        None => f64::INFINITY,
    }
}

#[test]
fn programme_ranks_every_zone_and_pools_recall_over_the_sites() {
    let dir = tempfile::tempdir().unwrap();
    let reports = three_reports(dir.path());
    let out = dir.path().join("programme");
    let sites: Vec<PathBuf> = ["north", "east", "south"]
        .iter()
        .map(|n| reports.join(n))
        .collect();
    let mut args = vec![
        "programme",
        "-q",
        "-o",
        s(&out),
        "--title",
        "Test <programme>",
    ];
    args.extend(sites.iter().map(|p| s(p)));
    ok(&args);
    ok(&["verify", s(&out)]);
    let summary = json(&out.join("summary.json"));
    let zones = summary["zones"].as_array().unwrap();

    // Every zone of every site, in descending remaining per ha.
    let mut expected: Vec<(String, String, f64)> = Vec::new();
    for (site, dir) in ["north", "east", "south"].iter().zip(&sites) {
        for f in json(&dir.join("zones.geojson"))["features"]
            .as_array()
            .unwrap()
        {
            let p = &f["properties"];
            expected.push((
                site.to_string(),
                p["name"].as_str().unwrap().into(),
                per_ha(p),
            ));
        }
    }
    assert_eq!(zones.len(), expected.len());
    let got: Vec<(String, String, f64)> = zones
        .iter()
        .map(|z| {
            let e = expected
                .iter()
                .find(|e| e.0 == z["site"] && e.1 == z["zone"])
                .unwrap_or_else(|| panic!("unknown zone {z}"));
            e.clone()
        })
        .collect();
    for w in got.windows(2) {
        assert!(w[0].2 >= w[1].2, "not in descending order: {w:?}");
    }
    for (rank, z) in zones.iter().enumerate() {
        assert_eq!(z["programme_rank"], rank + 1);
        let e = &got[rank];
        if e.2.is_finite() {
            assert!(
                (z["remaining_expected_per_ha"].as_f64().unwrap() - e.2).abs()
                    <= 1e-9 * e.2.max(1.0)
            );
            assert!(z["remaining_hi_95_per_ha"].as_f64().unwrap() >= e.2 - 1e-9);
        }
    }

    // Pooled recall: every used truth item with a prediction, counted directly.
    let (mut n, mut found) = (0, 0);
    for dir in &sites {
        for t in json(&dir.join("summary.json"))["qa"]["truth"]
            .as_array()
            .unwrap()
        {
            if t["status"] == "used" && t["predicted"].is_number() {
                n += 1;
                found += usize::from(t["found"] == true);
            }
        }
    }
    let pooled = &summary["pooled_field_recall"]["pooled"];
    assert_eq!(pooled["n_items"], n);
    assert_eq!(pooled["n_found"], found);
    assert!((pooled["recall"].as_f64().unwrap() - found as f64 / n as f64).abs() < 1e-12);

    // The GeoPackage holds every zone in WGS84.
    let ds = gdal::Dataset::open(out.join("zones.gpkg")).unwrap();
    let layer = ds.layer_by_name("zones").unwrap();
    assert_eq!(layer.feature_count() as usize, zones.len());
    assert_eq!(layer.spatial_ref().unwrap().auth_code().unwrap(), 4326);

    // The page links each site's report, and escapes the title.
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(html.contains("Test &#60;programme&#62;") || html.contains("Test &lt;programme&gt;"));
    for site in ["north", "east", "south"] {
        let link = format!("../reports/{site}/report.html");
        assert!(html.contains(&format!("href=\"{link}\"")), "{link}");
        assert!(out.join(&link).is_file());
    }

    // The same programme whatever order the folders come in, or given as the batch's folder.
    let again = dir.path().join("again");
    let mut args = vec!["programme", "-q", "-o", s(&again)];
    args.extend(sites.iter().rev().map(|p| s(p)));
    ok(&args);
    let rank = |v: &Value| -> Vec<(Value, Value)> {
        v["zones"]
            .as_array()
            .unwrap()
            .iter()
            .map(|z| (z["site"].clone(), z["zone"].clone()))
            .collect()
    };
    assert_eq!(rank(&json(&again.join("summary.json"))), rank(&summary));
    // Given as the batch's folder, and signed: the standard minisign tool verifies it.
    let whole = dir.path().join("whole");
    let key = dir.path().join("team.key");
    ok(&["keygen", "-q", "-o", s(&key)]);
    ok(&[
        "programme",
        "-q",
        "--sign",
        s(&key),
        "-o",
        s(&whole),
        s(&reports),
    ]);
    assert_eq!(rank(&json(&whole.join("summary.json"))), rank(&summary));
    ok(&["verify", s(&whole), "--pubkey", &format!("{}.pub", s(&key))]);
    let minisign = Command::new("minisign")
        .args([
            "-Vm",
            s(&whole.join("manifest.json")),
            "-p",
            &format!("{}.pub", s(&key)),
        ])
        .output()
        .expect("minisign is needed for this test: run .ci/setup (apt-get install minisign)");
    assert!(
        minisign.status.success(),
        "{}",
        String::from_utf8_lossy(&minisign.stderr)
    );

    // In a browser: the zone table shows every zone, and nothing is fetched.
    let chromium = common::chromium::find().expect(
        "headless Chromium is needed for this test: run .ci/setup (apt-get install chromium)",
    );
    let dom = common::chromium::dump_dom(
        chromium,
        &out.join("index.html"),
        dir.path(),
        "dom",
        "1200,2000",
    );
    let table = &dom[dom.find("id=\"zones\"").unwrap()..dom.find("id=\"map\"").unwrap()];
    assert_eq!(
        table.matches("<tr>").count(),
        zones.len() + 1,
        "header and one row per zone"
    );
    let (png, urls) = common::chromium::render(
        chromium,
        &out.join("index.html"),
        dir.path(),
        "shot",
        "1200,2400",
    );
    assert!(png.starts_with(b"\x89PNG"));
    let external: Vec<&String> = urls
        .iter()
        .filter(|u| !u.starts_with("file://") && !u.starts_with("data:"))
        .collect();
    assert!(external.is_empty(), "requests left the page: {external:?}");
    // On a phone and a tablet every table is cards, nothing wider than the screen; the
    // first zone's card names its site and zone and labels its figures.
    for width in [390, 800] {
        let card = common::chromium::assert_fits_at_width(
            chromium,
            &out.join("index.html"),
            dir.path(),
            width,
        );
        for text in [
            zones[0]["site"].as_str().unwrap(),
            zones[0]["zone"].as_str().unwrap(),
        ] {
            assert!(
                card.contains(text),
                "{text} not in the card at {width} px: {card}"
            );
        }
    }
    // A touch screen shows no hover text: tapping a site's marker or a zone on the map
    // shows its card, with the site's report one tap further; a finger finds each site.
    let index = out.join("index.html");
    let (id, text) =
        common::chromium::tap_shows_card(chromium, &index, dir.path(), 390, "svg.pmap a.site");
    assert_eq!(id, "site-1");
    assert!(
        text.starts_with("north: ")
            && text.contains("most urgent zone ranks")
            && text.contains("the site's report"),
        "{text}"
    );
    let (id, text) =
        common::chromium::tap_shows_card(chromium, &index, dir.path(), 390, "svg.pmap .zones a");
    assert!(id.starts_with("site-1-zone-"), "{id}");
    assert!(
        text.starts_with("north · ") && text.contains("remaining per ha"),
        "{text}"
    );
    // The card links where the site table's row does.
    let html = std::fs::read_to_string(&index).unwrap();
    let row = r#"<td class="l name" data-label="site"><a href=""#;
    let at = html.find(row).unwrap() + row.len();
    let link = &html[at..at + html[at..].find('"').unwrap()];
    assert!(link.ends_with("north/report.html"), "{link}");
    let report_link = format!(r#"<a href="{link}">the site's report</a>"#);
    assert!(html.contains(&report_link), "{report_link}");
    let taps = common::chromium::finger_taps(
        chromium,
        &index,
        dir.path(),
        390,
        "svg.pmap a.site",
        "svg.pmap .scalebar",
    );
    assert_eq!(taps.len(), sites.len());
    assert!(taps.iter().all(|t| t.width >= 24.0), "{taps:?}");
    // The simulated sites lie on one another: the one drawn last, on top, takes the
    // taps about its centre.
    assert_eq!(taps.last().unwrap().own, 4, "{taps:?}");
    // The hit circles take taps but are not seen.
    let seen = common::chromium::probe_at_width(
        chromium,
        &index,
        dir.path(),
        390,
        "var c = getComputedStyle(document.querySelector('svg.pmap .hit')); report(c.fill + ' ' + c.stroke);",
    );
    assert_eq!(seen.trim(), "none none", "{seen}");
    for label in [
        "expected remaining / ha",
        "95 % interval / ha",
        "field recall / predicted",
    ] {
        assert!(dom.contains(&format!("data-label=\"{label}\"")), "{label}");
    }
}

#[test]
fn programme_refuses_tampered_mixed_and_foreign_folders() {
    let dir = tempfile::tempdir().unwrap();
    let reports = three_reports(dir.path());
    let out = dir.path().join("programme");

    // A figure edited after the report was written.
    let summary = reports.join("east/summary.json");
    let text = std::fs::read_to_string(&summary).unwrap();
    std::fs::write(
        &summary,
        text.replacen("\"n_found\": ", "\"n_found\": 1", 1),
    )
    .unwrap();
    let err = fails(&["programme", "-o", s(&out), s(&reports)]);
    assert!(
        err.contains("east") && err.contains("summary.json (changed)"),
        "{err}"
    );
    assert!(!out.exists(), "nothing written");
    ok(&[
        "programme",
        "-q",
        "--exclude-failing",
        "-o",
        s(&out),
        s(&reports),
    ]);
    let p = json(&out.join("summary.json"));
    assert_eq!(p["sites"].as_array().unwrap().len(), 2);
    assert!(p["excluded"][0]["folder"]
        .as_str()
        .unwrap()
        .ends_with("east"));
    assert!(std::fs::read_to_string(out.join("index.html"))
        .unwrap()
        .contains("Left out"));
    std::fs::write(&summary, text).unwrap();

    // A report kept in its own CRS (--native-crs): its zones come back in WGS84, where
    // the WGS84 report of the same site has them.
    let sim = dir.path().join("sim3");
    let native = dir.path().join("native");
    let truth = sim.join("truth.geojson");
    common::report_site(
        &sim,
        &native,
        &["--native-crs", "--truth", s(&truth), "--site", "south"],
    );
    assert!(json(&native.join("zones.geojson"))["crs"].is_object());
    let pn = dir.path().join("p-native");
    ok(&["programme", "-q", "-o", s(&pn), s(&native)]);
    let pw = dir.path().join("p-wgs84");
    ok(&["programme", "-q", "-o", s(&pw), s(&reports.join("south"))]);
    let coords = |p: &Path| -> Vec<f64> {
        let fc = json(&p.join("zones.geojson"));
        let mut v = Vec::new();
        fn walk(c: &Value, v: &mut Vec<f64>) {
            match c {
                Value::Number(n) => v.push(n.as_f64().unwrap()),
                Value::Array(a) => a.iter().for_each(|x| walk(x, v)),
                _ => {}
            }
        }
        for f in fc["features"].as_array().unwrap() {
            walk(&f["geometry"]["coordinates"], &mut v);
        }
        v
    };
    let (a, b) = (coords(&pn), coords(&pw));
    assert_eq!(a.len(), b.len());
    assert!(
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-9),
        "native vs WGS84 zones differ"
    );
    assert!(b.iter().all(|v| v.abs() <= 180.0), "longitude/latitude");

    // Another recall model on one site.
    let model = common::root().join("samples/recall-model.toml");
    let other = dir.path().join("other-model");
    common::report_site(&sim, &other, &["--model", s(&model)]);
    let mixed = dir.path().join("mixed");
    let err = fails(&[
        "programme",
        "-o",
        s(&mixed),
        s(&reports.join("north")),
        s(&other),
    ]);
    assert!(
        err.contains("different recall models") && err.contains("--allow-mixed-models"),
        "{err}"
    );
    ok(&[
        "programme",
        "-q",
        "--allow-mixed-models",
        "-o",
        s(&mixed),
        s(&reports.join("north")),
        s(&other),
    ]);
    let w = json(&mixed.join("summary.json"))["warnings"].to_string();
    assert!(w.contains("different recall models"), "{w}");

    // A folder that is not a report, one given twice, and the output inside a site.
    let err = fails(&[
        "programme",
        "-o",
        s(&dir.path().join("p2")),
        s(&dir.path().join("sim1")),
    ]);
    assert!(err.contains("not a report folder"), "{err}");
    let north = reports.join("north");
    let err = fails(&[
        "programme",
        "-o",
        s(&dir.path().join("p3")),
        s(&north),
        s(&north),
    ]);
    assert!(err.contains("same report"), "{err}");
    let err = fails(&["programme", "-o", s(&north), s(&north)]);
    assert!(err.contains("its own folder"), "{err}");
    let err = fails(&["programme", "-o", s(&north), s(&reports.join("east"))]);
    assert!(
        err.contains("a site's manifest") || err.contains("exists"),
        "{err}"
    );
    // A bag and its data/ folder are one bundle.
    let bag = dir.path().join("bag");
    common::report_site(&sim, &bag, &["--bagit"]);
    let err = fails(&[
        "programme",
        "-o",
        s(&dir.path().join("p5")),
        s(&bag),
        s(&bag.join("data")),
    ]);
    assert!(err.contains("same report"), "{err}");
    ok(&["programme", "-q", "-o", s(&dir.path().join("p6")), s(&bag)]);
    // A programme is not a site: not when given, nor inside the batch's folder it pools.
    let inside = reports.join("programme");
    ok(&["programme", "-q", "-o", s(&inside), s(&reports)]);
    ok(&["programme", "-q", "--force", "-o", s(&inside), s(&reports)]);
    assert_eq!(
        json(&inside.join("summary.json"))["sites"]
            .as_array()
            .unwrap()
            .len(),
        3
    );
    let err = fails(&["programme", "-o", s(&dir.path().join("p4")), s(&inside)]);
    assert!(err.contains("not a report's summary"), "{err}");
}

/// Each site's `remaining_model.evidence`, read back as the density fit reads it.
fn evidence(summary: &Value) -> Vec<clearsight::survey::remaining::ZoneEvidence> {
    let records: Vec<clearsight::survey::remaining::EvidenceRecord> =
        serde_json::from_value(summary["remaining_model"]["evidence"].clone()).unwrap();
    records.iter().map(|r| r.to_evidence().unwrap()).collect()
}

#[test]
fn programme_pools_the_density_over_its_sites_and_gives_it_back_to_the_batch() {
    use clearsight::survey::remaining::{fit_density, DensityGamma, Hyperprior};
    let dir = tempfile::tempdir().unwrap();
    let reports = three_reports(dir.path());
    let names = ["north", "east", "south"];
    let summaries: Vec<Value> = names
        .iter()
        .map(|n| json(&reports.join(n).join("summary.json")))
        .collect();
    // Every zone of every site in one fit, through the single-site entry point.
    let all: Vec<_> = summaries.iter().flat_map(evidence).collect();
    let want = fit_density(&all, &Hyperprior::default()).unwrap();
    let out = dir.path().join("programme");
    let (code, _, err) = run(&["programme", "-o", s(&out), s(&reports)]);
    assert_eq!(code, Some(0), "{err}");
    let pooled = json(&out.join("summary.json"))["density_pooled"].clone();
    let imaged = all.iter().filter(|z| !z.not_imaged()).count();
    assert_eq!(pooled["zones"].as_u64().unwrap() as usize, imaged);
    assert_eq!(pooled["sites"], serde_json::json!(names));
    let got: DensityGamma = serde_json::from_value(pooled["density"].clone()).unwrap();
    assert_eq!(got, want);
    assert_eq!(
        pooled["density_mean_per_ha"],
        serde_json::json!(want.mean_per_ha())
    );
    // No site was reported with it yet; the command and the page say how.
    assert_eq!(pooled["reported_with_it"], serde_json::json!([]));
    let options: Vec<String> = serde_json::from_value(pooled["report_options"].clone()).unwrap();
    assert_eq!(options[0], "--density-prior");
    let shown = options.join(" ");
    assert!(err.contains(&shown), "{err}");
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(page.contains("id=\"density\"") && page.contains(&shown));
    // The batch again with those options: every site's figures use them...
    let csv = dir.path().join("sites.csv");
    let mut args = vec!["-q", "--force", "batch", s(&csv), "-o", s(&reports), "--"];
    args.extend(options.iter().map(String::as_str));
    ok(&args);
    let empty = options.get(3).map(|e| e.parse().unwrap());
    let given = DensityGamma::parse_prior(&options[1], empty).unwrap();
    // The range summary.json states is the one the options give back.
    let range = &pooled["range_90_per_ha"];
    assert_eq!(range[0].as_f64().unwrap(), given.quantile_per_ha(0.05));
    assert_eq!(range[1].as_f64().unwrap(), given.quantile_per_ha(0.95));
    for (n, before) in names.iter().zip(&summaries) {
        let after = json(&reports.join(n).join("summary.json"));
        let model = &after["remaining_model"];
        assert_eq!(model["density_source"], "given", "{n}");
        let used: DensityGamma = serde_json::from_value(model["density"].clone()).unwrap();
        assert_eq!(used, given, "{n}");
        // ...and what the fit reads of each zone does not depend on the density.
        assert_eq!(
            model["evidence"], before["remaining_model"]["evidence"],
            "{n}"
        );
    }
    // ...which the programme then says, with the same pooled fit.
    ok(&["-q", "--force", "programme", "-o", s(&out), s(&reports)]);
    let again = json(&out.join("summary.json"))["density_pooled"].clone();
    assert_eq!(again["density"], pooled["density"]);
    assert_eq!(again["reported_with_it"], serde_json::json!(names));
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(
        page.contains("Every site&#39;s figures were made with it."),
        "{page}"
    );
}

#[test]
fn a_bad_density_prior_is_refused_naming_the_option_and_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    simulate(dir.path(), 1);
    let sim = dir.path().join("sim1");
    let base = |extra: &[&str]| {
        let mut args: Vec<String> = [
            "report",
            "-q",
            "--dsm",
            s(&sim.join("dsm.tif")),
            "--detections",
            s(&sim.join("detections.geojson")),
            "-o",
            s(&dir.path().join("out")),
        ]
        .iter()
        .map(|a| a.to_string())
        .collect();
        args.extend(extra.iter().map(|a| a.to_string()));
        args
    };
    let run_with = |extra: &[&str]| {
        let args = base(extra);
        run(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    // A share of empty zones of 1 or more, or a range the wrong way round.
    for (extra, names) in [
        (
            &["--density-prior", "5-200", "--density-empty", "1"][..],
            "--density-empty 1: ",
        ),
        (&["--density-prior", "200-5"][..], "--density-prior 200-5: "),
    ] {
        let (code, _, err) = run_with(extra);
        assert_eq!(code, Some(1), "{extra:?}: {err}");
        assert!(err.contains(names), "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // A share of empty zones without the range it qualifies.
    let (code, _, err) = run_with(&["--density-empty", "0.4"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--density-prior"), "{err}");
    assert!(!dir.path().join("out").exists(), "nothing is written");
}
