//! Hostile and odd text in every property that reaches the HTML, the GeoJSON or a file
//! name: 1 MB names, control characters, right-to-left overrides, HTML and `javascript:`
//! payloads. Run through the real `report` binary: escaped or neutralised, never executed,
//! never used as a path.

mod common;

use std::path::Path;

use common::*;
use serde_json::{json, Value};

const PAYLOADS: &[&str] = &[
    "<script>alert('x')</script>",
    "\"><img src=x onerror=alert(1)>",
    "' onmouseover='alert(1)",
    "javascript:alert(document.cookie)",
    "<a href=\"javascript:alert(1)\">click</a>",
    "</title><svg onload=alert(1)>",
    "\u{202E}gnp.exe\u{202C} שלום عربي",
    "\u{1b}[2J\u{1b}[31mred\u{7}\u{0}\r",
    "../../../tmp/evil",
    "{{ 7*7 }} {% raw %}",
];

fn sample(name: &str) -> std::path::PathBuf {
    root().join("samples/demo-site").join(name)
}

/// Rewrites a sample GeoJSON, putting payloads into the given properties.
fn poison(src: &Path, dst: &Path, keys: &[&str], huge: bool) {
    let mut v: Value = serde_json::from_slice(&std::fs::read(src).unwrap()).unwrap();
    for (i, f) in v["features"].as_array_mut().unwrap().iter_mut().enumerate() {
        let p = PAYLOADS[i % PAYLOADS.len()];
        for k in keys {
            f["properties"][*k] = json!(format!("{p} {i}"));
        }
        if huge && i == 0 {
            f["properties"]["name"] = json!("N".repeat(1 << 20));
        }
    }
    std::fs::write(dst, v.to_string()).unwrap();
}

fn model(dst: &Path) {
    let text = std::fs::read_to_string(root().join("samples/recall-model.toml")).unwrap();
    let detector = toml::Value::String(PAYLOADS.join(" | ")).to_string();
    let text = text
        .lines()
        .map(|l| {
            if l.starts_with("detector") {
                format!("detector = {detector}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(dst, text).unwrap();
}

#[test]
fn payloads_are_escaped_everywhere_and_never_become_paths() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in <script>alert(1)<");
    std::fs::create_dir(&inputs).unwrap();
    let dets = inputs.join("dets\"onload=x.geojson");
    let zones = inputs.join("zones.geojson");
    let truth = inputs.join("truth.geojson");
    let m = inputs.join("model.toml");
    poison(
        &sample("detections.geojson"),
        &dets,
        &["id", "class"],
        false,
    );
    poison(&sample("zones.geojson"), &zones, &["id", "name"], true);
    poison(&sample("truth.geojson"), &truth, &["id", "class"], false);
    model(&m);
    let raster = dir.path().join("det.tif");
    ok(&[
        "detectability",
        sample("dsm.tif").to_str().unwrap(),
        "--model",
        root().join("samples/recall-model.toml").to_str().unwrap(),
        "-o",
        raster.to_str().unwrap(),
        "-q",
    ]);
    let out = dir.path().join("out");
    let site = PAYLOADS.join(" ").replace('\0', "");
    let o = ok(&[
        "report",
        "--detections",
        dets.to_str().unwrap(),
        "--zones",
        zones.to_str().unwrap(),
        "--truth",
        truth.to_str().unwrap(),
        "--model",
        m.to_str().unwrap(),
        "--detectability",
        raster.to_str().unwrap(),
        "--site",
        &site,
        "-o",
        out.to_str().unwrap(),
    ]);
    // Only the fixed output names, nothing named after user text, anywhere.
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
    // The inputs' folder, the raster with its style and manifest, the report.
    assert_eq!(listing(dir.path()).len(), 5, "{:?}", listing(dir.path()));
    // The QGIS project holds the payloads as text: it is well-formed XML.
    let mut qgz =
        zip::ZipArchive::new(std::fs::File::open(out.join("report.qgz")).unwrap()).unwrap();
    let mut qgs = String::new();
    std::io::Read::read_to_string(&mut qgz.by_name("report.qgs").unwrap(), &mut qgs).unwrap();
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    let doc = roxmltree::Document::parse_with_options(&qgs, opts).expect("well-formed");
    let title = doc
        .descendants()
        .find(|n| n.has_tag_name("title"))
        .and_then(|n| n.text())
        .unwrap_or_default();
    assert!(title.contains("<script>"), "the site name as text: {title}");
    assert!(!Path::new("/tmp/evil").exists());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        !stderr.contains('\u{1b}'),
        "no raw escape sequence on the terminal"
    );

    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let lower = html.to_lowercase();
    assert!(!lower.contains("<script"), "no script element");
    assert!(
        !lower.contains("<img") && !lower.contains("<svg onload") && !lower.contains("<a href")
    );
    for p in PAYLOADS {
        if p.contains(['<', '>', '"', '\'', '\u{1b}', '\u{202E}']) {
            assert!(!html.contains(p), "raw payload {p:?} in the HTML");
        }
    }
    // User text is there, as text.
    assert!(html.contains("&lt;script&gt;") || html.contains("&#60;script&#62;"));
    assert!(
        html.contains("javascript:alert(document.cookie)"),
        "escaped text stays visible"
    );
    assert!(html.contains("שלום عربي"), "right-to-left letters kept");
    assert!(
        html.contains("\u{FFFD}gnp.exe"),
        "the override is shown, not obeyed"
    );
    // No attribute takes its value from user text: every href/src is an inline image.
    for attr in ["href=\"", "src=\"", "href='", "src='"] {
        for (i, _) in lower.match_indices(attr) {
            let v = &lower[i + attr.len()..];
            assert!(
                v.starts_with("data:image/png;base64,") || v.starts_with('#'),
                "{}",
                &v[..60.min(v.len())]
            );
        }
    }
    assert!(
        !html
            .chars()
            .any(|c| c.is_control() && c != '\n' && c != '\t'),
        "no raw control character"
    );
    assert!(
        html.contains("default-src 'none'"),
        "the CSP forbids scripts"
    );
    assert!(html.contains(&"N".repeat(1 << 20)) || html.contains(&"N".repeat(1000)));

    // Data files stay valid JSON and keep the text exactly.
    for f in [
        "zones.geojson",
        "detections.geojson",
        "truth.geojson",
        "summary.json",
        "manifest.json",
    ] {
        let v: Value = serde_json::from_slice(&std::fs::read(out.join(f)).unwrap())
            .unwrap_or_else(|e| panic!("{f}: {e}"));
        assert!(v.is_object());
    }
    let zones_out: Value =
        serde_json::from_slice(&std::fs::read(out.join("zones.geojson")).unwrap()).unwrap();
    let names: Vec<&str> = zones_out["features"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f["properties"]["name"].as_str())
        .collect();
    assert!(
        names.iter().any(|n| n.len() == 1 << 20),
        "the 1 MB name is kept in the data"
    );
    assert!(names.iter().any(|n| n.starts_with("\"><img src=x onerror")));
}

#[test]
fn hostile_text_in_errors_is_shown_not_obeyed() {
    let dir = tempfile::tempdir().unwrap();
    let zones = dir.path().join("zones.geojson");
    let name = "\u{1b}[2J\u{202E}evil";
    let z = json!({"type": "FeatureCollection", "features": [{"type": "Feature",
        "properties": {"name": name}, "geometry": {"type": "Point", "coordinates": [1, 2]}}]});
    std::fs::write(&zones, z.to_string()).unwrap();
    let raster = dir.path().join("det.tif");
    ok(&[
        "detectability",
        sample("dsm.tif").to_str().unwrap(),
        "-o",
        raster.to_str().unwrap(),
        "-q",
    ]);
    let err = fails(&[
        "report",
        "--detections",
        sample("detections.geojson").to_str().unwrap(),
        "--zones",
        zones.to_str().unwrap(),
        "--detectability",
        raster.to_str().unwrap(),
        "-o",
        dir.path().join("out").to_str().unwrap(),
    ]);
    assert!(err.contains("not a Polygon"), "{err}");
    assert!(
        !err.contains('\u{1b}') && !err.contains('\u{202E}'),
        "{err:?}"
    );
    assert!(err.contains("\u{FFFD}[2J\u{FFFD}evil"), "{err:?}");
}
