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
    for b in &boxes {
        assert!(
            (b[2] - 595.3).abs() < 1.0 && (b[3] - 841.9).abs() < 1.0,
            "A4: {b:?}"
        );
    }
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
