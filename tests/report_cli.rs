//! `clearsight report` end to end on the shipped demo site: outputs, GDAL read-back,
//! figures recomputed independently from the written layers, determinism, escaping, and
//! the page in headless Chromium.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use gdal::vector::LayerAccess;
use gdal::Dataset;
use serde_json::Value;

fn sample(name: &str) -> String {
    root()
        .join("samples/demo-site")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn model() -> String {
    root()
        .join("samples/recall-model.toml")
        .to_string_lossy()
        .into_owned()
}

/// The sample's detectability raster, made once per test in `dir`.
fn detectability(dir: &Path) -> PathBuf {
    let out = dir.join("detectability.tif");
    ok(&[
        "detectability",
        &sample("dsm.tif"),
        "--model",
        &model(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]);
    out
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn report(dir: &Path, raster: &Path, out: &str, extra: &[&str]) -> PathBuf {
    let o = dir.join(out);
    let mut args = vec![
        "report",
        "--detections",
        &sample("detections.geojson"),
        "--detectability",
        raster.to_str().unwrap(),
        "--model",
        &model(),
        "-o",
        o.to_str().unwrap(),
        "-q",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    args.extend(extra.iter().map(|s| s.to_string()));
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    ok(&refs);
    o
}

/// The demo site's map, then its report with zones, truth and `extra` options, into
/// `dir/rep`.
fn demo_report(dir: &Path, extra: &[&str]) -> PathBuf {
    let raster = detectability(dir);
    let (zones, truth) = (sample("zones.geojson"), sample("truth.geojson"));
    let mut args = vec!["--zones", &zones, "--truth", &truth];
    args.extend_from_slice(extra);
    report(dir, &raster, "rep", &args)
}

#[test]
fn full_report_on_the_demo_site() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo_report(dir.path(), &["--site", "Demo"]);
    assert_eq!(
        listing(&out),
        [
            "detections.geojson",
            "manifest.json",
            "report.gpkg",
            "report.html",
            "report.qgz",
            "summary.json",
            "truth.geojson",
            "zones.csv",
            "zones.geojson"
        ]
    );

    // GDAL reads every layer back, in WGS84.
    for f in ["zones.geojson", "detections.geojson", "truth.geojson"] {
        let ds = Dataset::open(out.join(f)).unwrap();
        let layer = ds.layer(0).unwrap();
        assert_eq!(
            layer.spatial_ref().unwrap().auth_code().unwrap(),
            4326,
            "{f}"
        );
        assert!(layer.feature_count() > 0, "{f}");
    }

    let summary = json(&out.join("summary.json"));
    let dets = json(&out.join("detections.geojson"));
    let zones = json(&out.join("zones.geojson"));
    let truth_in = json(Path::new(&sample("truth.geojson")));
    let det_feats = dets["features"].as_array().unwrap();
    assert_eq!(
        det_feats.len(),
        json(Path::new(&sample("detections.geojson")))["features"]
            .as_array()
            .unwrap()
            .len()
    );

    // Recompute each zone's Horvitz–Thompson total from the written detection layer.
    let floor = 0.05;
    for z in zones["features"].as_array().unwrap() {
        let id = z["properties"]["id"].as_str().unwrap();
        let mine: Vec<f64> = det_feats
            .iter()
            .filter(|d| {
                d["properties"]["status"] == "used"
                    && d["properties"]["zones"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .any(|v| v == id)
            })
            .map(|d| d["properties"]["detectability_centre"].as_f64().unwrap())
            .collect();
        let n = mine.len() as f64;
        let ht: f64 = mine.iter().map(|p| 1.0 / p.max(floor)).sum();
        let zp = &z["properties"];
        assert_eq!(zp["n_found"].as_u64().unwrap() as f64, n, "zone {id}");
        assert!(
            (zp["expected_total_ht"].as_f64().unwrap() - ht).abs() < 1e-9,
            "zone {id}"
        );
        // Per area: each found item over its own class's D̄ over the zone (one column
        // per class).
        let per_area: f64 = det_feats
            .iter()
            .filter(|d| {
                d["properties"]["status"] == "used"
                    && d["properties"]["zones"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .any(|v| v == id)
            })
            .map(|d| {
                let class = d["properties"]["class_used"].as_str().unwrap();
                1.0 / zp[format!("mean_detectability_{class}")].as_f64().unwrap()
            })
            .sum();
        assert!(
            (zp["expected_total_per_area"].as_f64().unwrap() - per_area).abs() < 1e-9,
            "zone {id}"
        );
        let d = if n > 0.0 {
            n / per_area
        } else {
            zp["mean_detectability"].as_f64().unwrap()
        };
        assert!((zp["effective_detectability"].as_f64().unwrap() - d).abs() < 1e-12);
        // The upper bound is the largest N with P(Bin(N, D) <= n) >= 0.05: check N and N + 1.
        let ub = zp["upper_bound_95"].as_u64().unwrap();
        let cdf = |big: u64| -> f64 { (0..=n as u64).map(|k| binom_pmf(big, k, d)).sum() };
        assert!(
            cdf(ub) >= 0.05 && cdf(ub + 1) < 0.05,
            "zone {id}: bound {ub}"
        );
    }
    // Zones come in priority order, ranked 1..
    let ranks: Vec<u64> = zones["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|z| z["properties"]["rank"].as_u64().unwrap())
        .collect();
    assert_eq!(ranks, (1..=ranks.len() as u64).collect::<Vec<_>>());

    // QA: every truth item appears, found iff a detection names it.
    let truth = json(&out.join("truth.geojson"));
    let t_feats = truth["features"].as_array().unwrap();
    assert_eq!(
        t_feats.len(),
        truth_in["features"].as_array().unwrap().len()
    );
    let tp = summary["qa"]["matching"]["overall"]["true_positives"]
        .as_u64()
        .unwrap();
    assert_eq!(
        t_feats
            .iter()
            .filter(|t| t["properties"]["found"] == true)
            .count() as u64,
        tp
    );
    let matched: usize = det_feats
        .iter()
        .filter(|d| d["properties"]["matched_truth"].is_string())
        .count();
    assert_eq!(matched as u64, tp);
    assert!(
        summary["qa"]["field"]["rolling"]["predicted_pct"]
            .as_array()
            .unwrap()
            .len()
            == t_feats.len() - 30 + 1
    );

    // The HTML is self-contained.
    let html = std::fs::read_to_string(out.join("report.html"))
        .unwrap()
        .replace(r#"xmlns="http://www.w3.org/2000/svg""#, "");
    for bad in [
        "<script", "http://", "https://", "<link", "@import", "url(http",
    ] {
        assert!(!html.contains(bad), "report.html contains {bad}");
    }
    assert!(html.contains("Content-Security-Policy"));
    assert!(html.contains("data:image/png;base64,"));
    assert!(html.contains("Field recall versus prediction"));
}

fn binom_pmf(n: u64, k: u64, p: f64) -> f64 {
    if k > n {
        return 0.0;
    }
    let ln_choose: f64 = (1..=k)
        .map(|i| ((n - k + i) as f64).ln() - (i as f64).ln())
        .sum();
    (ln_choose + k as f64 * p.ln() + (n - k) as f64 * (1.0 - p).ln()).exp()
}

#[test]
fn rerun_gives_identical_outputs_and_native_crs_keeps_utm() {
    let dir = tempfile::tempdir().unwrap();
    let raster = detectability(dir.path());
    let run = |name: &str, extra: &[&str]| {
        let o = dir.path().join(name);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_clearsight"))
            .args([
                "report",
                "--detections",
                &sample("detections.geojson"),
                "--detectability",
                raster.to_str().unwrap(),
                "--model",
                &model(),
                "--grid",
                "5m",
                "--truth",
                &sample("truth.geojson"),
                "-q",
                "-o",
                o.to_str().unwrap(),
            ])
            .args(extra)
            .env("SOURCE_DATE_EPOCH", "1700000000")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        o
    };
    let (a, b) = (run("a", &[]), run("b", &[]));
    for f in [
        "zones.geojson",
        "detections.geojson",
        "truth.geojson",
        "report.gpkg",
    ] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    let strip = |p: &Path| {
        let mut v = json(&p.join("summary.json"));
        v["command"] = Value::Null;
        v
    };
    assert_eq!(strip(&a), strip(&b));
    assert_eq!(
        json(&a.join("summary.json"))["generated"],
        "2023-11-14T22:13:20Z"
    );
    // 25 m site, 5 m grid: 25 zones named A1..E5.
    let zones = json(&a.join("zones.geojson"));
    assert_eq!(zones["features"].as_array().unwrap().len(), 25);
    let native = run("native", &["--native-crs"]);
    let ds = Dataset::open(native.join("zones.geojson")).unwrap();
    assert_eq!(
        ds.layer(0)
            .unwrap()
            .spatial_ref()
            .unwrap()
            .auth_code()
            .unwrap(),
        32636
    );
}

#[test]
fn user_strings_are_escaped_and_warnings_listed() {
    let dir = tempfile::tempdir().unwrap();
    let raster = detectability(dir.path());
    let mut zones = json(Path::new(&sample("zones.geojson")));
    zones["features"][0]["properties"]["name"] = Value::String("<script>alert(1)</script>".into());
    // A zone far from the site: listed, not an error.
    let mut far = zones["features"][1].clone();
    far["properties"]["name"] = "Far away".into();
    far["properties"]["id"] = "Z99".into();
    for p in far["geometry"]["coordinates"][0].as_array_mut().unwrap() {
        p[0] = Value::from(p[0].as_f64().unwrap() + 1.0);
    }
    zones["features"].as_array_mut().unwrap().push(far);
    let zpath = dir.path().join("zones.geojson");
    std::fs::write(&zpath, zones.to_string()).unwrap();
    // Detections: one without score, one of an unknown class, one outside the raster.
    let mut dets = json(Path::new(&sample("detections.geojson")));
    let f = dets["features"].as_array_mut().unwrap();
    f[0]["properties"].as_object_mut().unwrap().remove("score");
    f[1]["properties"]["class"] = "TM-62".into();
    let mut out_of_site = f[2].clone();
    for p in out_of_site["geometry"]["coordinates"][0]
        .as_array_mut()
        .unwrap()
    {
        p[1] = Value::from(p[1].as_f64().unwrap() + 0.01);
    }
    f.push(out_of_site);
    let dpath = dir.path().join("dets.geojson");
    std::fs::write(&dpath, dets.to_string()).unwrap();
    // Truth with a class the model does not know.
    let mut truth = json(Path::new(&sample("truth.geojson")));
    truth["features"][0]["properties"]["class"] = "UXO-77".into();
    let tpath = dir.path().join("truth.geojson");
    std::fs::write(&tpath, truth.to_string()).unwrap();
    let o = dir.path().join("rep");
    ok(&[
        "report",
        "--detections",
        dpath.to_str().unwrap(),
        "--detectability",
        raster.to_str().unwrap(),
        "--model",
        &model(),
        "--zones",
        zpath.to_str().unwrap(),
        "--truth",
        tpath.to_str().unwrap(),
        "-o",
        o.to_str().unwrap(),
        "-q",
    ]);
    let html = std::fs::read_to_string(o.join("report.html")).unwrap();
    assert!(!html.contains("<script>alert(1)</script>"));
    assert!(
        html.contains("&lt;script&gt;alert(1)&lt;/script&gt;")
            || html.contains("&#60;script&#62;alert(1)&#60;/script&#62;"),
        "escaped zone name missing"
    );
    let summary = json(&o.join("summary.json"));
    let warnings = summary["warnings"].to_string();
    for w in [
        "no &#39;score&#39;",
        "TM-62",
        "outside the detectability raster",
        "Far away",
        "reference items of class &#39;UXO-77&#39;",
    ] {
        let plain = w.replace("&#39;", "'");
        assert!(
            warnings.contains(&plain),
            "warning about {plain} missing: {warnings}"
        );
        assert!(
            html.contains(w) || html.contains(&plain),
            "HTML lacks warning {plain}"
        );
    }
    assert_eq!(summary["counts"]["outside_raster"], 1);
    assert_eq!(summary["counts"]["unknown_classes"]["TM-62"], 1);
}

#[test]
fn empty_detections_still_give_a_full_report_and_csv_works() {
    let dir = tempfile::tempdir().unwrap();
    let raster = detectability(dir.path());
    let empty = dir.path().join("empty.geojson");
    std::fs::write(&empty, r#"{"type":"FeatureCollection","features":[]}"#).unwrap();
    let o = dir.path().join("rep");
    ok(&[
        "report",
        "--detections",
        empty.to_str().unwrap(),
        "--detectability",
        raster.to_str().unwrap(),
        "--model",
        &model(),
        "--zones",
        &sample("zones.geojson"),
        "-o",
        o.to_str().unwrap(),
        "-q",
    ]);
    let s = json(&o.join("summary.json"));
    assert_eq!(s["site_figures"]["estimate"]["n_found"], 0);
    for z in s["zones"].as_array().unwrap() {
        let d = z["estimate"]["mean_detectability"].as_f64().unwrap();
        let want = ((0.05f64).ln() / (1.0 - d).ln()).floor() as u64;
        assert_eq!(
            z["estimate"]["upper_bound"]["count"].as_u64().unwrap(),
            want,
            "n = 0 bound for {}",
            z["name"]
        );
    }
    // CSV boxes in the raster's CRS, and --band for a single 0–1 band.
    let csv = dir.path().join("dets.csv");
    std::fs::write(&csv, "id,xmin,ymin,xmax,ymax,score,class\na,412005.0,5597990.0,412005.1,5597990.1,0.9,PFM-1\nb,412010.0,5597985.0,412010.1,5597985.1,0.1,PFM-1\n").unwrap();
    let o2 = dir.path().join("rep2");
    ok(&[
        "report",
        "--detections",
        csv.to_str().unwrap(),
        "--vector-crs",
        "EPSG:32636",
        "--detectability",
        raster.to_str().unwrap(),
        "--band",
        "3",
        "--grid",
        "25m",
        "-o",
        o2.to_str().unwrap(),
        "-q",
    ]);
    let s2 = json(&o2.join("summary.json"));
    assert_eq!(s2["counts"]["used"], 1);
    assert_eq!(s2["counts"]["below_min_score"], 1);
}

#[test]
fn bad_report_inputs_fail_clearly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let raster = detectability(dir.path());
    let r = raster.to_str().unwrap().to_string();
    let write = |name: &str, text: &str| {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p.to_string_lossy().into_owned()
    };
    let cases: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec![
                "--detections".into(),
                write(
                    "trunc.geojson",
                    r#"{"type":"FeatureCollection","features":[{"type":"Fea"#,
                ),
            ],
            vec!["trunc.geojson", "not valid GeoJSON"],
        ),
        (
            vec!["--detections".into(), write("text.geojson", "hello")],
            vec!["text.geojson", "not valid GeoJSON"],
        ),
        (
            vec![
                "--detections".into(),
                write(
                    "far.geojson",
                    r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"score":0.9},"geometry":{"type":"Point","coordinates":[10.0,10.0]}}]}"#,
                ),
            ],
            vec!["outside the detectability raster"],
        ),
        (
            vec![
                "--detections".into(),
                write(
                    "utm.geojson",
                    r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"score":0.9},"geometry":{"type":"Point","coordinates":[412005.0,5597990.0]}}]}"#,
                ),
            ],
            vec!["utm.geojson", "not longitude/latitude", "--vector-crs"],
        ),
        (
            vec![
                "--detections".into(),
                write(
                    "badcrs.geojson",
                    r#"{"type":"FeatureCollection","crs":{"type":"name","properties":{"name":"EPSG:999999"}},"features":[]}"#,
                ),
            ],
            vec!["badcrs.geojson", "cannot read CRS"],
        ),
        (
            vec![
                "--detections".into(),
                write("nan.csv", "x,y,score\nNaN,50.5,0.9\n"),
            ],
            vec!["nan.csv", "row 2", "not a finite number"],
        ),
        (
            vec!["--detections".into(), write("cols.csv", "lon,lat\n1,2\n")],
            vec!["cols.csv", "x,y"],
        ),
        (
            vec![
                "--detections".into(),
                sample("detections.geojson"),
                "--zones".into(),
                write(
                    "bowtie.geojson",
                    r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"name":"Bow tie"},"geometry":{"type":"Polygon","coordinates":[[[31.8,50.5],[31.81,50.51],[31.81,50.5],[31.8,50.51],[31.8,50.5]]]}}]}"#,
                ),
            ],
            vec!["bowtie.geojson", "Bow tie", "not a valid polygon"],
        ),
        (
            vec![
                "--detections".into(),
                sample("detections.geojson"),
                "--zones".into(),
                write(
                    "away.geojson",
                    r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"name":"Away"},"geometry":{"type":"Polygon","coordinates":[[[10.0,10.0],[10.1,10.0],[10.1,10.1],[10.0,10.1],[10.0,10.0]]]}}]}"#,
                ),
            ],
            vec!["none of the 1 zones overlaps"],
        ),
        (
            vec![
                "--detections".into(),
                sample("detections.geojson"),
                "--min-score".into(),
                "2".into(),
            ],
            vec!["--min-score"],
        ),
        (
            vec![
                "--detections".into(),
                sample("detections.geojson"),
                "--band".into(),
                "2".into(),
            ],
            vec!["band 2", "not detectability in 0–1"],
        ),
    ];
    for (i, (extra, needles)) in cases.into_iter().enumerate() {
        let o = dir.path().join(format!("out{i}"));
        let mut args: Vec<String> = vec![
            "report".into(),
            "--detectability".into(),
            r.clone(),
            "--model".into(),
            model(),
            "-o".into(),
            o.to_string_lossy().into_owned(),
        ];
        args.extend(extra);
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let err = fails(&refs);
        for n in needles {
            assert!(
                err.contains(n),
                "case {i}: stderr should mention {n:?}:\n{err}"
            );
        }
        let left = if o.exists() { listing(&o) } else { vec![] };
        assert!(left.is_empty(), "case {i}: output left behind: {left:?}");
    }
}

/// The Chromium binary.
fn chromium() -> &'static str {
    common::chromium::find().expect(
        "headless Chromium is needed for this test: run .ci/setup (apt-get install chromium)",
    )
}

/// Renders `page` at 1200 × 2400 px (see [`common::chromium::render`]).
fn render(page: &Path, dir: &Path, tag: &str) -> (Vec<u8>, Vec<String>) {
    common::chromium::render(chromium(), page, dir, tag, "1200,2400")
}

#[test]
fn chromium_renders_the_report_without_network() {
    let dir = tempfile::tempdir().unwrap();
    // Control: a page that does fetch something is caught.
    let control = dir.path().join("control.html");
    std::fs::write(
        &control,
        r#"<html><body><img src="http://127.0.0.1:9/probe.png"></body></html>"#,
    )
    .unwrap();
    let (_, urls) = render(&control, dir.path(), "control");
    assert!(
        urls.iter().any(|u| u.contains("127.0.0.1:9/probe.png")),
        "the net-log check sees page requests: {urls:?}"
    );

    let out = demo_report(dir.path(), &[]);
    let (png, urls) = render(&out.join("report.html"), dir.path(), "report");
    assert!(
        png.len() > 50_000 && png.starts_with(b"\x89PNG"),
        "screenshot of {} bytes",
        png.len()
    );
    let external: Vec<&String> = urls
        .iter()
        .filter(|u| !u.starts_with("file://") && !u.starts_with("data:"))
        .collect();
    assert!(external.is_empty(), "requests left the page: {external:?}");
    std::fs::copy(
        dir.path().join("report.png"),
        std::env::temp_dir().join("clearsight-report-screenshot.png"),
    )
    .ok();

    // It prints to PDF through the print stylesheet: several pages for this site.
    let pdf = dir.path().join("report.pdf");
    let printed = std::process::Command::new(chromium())
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--no-first-run",
            "--disable-background-networking",
            "--no-pdf-header-footer",
        ])
        .arg(format!(
            "--user-data-dir={}",
            dir.path().join("pdf-profile").display()
        ))
        .arg(format!("--print-to-pdf={}", pdf.display()))
        .arg(format!("file://{}", out.join("report.html").display()))
        .output()
        .unwrap();
    assert!(
        printed.status.success(),
        "{}",
        String::from_utf8_lossy(&printed.stderr)
    );
    let bytes = std::fs::read(&pdf).unwrap();
    assert!(bytes.starts_with(b"%PDF"));
    let text = String::from_utf8_lossy(&bytes);
    let pages = text.matches("/Type /Page").count() - text.matches("/Type /Pages").count();
    assert!(pages >= 2, "{pages} PDF pages");
}

/// What the probe reports about the page laid out at one width: the page's and the
/// viewport's widths, elements reaching past the viewport or scrolling sideways, and the
/// first zone row's layout and text.
const LAYOUT_PROBE: &str = r#"
document.querySelectorAll('details').forEach(function (d) { d.open = true; });
var root = document.documentElement, wide = [];
document.querySelectorAll('body *').forEach(function (e) {
  var r = e.getBoundingClientRect();
  var scrolls = e.scrollWidth > e.clientWidth + 1 && getComputedStyle(e).overflowX != 'visible';
  if ((r.width > 0 && r.right > root.clientWidth + 1) || scrolls)
    wide.push(e.tagName + '.' + (e.getAttribute('class') || ''));
});
var row = document.querySelector('#zone-table tbody tr');
var small = [];
document.querySelectorAll('figure svg text').forEach(function (t) {
  var h = parseFloat(getComputedStyle(t).fontSize) * t.closest('svg').getBoundingClientRect().width / t.closest('svg').viewBox.baseVal.width;
  if (t.textContent.trim() && h < 11) small.push(t.textContent);
});
report(JSON.stringify({ scroll: root.scrollWidth, client: root.clientWidth, wide: wide.slice(0, 6),
  display: getComputedStyle(row).display, card: row.innerText, small: small.slice(0, 6) }));
"#;

#[test]
fn the_page_fits_a_phone_a_tablet_and_a_desktop_with_zone_cards_on_the_phone() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo_report(dir.path(), &[]);
    let zones = json(&out.join("zones.geojson"));
    let first = &zones["features"][0]["properties"];
    let name = first["name"].as_str().unwrap();
    let interval = format!(
        "{}–{}",
        first["remaining_lo_95"].as_u64().unwrap(),
        first["remaining_hi_95"].as_u64().unwrap()
    );
    for width in [390, 800, 1280] {
        let probe = common::chromium::probe_at_width(
            chromium(),
            &out.join("report.html"),
            dir.path(),
            width,
            LAYOUT_PROBE,
        );
        let p: Value = serde_json::from_str(&probe).unwrap();
        assert_eq!(p["client"], width, "{probe}");
        assert!(
            p["scroll"].as_u64() <= p["client"].as_u64(),
            "horizontal scroll at {width} px: {probe}"
        );
        assert_eq!(p["wide"], serde_json::json!([]), "too wide at {width} px");
        let card = p["card"].as_str().unwrap();
        // Cards on a phone and a tablet; the table's row on a desktop.
        let want = if width < 900 { "grid" } else { "table-row" };
        assert_eq!(p["display"], want, "{probe}");
        for text in [
            name.to_string(),
            format!("{:.1}", first["remaining_expected"].as_f64().unwrap()),
            interval.clone(),
            common::per_ha_text(first["remaining_expected_per_ha"].as_f64().unwrap()),
            "found where a PFM-1 is seen".to_string(),
        ] {
            assert!(
                card.contains(&text),
                "{text} not in the first zone at {width} px: {card}"
            );
        }
        if width == 1280 {
            assert_eq!(p["small"], serde_json::json!([]), "plot text under 11 px");
        }
    }
}

#[test]
fn classes_missing_from_the_raster_fall_back_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    // Bands for 2, 4, 6 and 8 cm only: the model's 5.4 cm and 6.1 cm classes have none.
    let raster = dir.path().join("det.tif");
    ok(&[
        "detectability",
        &sample("dsm.tif"),
        "-o",
        raster.to_str().unwrap(),
        "-q",
    ]);
    let out = report(dir.path(), &raster, "rep", &["--grid", "25m"]);
    let s = json(&out.join("summary.json"));
    let w = s["warnings"].to_string();
    assert!(
        w.contains("no detectability band for PMN-2 (5.4cm), PMA-2 (6.1cm)"),
        "{w}"
    );
    // PFM-1 (2 cm) found its band by name: its detections are sampled on it.
    let d = json(&out.join("detections.geojson"));
    assert!(d["features"]
        .as_array()
        .unwrap()
        .iter()
        .any(|f| f["properties"]["class_used"] == "PFM-1"));
}

/// What the probe reports after tapping the first detection's marker (and then a
/// zone's badge) on the map: its row's display before and after, the element the page
/// then targets, the row's text and its table's head.
const TAP_PROBE: &str = r##"
function tap(el) { el.dispatchEvent(new MouseEvent('click', { bubbles: true, cancelable: true, view: window })); }
var out = {}, mark = document.querySelector('svg.map .marks a[href^="#d"]');
var id = mark ? mark.getAttribute('href').slice(1) : '', row = document.getElementById(id);
var table = row ? row.closest('table') : null;
out.mark = id;
out.row_before = row ? getComputedStyle(row).display : 'no row';
out.table_before = table ? getComputedStyle(table).display : 'no table';
tap(mark.querySelector('use, rect'));
setTimeout(function () {
  out.target = (document.querySelector(':target') || {}).id || '';
  out.row_after = getComputedStyle(row).display;
  out.table_after = getComputedStyle(table).display;
  out.row_height = row.getBoundingClientRect().height;
  out.text = row.innerText;
  out.head = table.tHead.innerText;
  out.rows_shown = Array.prototype.filter.call(table.tBodies[0].rows, function (r) { return getComputedStyle(r).display != 'none'; }).length;
  out.truth_row = !!document.querySelector('table.marks tr[id^="r"]');
  tap(document.querySelector('svg.map a.zone path'));
  setTimeout(function () {
    var t = document.querySelector(':target');
    out.zone_target = t ? t.id : '';
    out.zone_shade = t ? getComputedStyle(t.querySelector('td')).backgroundColor : '';
    out.row_after_zone = getComputedStyle(row).display;
    out.table_after_zone = getComputedStyle(table).display;
    report(JSON.stringify(out));
  }, 100);
}, 100);
"##;

/// A touch screen shows no hover text: tapping a detection on the map brings up its
/// row of details (`:target`, no script), and tapping a zone its row of the zone table.
/// On a phone a finger finds each marker: its link takes a tap 8 px from its centre.
#[test]
fn tapping_a_marker_shows_its_details_without_script() {
    let dir = tempfile::tempdir().unwrap();
    let out = demo_report(dir.path(), &[]);
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // Every marker's link has its row on the page.
    let links: Vec<&str> = html
        .match_indices(r##"" href="#"##)
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            &rest[..rest.find('"').unwrap()]
        })
        .filter(|id| id.starts_with('d') || id.starts_with('r'))
        .collect();
    let detections = json(&out.join("detections.geojson"));
    let on_raster = detections["features"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|f| f["properties"]["status"] != "outside_raster")
        .count();
    let truth = json(&out.join("truth.geojson"))["features"]
        .as_array()
        .unwrap()
        .len();
    assert_eq!(links.len(), on_raster + truth, "one link per marker");
    for id in &links {
        assert_eq!(
            html.matches(&format!(r#"<tr id="{id}">"#)).count(),
            1,
            "{id}"
        );
    }
    let probe = common::chromium::probe_at_width(chromium(), &page, dir.path(), 390, TAP_PROBE);
    let p: Value = serde_json::from_str(&probe).unwrap();
    let id = p["mark"].as_str().unwrap();
    assert!(id.starts_with('d'), "{probe}");
    assert_eq!(
        (&p["row_before"], &p["table_before"]),
        (&"none".into(), &"none".into()),
        "details are hidden until tapped: {probe}"
    );
    assert_eq!(p["target"], id, "the tap targets the row: {probe}");
    assert_eq!(
        (&p["row_after"], &p["table_after"]),
        (&"table-row".into(), &"table".into()),
        "{probe}"
    );
    assert_eq!(p["rows_shown"], 1, "only the tapped marker's row: {probe}");
    assert!(p["row_height"].as_f64().unwrap() > 10.0, "{probe}");
    let head = p["head"].as_str().unwrap();
    assert!(
        head.contains("detection") && head.contains("score") && head.contains("detectability"),
        "{probe}"
    );
    // The row is the detection's: its id and score as detections.geojson has them.
    let n: usize = id[1..].parse().unwrap();
    let f = &detections["features"][n - 1]["properties"];
    let text = p["text"].as_str().unwrap();
    assert!(
        text.contains(
            &f["id"]
                .as_str()
                .map_or_else(|| f["id"].to_string(), String::from)
        ) && text.contains(&format!("{:.2}", f["score"].as_f64().unwrap())),
        "{probe} vs {f}"
    );
    assert_eq!(p["truth_row"], true, "{probe}");
    assert!(
        p["zone_target"].as_str().unwrap().starts_with("zone-"),
        "{probe}"
    );
    assert_eq!(
        p["zone_shade"], "rgb(255, 243, 196)",
        "the zone's row is marked: {probe}"
    );
    assert_eq!(
        (&p["row_after_zone"], &p["table_after_zone"]),
        (&"none".into(), &"none".into()),
        "one target at a time: {probe}"
    );

    // A finger at 390 px: every marker's hit circle is at least 24 CSS px across, and
    // each marker that stands clear takes a tap 8 px from its centre on all four sides.
    let taps = common::chromium::finger_taps(
        chromium(),
        &page,
        dir.path(),
        390,
        "svg.map .marks a",
        "svg.map .badge, svg.map .scalebar, svg.map .north",
    );
    assert_eq!(taps.len(), links.len());
    common::chromium::assert_fingers_find(&taps, 3);
}
