//! `report --pdf`: the report printed to A4 by headless Chromium, listed in the
//! manifest; refused before any work (and no output) when Chromium cannot be found.

mod common;

use common::*;

fn has_chromium() -> bool {
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .any(|c| {
            std::process::Command::new(c)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

#[test]
fn the_pdf_is_an_a4_print_of_the_report_and_in_the_manifest() {
    if !has_chromium() {
        eprintln!("skipping: no Chromium (apt-get install chromium; .ci/setup does)");
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let site = small_site(tmp.path(), 8, 8, "0.02");
    let out = tmp.path().join("rep");
    report_site(&site, &out, &["--pdf"]);
    let pdf = std::fs::read(out.join("report.pdf")).unwrap();
    assert!(pdf.starts_with(b"%PDF-"), "a PDF");
    let text = String::from_utf8_lossy(&pdf);
    // Every page is A4: 595 × 842 points (each page's MediaBox).
    let boxes: Vec<Vec<f64>> = text
        .split("/MediaBox")
        .skip(1)
        .map(|rest| {
            let inner = rest.trim_start().trim_start_matches('[');
            let inner = &inner[..inner.find(']').unwrap()];
            inner
                .split_whitespace()
                .map(|v| v.parse().unwrap())
                .collect()
        })
        .collect();
    assert!(!boxes.is_empty(), "pages with a MediaBox");
    // Every page is A4, upright, or on its side for the zone table's pages.
    for b in &boxes {
        let (w, h) = (b[2].min(b[3]), b[2].max(b[3]));
        assert!(
            (w - 595.3).abs() < 1.0 && (h - 841.9).abs() < 1.0,
            "A4: {b:?}"
        );
    }
    assert!(
        boxes.iter().any(|b| b[2] < b[3]),
        "upright pages: {boxes:?}"
    );
    assert!(
        boxes.iter().any(|b| b[2] > b[3]),
        "a landscape page for the zone table"
    );
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("\"report.pdf\""));
    ok(&["verify", out.to_str().unwrap()]);
}

#[test]
fn without_chromium_pdf_is_refused_before_any_work() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("rep");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args([
            "report",
            "--detections",
            &root()
                .join("samples/demo-site/detections.geojson")
                .to_string_lossy(),
            "--dsm",
            &root().join("samples/demo-site/dsm.tif").to_string_lossy(),
            "--pdf",
            "-o",
            out.to_str().unwrap(),
        ])
        .env("PATH", "/nonexistent")
        .env_remove("CLEARSIGHT_CHROMIUM")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        e.contains("Chromium") && e.contains("apt-get install chromium"),
        "{e}"
    );
    assert!(!out.exists(), "nothing written");
}

/// The text of `pdf` (pdftotext, from poppler-utils), its whitespace collapsed.
fn pdf_text(pdf: &std::path::Path) -> String {
    let o = std::process::Command::new("pdftotext")
        .arg(pdf)
        .arg("-")
        .output()
        .expect("pdftotext (poppler-utils, installed by .ci/setup)");
    assert!(o.status.success());
    String::from_utf8_lossy(&o.stdout)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
}

#[test]
fn the_quick_start_pdf_holds_every_zone_column_in_six_pages_at_most() {
    if !has_chromium() {
        eprintln!("skipping: no Chromium (apt-get install chromium; .ci/setup does)");
        return;
    }
    // The quick start as the README gives it, from a folder holding the samples, so the
    // page lists the same relative paths.
    let tmp = tempfile::tempdir().unwrap();
    copy_tree(&root().join("samples"), &tmp.path().join("samples"));
    let demo = |n: &str| format!("samples/demo-site/{n}");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .current_dir(tmp.path())
        .args(["report", "-q", "--dsm", &demo("dsm.tif"), "--yolo"])
        .args([&demo("tiles/labels"), "--images", &demo("tiles/images")])
        .args([
            "--ortho",
            &demo("ortho.tif"),
            "--zones",
            &demo("zones.geojson"),
        ])
        .args(["--truth", &demo("truth.geojson")])
        .args([
            "--model",
            "samples/recall-model.toml",
            "--site",
            "Demo site",
        ])
        .args(["-o", "out/demo-site", "--pdf"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = tmp.path().join("out/demo-site");
    let pdf = out.join("report.pdf");
    let bytes = std::fs::read(&pdf).unwrap();
    let raw = String::from_utf8_lossy(&bytes);
    let pages = raw.matches("/Type /Page").count() - raw.matches("/Type /Pages").count();
    assert!((1..=6).contains(&pages), "{pages} pages");
    let text = pdf_text(&pdf);
    // Every column's heading, the diagnostics' included (printed although folded on screen).
    for heading in [
        "rank",
        "area",
        "imaged",
        "found",
        "detectability",
        "expected remaining",
        "95 % interval",
        "P(at least one remains)",
        "expected remaining / ha",
        "Hv mean / p95",
        "Fcover mean",
        "map detectability",
        "detectability p05–p95",
        "HT total ± SE",
        "95 % upper bound (map)",
        "chance one item is missed",
        "found / ha",
    ] {
        assert!(text.contains(heading), "no '{heading}' in the PDF");
    }
    // And every zone's figures in them.
    let zones: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("zones.geojson")).unwrap()).unwrap();
    for z in zones["features"].as_array().unwrap() {
        let p = &z["properties"];
        let f = |k: &str| p[k].as_f64().unwrap();
        for value in [
            p["name"].as_str().unwrap().to_string(),
            format!("{:.1}", f("remaining_expected")),
            format!("{}–{}", p["remaining_lo_95"], p["remaining_hi_95"]),
            format!("{:.1} %", 100.0 * f("remaining_p_any")),
            common::per_ha_text(f("remaining_expected_per_ha")),
            format!(
                "{:.1} / {:.1}",
                100.0 * f("hv_mean_m"),
                100.0 * f("hv_p95_m")
            ),
            format!("{:.1}", f("fcover_mean_pct")),
            format!("{:.1} %", 100.0 * f("p_miss")),
            common::per_ha_text(f("found_per_ha")),
        ] {
            assert!(
                text.contains(&value),
                "zone {}: no '{value}' in the PDF",
                p["name"]
            );
        }
    }
    // The input appendix: short hashes with whole file names.
    assert!(text.contains("tile_r00_c03.jpg "), "a file name unbroken");
}
