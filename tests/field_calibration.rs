//! Issue 11: field calibration through the real binary. Truth from simulated QA sites
//! (whose field detector departs from its curve by site) calibrates the map; reports
//! made with the calibrated model carry intervals that hold the true counts; bad inputs
//! are refused with the reason; the paper's Table 1 calibrates from its aggregated rows.

mod common;

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use common::*;
use serde_json::Value;

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn model() -> PathBuf {
    root().join("samples/recall-model.toml")
}

/// A simulated site with a field detector, reported (with truth when `truth`).
fn site(dir: &Path, seed: u64, truth: bool, model: &Path) -> PathBuf {
    site_with(dir, seed, truth, model, &[])
}

/// [`site`] with more report flags.
fn site_with(dir: &Path, seed: u64, truth: bool, model: &Path, extra: &[&str]) -> PathBuf {
    let sim = dir.join(format!("sim{seed}"));
    ok(&[
        "simulate",
        "-q",
        "--seed",
        &seed.to_string(),
        "--size-m",
        "16",
        "--gsd",
        "0.02",
        "--field-departure",
        "-o",
        s(&sim),
    ]);
    let rep = dir.join(format!("rep{seed}"));
    let mut args: Vec<String> = vec!["report".into(), "-q".into()];
    for (flag, path) in [
        ("--dsm", sim.join("dsm.tif")),
        ("--detections", sim.join("detections.geojson")),
        ("--zones", sim.join("zones.geojson")),
        ("--model", model.to_path_buf()),
        ("-o", rep.clone()),
    ] {
        args.push(flag.into());
        args.push(s(&path).into());
    }
    if truth {
        args.push("--truth".into());
        args.push(s(&sim.join("truth.geojson")).into());
    }
    args.extend(extra.iter().map(|e| e.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&refs);
    rep
}

/// Eight QA sites and their calibration, made once for the tests that need them.
struct Trained {
    dir: tempfile::TempDir,
    bundles: Vec<PathBuf>,
    model: PathBuf,
    stdout: String,
}

fn trained() -> &'static Trained {
    static T: OnceLock<Trained> = OnceLock::new();
    T.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let bundles: Vec<PathBuf> = (11..19)
            .map(|seed| site(dir.path(), seed, true, &model()))
            .collect();
        let out = dir.path().join("field.toml");
        let mut args = vec!["calibrate".to_string()];
        for b in &bundles {
            args.push("--field".into());
            args.push(s(b).into());
        }
        args.extend(["--model", s(&model()), "-o", s(&out), "--plot"].map(String::from));
        args.push(s(&dir.path().join("field.html")).into());
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = ok(&refs);
        Trained {
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            model: out,
            bundles,
            dir,
        }
    })
}

#[test]
fn calibrating_on_qa_sites_writes_a_model_that_reads_back() {
    let t = trained();
    let m = clearsight::model::RecallModel::from_file(&t.model).unwrap();
    let base = clearsight::model::RecallModel::from_file(&model()).unwrap();
    assert_eq!(
        m.classes, base.classes,
        "the base model's classes and curves are kept"
    );
    let c = m
        .field_calibration
        .as_ref()
        .expect("a [field_calibration] table");
    assert_eq!(c.sites, 8);
    assert_eq!(c.bundles.len(), 8);
    assert!(c.items > 100, "{}", c.items);
    assert_eq!(c.coefficients.len(), c.method.n_params(c.classes.len()));
    // Every form was scored by leaving sites out; the chosen one scores best of the fitted.
    let best = c
        .selection
        .iter()
        .filter(|r| r.form.is_fitted())
        .filter_map(|r| r.held_out_log_likelihood)
        .fold(f64::NEG_INFINITY, f64::max);
    let chosen = c.selection.iter().find(|r| r.form == c.method).unwrap();
    assert_eq!(chosen.held_out_log_likelihood, Some(best));
    let identity = c
        .selection
        .iter()
        .find(|r| r.form.name() == "identity")
        .unwrap();
    assert!(
        identity.held_out_log_likelihood.unwrap() < best,
        "the map as it is fits worse"
    );
    // Each bundle's manifest digest is recorded.
    for (b, r) in t.bundles.iter().zip(&c.bundles) {
        let sha =
            clearsight::io::evidence::provenance::sha256_file(&b.join("manifest.json")).unwrap();
        assert_eq!(r.manifest_sha256, sha);
    }
    assert!(
        t.stdout.contains("chosen:") && t.stdout.contains("left out in turn"),
        "{}",
        t.stdout
    );
    let page = std::fs::read_to_string(t.dir.path().join("field.html")).unwrap();
    // Self-contained: no request possible, no link out (the SVG namespace is no request).
    assert!(page.contains("Content-Security-Policy") && !page.contains("https://"));
    assert_eq!(
        page.matches("http://").count(),
        page.matches("xmlns=\"http://www.w3.org/2000/svg\"").count()
    );
    assert!(page.contains("Reliability") && page.contains("<svg"));
    // Each reference item records the zone it is counted in, and the zones tell the
    // spread between the zones of a site.
    let zones = json(&t.bundles[0].join("zones.geojson"));
    // The ground outside every zone is the summary's "outside" row.
    let mut ids: Vec<&str> = zones["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["properties"]["id"].as_str().unwrap())
        .collect();
    ids.push("outside");
    let truth = json(&t.bundles[0].join("truth.geojson"));
    let recorded: std::collections::BTreeSet<&str> = truth["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["properties"]["zone"].as_str().unwrap())
        .collect();
    assert!(recorded.len() >= 2, "{recorded:?}");
    assert!(
        recorded.iter().all(|z| ids.contains(z)),
        "{recorded:?} in {ids:?}"
    );
    let per_site = ids.len();
    assert!(
        c.tau_zone_from >= 2 * 8 && c.tau_zone_from <= per_site * 8,
        "{} QA zones",
        c.tau_zone_from
    );
    assert!(c.tau_zone.is_finite() && c.formula.contains("v_zone"));
    assert!(t.stdout.contains("tau_zone = "), "{}", t.stdout);
    assert!(page.contains("τ zone"));
    // A negative spread in a model file is refused, naming the key.
    let text = std::fs::read_to_string(&t.model).unwrap();
    let line = text.lines().find(|l| l.starts_with("tau_zone =")).unwrap();
    let bad = text.replace(line, "tau_zone = -0.5");
    let e = clearsight::model::RecallModel::from_toml_str(&bad, "field.toml").unwrap_err();
    assert!(e.to_string().contains("tau_zone = -0.5"), "{e}");
}

#[test]
fn a_calibrated_report_carries_intervals_and_ranks_by_them() {
    let t = trained();
    let dir = tempfile::tempdir().unwrap();
    let rep = site(dir.path(), 31, false, &t.model);
    let sum = json(&rep.join("summary.json"));
    assert_eq!(sum["field_calibration"]["sites"], 8);
    // The zone spread the figures carry, as the model file has it.
    let m = clearsight::model::RecallModel::from_file(&t.model).unwrap();
    let c = m.field_calibration.unwrap();
    assert_eq!(
        sum["field_calibration"]["tau_zone"].as_f64(),
        Some(c.tau_zone)
    );
    assert_eq!(
        sum["field_calibration"]["tau_zone_from"].as_u64(),
        Some(c.tau_zone_from as u64)
    );
    let mut prev: Option<f64> = None;
    for z in sum["zones"].as_array().unwrap() {
        let c = &z["estimate"]["calibrated"];
        let (lo, hi) = (
            c["interval_95"][0].as_u64().unwrap(),
            c["interval_95"][1].as_u64().unwrap(),
        );
        let n = z["estimate"]["n_found"].as_u64().unwrap();
        assert!(lo >= n && hi >= lo, "{c}");
        let p = c["p_remaining"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&p));
        let total = c["expected_total"].as_f64().unwrap();
        let det = c["effective_detectability"].as_f64().unwrap();
        if n > 0 {
            assert!(total >= n as f64 && det > 0.0 && det < 1.0);
        }
        assert_eq!(c["draws"], 2000);
        // Ranked by what remains per ha, descending.
        let r = &z["estimate"]["remaining"];
        let u = r["expected_per_ha"].as_f64().unwrap();
        if let Some(pu) = prev {
            assert!(u <= pu + 1e-12, "ranking {pu} then {u}");
        }
        prev = Some(u);
        let e = r["expected"].as_f64().unwrap();
        assert!(e >= r["p_any"].as_f64().unwrap());
    }
    assert_eq!(sum["calibration"], "field");
    let zones = json(&rep.join("zones.geojson"));
    let props = &zones["features"][0]["properties"];
    assert!(props["remaining_hi_95"].is_u64() && props["remaining_p_any"].is_number());
    let page = std::fs::read_to_string(rep.join("report.html")).unwrap();
    assert!(page.contains("calibrated with field truth") && page.contains("95 % interval"));
    // Seeded draws: a rerun is byte-identical but for the time stamps.
    let again = dir.path().join("again");
    let m = t.model.clone();
    let sim = dir.path().join("sim31");
    for out in [&rep, &again] {
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_clearsight"))
            .env("SOURCE_DATE_EPOCH", "1700000000")
            .args(["report", "-q", "--force", "--dsm"])
            .arg(sim.join("dsm.tif"))
            .arg("--detections")
            .arg(sim.join("detections.geojson"))
            .arg("--zones")
            .arg(sim.join("zones.geojson"))
            .arg("--model")
            .arg(&m)
            .arg("-o")
            .arg(out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    for f in ["summary.json", "zones.geojson", "report.html"] {
        let a = std::fs::read_to_string(rep.join(f)).unwrap();
        let b = std::fs::read_to_string(again.join(f)).unwrap();
        assert_eq!(
            a.replace(s(&rep), "OUT"),
            b.replace(s(&again), "OUT"),
            "{f}"
        );
    }
}

#[test]
fn a_report_without_a_calibration_of_its_own_uses_table_1_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let rep = site(dir.path(), 41, true, &model());
    let page = std::fs::read_to_string(rep.join("report.html")).unwrap();
    assert!(
        page.contains("calibrated with the paper&#39;s Table 1")
            || page.contains("calibrated with the paper's Table 1"),
        "no word on the default calibration"
    );
    assert!(
        page.contains("clearsight calibrate --field"),
        "no command to calibrate"
    );
    let sum = json(&rep.join("summary.json"));
    assert_eq!(sum["calibration"], "table1");
    assert!(sum["field_calibration"].is_null());
    assert!(sum["zones"][0]["estimate"]["calibrated"].is_object());
}

#[test]
fn a_report_on_the_map_as_is_says_what_it_assumes() {
    let dir = tempfile::tempdir().unwrap();
    let rep = site_with(dir.path(), 41, true, &model(), &["--map-as-is"]);
    let page = std::fs::read_to_string(rep.join("report.html")).unwrap();
    assert!(
        page.contains("trust the detectability map as it is"),
        "no trust note"
    );
    assert!(page.contains("in 0 of 9"), "Table 1 evidence missing");
    assert!(
        page.contains("On this site&#39;s") || page.contains("On this site's"),
        "this site's QA missing"
    );
    let sum = json(&rep.join("summary.json"));
    assert!(sum["field_calibration"].is_null());
    assert!(sum["zones"][0]["estimate"]["calibrated"].is_null());
}

#[test]
fn table_1_calibrates_and_each_environment_is_held_out() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t1.toml");
    let o = ok(&[
        "calibrate",
        "--field-table",
        s(&root().join("samples/paper-table1.csv")),
        "-o",
        s(&out),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    // The uncalibrated bound held in none of the nine (field::table1); calibrated from
    // the other eight, each environment's interval holds its count in at least eight.
    let line = stdout
        .lines()
        .find(|l| l.contains("the interval holds the count at"))
        .unwrap_or_else(|| panic!("{stdout}"));
    let held: usize = line
        .split_whitespace()
        .rev()
        .nth(3)
        .unwrap()
        .parse()
        .unwrap();
    assert!(held >= 8, "{line}");
    let m = clearsight::model::RecallModel::from_file(&out).unwrap();
    let c = m.field_calibration.unwrap();
    assert_eq!((c.sites, c.items, c.found), (9, 751, 591));
    // Field recall runs below the map: the calibrated probability at a prediction of
    // 0.99 is well under it.
    assert!(c.probability_at_mode(0.99, 0.01, 0) < 0.95);
}

#[test]
fn bad_field_inputs_are_refused_with_the_reason() {
    let t = trained();
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let out = d.join("m.toml");
    let calibrate = |extra: &[&str]| {
        let mut a = vec!["calibrate", "-o", s(&out)];
        a.extend_from_slice(extra);
        let e = fails(&a);
        assert!(!out.exists(), "nothing written on error");
        e
    };
    // A report without truth.
    let plain = site(d, 51, false, &model());
    let e = calibrate(&["--field", s(&plain)]);
    assert!(e.contains("without --truth"), "{e}");
    // A tampered bundle: its manifest no longer matches.
    let tampered = d.join("tampered");
    common::copy_tree(&t.bundles[0], &tampered);
    let truth = tampered.join("truth.geojson");
    let text =
        std::fs::read_to_string(&truth)
            .unwrap()
            .replacen("\"found\":false", "\"found\":true", 1);
    std::fs::write(&truth, text).unwrap();
    let e = calibrate(&["--field", s(&tampered), "--field", s(&t.bundles[1])]);
    assert!(
        e.contains("manifest check fails") && e.contains("truth.geojson"),
        "{e}"
    );
    // The same bundle twice.
    let e = calibrate(&["--field", s(&t.bundles[0]), "--field", s(&t.bundles[0])]);
    assert!(e.contains("same bundle"), "{e}");
    // Another model than --model.
    let e = calibrate(&[
        "--field",
        s(&t.bundles[0]),
        "--model",
        s(&root().join("samples/../samples/paper-table1.csv")),
    ]);
    assert!(e.contains("model"), "{e}");
    std::fs::write(
        d.join("other.toml"),
        "[[class]]\nname = \"X\"\nheight = \"3cm\"\nk = -0.2\nx0 = 30\n",
    )
    .unwrap();
    let e = calibrate(&[
        "--field",
        s(&t.bundles[0]),
        "--model",
        s(&d.join("other.toml")),
    ]);
    assert!(e.contains("another model"), "{e}");
    // Field tables: bad rows name the line and column; all found cannot calibrate.
    let table = |name: &str, body: &str| {
        let p = d.join(name);
        std::fs::write(&p, format!("name,predicted,hv_m,found,present\n{body}")).unwrap();
        p
    };
    let e = calibrate(&["--field-table", s(&table("a.csv", "A,97,0.01,5,10\n"))]);
    assert!(e.contains("line 2") && e.contains("predicted"), "{e}");
    let e = calibrate(&["--field-table", s(&table("b.csv", "A,0.9,0.01,11,10\n"))]);
    assert!(e.contains("more than present"), "{e}");
    let e = calibrate(&[
        "--field-table",
        s(&table("c.csv", "A,0.9,0.01,10,10\nB,0.8,0.02,20,20\n")),
    ]);
    assert!(e.contains("all 30 reference items were found"), "{e}");
    // Separated: found exactly where the prediction is high.
    let e = calibrate(&[
        "--field-table",
        s(&table(
            "d.csv",
            "A,0.95,0.01,40,40\nB,0.2,0.1,0,40\nC,0.9,0.01,30,30\n",
        )),
    ]);
    assert!(e.contains("separated") || e.contains("diverges"), "{e}");
}

#[test]
fn one_site_or_few_items_fit_with_a_warning() {
    let t = trained();
    let dir = tempfile::tempdir().unwrap();
    // The demo site: one site, 52 reference items.
    let demo = |f: &str| root().join("samples/demo-site").join(f);
    let rep = dir.path().join("demo");
    ok(&[
        "report",
        "-q",
        "--dsm",
        s(&demo("dsm.tif")),
        "--detections",
        s(&demo("detections.geojson")),
        "--zones",
        s(&demo("zones.geojson")),
        "--truth",
        s(&demo("truth.geojson")),
        "--model",
        s(&model()),
        "-o",
        s(&rep),
    ]);
    let out = dir.path().join("one.toml");
    let o = ok(&["calibrate", "--field", s(&rep), "-o", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("one site only"), "{err}");
    assert!(err.contains("fewer than 100"), "{err}");
    let c = clearsight::model::RecallModel::from_file(&out)
        .unwrap()
        .field_calibration
        .unwrap();
    // With one site the spread between sites comes from the prior: its 97.5 % point is
    // far above what eight sites give.
    let eight = clearsight::model::RecallModel::from_file(&t.model)
        .unwrap()
        .field_calibration
        .unwrap();
    assert!(
        c.tau_ci95[1] > eight.tau_ci95[1],
        "{} vs {}",
        c.tau_ci95[1],
        eight.tau_ci95[1]
    );
}

/// The coverage study at small scale (`bench/coverage` runs it at full scale): test
/// sites the calibration never saw, every zone's interval against its true count.
#[test]
fn calibrated_intervals_hold_the_true_counts_on_new_sites() {
    let t = trained();
    let dir = tempfile::tempdir().unwrap();
    let (mut zones, mut held, mut bound_held, mut total, mut truth) = (0, 0, 0, 0.0, 0);
    for seed in 61..67 {
        let rep = site(dir.path(), seed, false, &t.model);
        let sim = dir.path().join(format!("sim{seed}"));
        let mines = json(&sim.join("truth.geojson"));
        let sum = json(&rep.join("summary.json"));
        for z in json(&sim.join("zones.geojson"))["features"]
            .as_array()
            .unwrap()
        {
            let ring = common::ring(z["geometry"]["coordinates"][0].as_array().unwrap());
            let n_true = mines["features"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|m| {
                    let c = &m["geometry"]["coordinates"];
                    common::inside(&ring, c[0].as_f64().unwrap(), c[1].as_f64().unwrap())
                })
                .count() as u64;
            let id = &z["properties"]["id"];
            let e = &sum["zones"]
                .as_array()
                .unwrap()
                .iter()
                .find(|r| &r["id"] == id)
                .unwrap()["estimate"];
            let c = &e["calibrated"];
            let (lo, hi) = (
                c["interval_95"][0].as_u64().unwrap(),
                c["interval_95"][1].as_u64().unwrap(),
            );
            zones += 1;
            held += (lo <= n_true && n_true <= hi) as usize;
            bound_held += e["upper_bound"]["count"]
                .as_u64()
                .is_some_and(|b| n_true <= b) as usize;
            total += c["expected_total"].as_f64().unwrap();
            truth += n_true;
        }
    }
    // At this scale (eight QA sites of 16 m, 21 mines each) the calibration is loose and
    // its intervals wide; bench/coverage measures the figures at full scale.
    assert_eq!(zones, 30);
    assert!(held >= 27, "calibrated intervals held {held} of {zones}");
    assert!(
        held >= bound_held,
        "calibrated {held} vs uncalibrated bound {bound_held}"
    );
    let ratio = total / truth as f64;
    assert!(
        (0.8..1.5).contains(&ratio),
        "calibrated total {total:.1} for {truth} present"
    );
}

/// Issue 30: a field table's rows are items of the model's default class, not of its
/// first class; a `class` column gives each row its own; a class the model does not
/// have is refused, naming the file, line and column.
#[test]
fn a_field_table_belongs_to_the_default_class_or_its_class_column() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let model = d.join("two.toml");
    // Two classes; the default is the second.
    std::fs::write(
        &model,
        "detector = \"test\"\ndefault_class = \"PMN-2\"\n\n[[class]]\nname = \"PFM-1\"\nheight = \"2cm\"\nk = -0.132379\nx0 = 35.80863\n\n[[class]]\nname = \"PMN-2\"\nheight = \"5.4cm\"\nk = -0.132379\nx0 = 35.80863\n",
    )
    .unwrap();
    let table1 = std::fs::read_to_string(root().join("samples/paper-table1.csv")).unwrap();
    let calibrated = |name: &str, text: &str| {
        let t = d.join(format!("{name}.csv"));
        std::fs::write(&t, text).unwrap();
        let out = d.join(format!("{name}.toml"));
        ok(&[
            "calibrate",
            "-q",
            "--field-table",
            s(&t),
            "--model",
            s(&model),
            "-o",
            s(&out),
        ]);
        clearsight::model::RecallModel::from_file(&out)
            .unwrap()
            .field_calibration
            .unwrap()
    };
    // No class column: every item is PMN-2's (the mix a report's counts assume).
    let c = calibrated("default", &table1);
    assert!(c.settings.is_none(), "a table records no map settings");
    assert_eq!(c.classes, vec!["PFM-1", "PMN-2"]);
    assert_eq!(c.class_mix, vec![0.0, 1.0]);
    assert!(
        c.warnings
            .iter()
            .any(|w| w.contains("class PFM-1 has no field truth")),
        "{:?}",
        c.warnings
    );
    // A class column: rows of each class; the mix is their share of items present,
    // counted here from the table: Tarp, Dirt, Gravel are PFM-1 (75 + 100 + 75 of 751).
    let mut with_class = String::new();
    for (i, line) in table1.lines().enumerate() {
        let class = match i {
            0 => "class",
            1..=3 => "PFM-1",
            _ => "PMN-2",
        };
        with_class.push_str(&format!("{line},{class}\n"));
    }
    let c = calibrated("column", &with_class);
    let pfm: f64 = 250.0 / 751.0;
    assert!((c.class_mix[0] - pfm).abs() < 1e-12, "{:?}", c.class_mix);
    assert!(
        (c.class_mix[1] - (1.0 - pfm)).abs() < 1e-12,
        "{:?}",
        c.class_mix
    );
    // A class the model does not have, or an empty one: refused, nothing written.
    let out = d.join("bad.toml");
    for (body, want) in [
        (
            "Tarp,0.99,0.01,70,75,PMA-9\n",
            "'PMA-9' is not a class of the model (PFM-1, PMN-2)",
        ),
        ("Tarp,0.99,0.01,70,75,\n", "column 'class': '' is empty"),
    ] {
        let t = d.join("bad.csv");
        std::fs::write(
            &t,
            format!("name,predicted,hv_m,found,present,class\n{body}"),
        )
        .unwrap();
        let e = fails(&[
            "calibrate",
            "--field-table",
            s(&t),
            "--model",
            s(&model),
            "-o",
            s(&out),
        ]);
        assert!(e.contains(want) && e.contains("bad.csv line 2"), "{e}");
        assert!(!out.exists());
    }
}

/// Issue 30: a calibration records the map settings of its QA reports, and a report
/// made with other settings is refused naming each, or with
/// --allow-calibration-mismatch runs with a warning naming each.
#[test]
fn a_report_on_other_cells_than_its_calibration_is_refused_or_warned_of() {
    let t = trained();
    let m = clearsight::model::RecallModel::from_file(&t.model).unwrap();
    let set = m
        .field_calibration
        .unwrap()
        .settings
        .expect("settings recorded");
    // The QA reports were made with the defaults, on the shipped model's classes.
    assert_eq!(
        (set.cell_m, set.sigma_m, set.min_valid_frac),
        (0.5, Some(0.125), Some(0.5))
    );
    let base = clearsight::model::RecallModel::from_file(&model()).unwrap();
    assert_eq!(set.classes.len(), base.classes.len());
    for (a, b) in set.classes.iter().zip(&base.classes) {
        assert_eq!(
            (&a.name, a.height_m, a.k, a.x0),
            (&b.name, b.height_m, b.curve.k, b.curve.x0)
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let sim = d.join("sim");
    ok(&[
        "simulate",
        "-q",
        "--seed",
        "31",
        "--size-m",
        "16",
        "--gsd",
        "0.02",
        "-o",
        s(&sim),
    ]);
    let report = |out: &Path, extra: &[&str]| {
        let mut a: Vec<String> = vec!["report".into()];
        for (flag, p) in [
            ("--dsm", sim.join("dsm.tif")),
            ("--detections", sim.join("detections.geojson")),
            ("--zones", sim.join("zones.geojson")),
            ("--model", t.model.clone()),
            ("-o", out.to_path_buf()),
        ] {
            a.push(flag.into());
            a.push(s(&p).into());
        }
        a.extend(extra.iter().map(|e| e.to_string()));
        a
    };
    let shift = "cell side (--cell): 0.5 m in the calibration, 1 m here";
    // 1 m cells: refused, naming the setting and the fix; nothing written.
    let out = d.join("rep1");
    let a = report(&out, &["-q", "--cell", "1m"]);
    let e = fails(&refs(&a));
    assert!(
        e.contains(shift)
            && e.contains("--cell 0.5 m")
            && e.contains("--allow-calibration-mismatch"),
        "{e}"
    );
    assert!(!e.contains("σ (--sigma)"), "σ did not change: {e}");
    assert!(!out.join("summary.json").exists() && !out.join("detectability.tif").exists());
    // With the flag: it runs, and says so in summary.json and on the terminal.
    let a = report(&out, &["--cell", "1m", "--allow-calibration-mismatch"]);
    let o = ok(&refs(&a));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(stderr.contains(shift), "{stderr}");
    let sum = json(&out.join("summary.json"));
    let warned: Vec<&str> = sum["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .filter(|w| w.contains("other map settings"))
        .collect();
    assert_eq!(warned.len(), 1, "{warned:?}");
    assert!(warned[0].contains(shift));
    assert_eq!(sum["raster"]["cell_m"], 1.0);
    // σ too: each shift is its own warning.
    let out2 = d.join("rep2");
    let a = report(
        &out2,
        &[
            "-q",
            "--cell",
            "1m",
            "--sigma",
            "0.25",
            "--allow-calibration-mismatch",
        ],
    );
    ok(&refs(&a));
    let sum = json(&out2.join("summary.json"));
    let n = sum["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(Value::as_str)
        .filter(|w| w.contains("other map settings"))
        .count();
    assert_eq!(n, 2);
    // The calibration's own settings: no word of it.
    let out3 = d.join("rep3");
    ok(&refs(&report(&out3, &["-q"])));
    let sum = json(&out3.join("summary.json"));
    assert_eq!(sum["raster"]["sigma_m"], 0.125);
    assert_eq!(sum["raster"]["min_valid_frac"], 0.5);
    assert!(!sum["warnings"].to_string().contains("other map settings"));
}

fn refs(a: &[String]) -> Vec<&str> {
    a.iter().map(String::as_str).collect()
}
