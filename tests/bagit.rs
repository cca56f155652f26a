//! `report --bagit`: the output folder as a BagIt bag (RFC 8493), validated by the
//! Library of Congress's `bagit` Python package (an independent implementation); a
//! changed payload byte is caught by it, and clearsight's own verify reads the bag.

mod common;

use std::path::Path;
use std::process::Command;

use common::*;

/// `python3 -m bagit --validate DIR`: (valid, output). Skips (None) when the package is
/// missing, saying how to install it.
fn bagit_validate(dir: &Path) -> Option<(bool, String)> {
    let probe = Command::new("python3")
        .args(["-c", "import bagit"])
        .output()
        .ok()?;
    if !probe.status.success() {
        eprintln!("skipping the bagit.py check: `python3 -m pip install bagit` (.ci/setup does)");
        return None;
    }
    let out = Command::new("python3")
        .args(["-m", "bagit", "--validate"])
        .arg(dir)
        .output()
        .unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    Some((out.status.success(), text))
}

#[test]
fn a_bagit_report_validates_with_bagit_py_and_a_changed_byte_does_not() {
    let tmp = tempfile::tempdir().unwrap();
    let site = small_site(tmp.path(), 6, 8, "0.02");
    let key = tmp.path().join("k");
    ok(&["keygen", "-q", "-o", key.to_str().unwrap()]);
    let bag = tmp.path().join("bag");
    let k = key.to_str().unwrap();
    report_site(&site, &bag, &["--site", "Site 6", "--bagit", "--sign", k]);
    assert_eq!(
        listing(&bag),
        [
            "bag-info.txt",
            "bagit.txt",
            "data",
            "manifest-sha256.txt",
            "tagmanifest-sha256.txt"
        ]
    );
    let data = listing(&bag.join("data"));
    for n in [
        "report.html",
        "summary.json",
        "manifest.json",
        "manifest.json.minisig",
        "report.gpkg",
    ] {
        assert!(data.iter().any(|d| d == n), "{n} in data/: {data:?}");
    }
    let info = std::fs::read_to_string(bag.join("bag-info.txt")).unwrap();
    assert!(
        info.contains("External-Identifier: Site 6")
            && info.contains("Bag-Software-Agent: clearsight"),
        "{info}"
    );
    let manifest = std::fs::read_to_string(bag.join("manifest-sha256.txt")).unwrap();
    assert_eq!(
        manifest.lines().count(),
        data.len(),
        "every payload file is listed"
    );

    // `sign` on a bag is refused (its tag manifests would not cover the signature), and
    // a rerun into a bag holding a file this run would not write is refused.
    let e = fails(&["sign", bag.to_str().unwrap(), "--key", k, "--force"]);
    assert!(e.contains("BagIt"), "{e}");
    std::fs::write(bag.join("data/old-truth.geojson"), "{}").unwrap();
    let e = fails(&[
        "report",
        "-q",
        "--force",
        "--dsm",
        site.join("dsm.tif").to_str().unwrap(),
        "--detections",
        site.join("detections.geojson").to_str().unwrap(),
        "--bagit",
        "-o",
        bag.to_str().unwrap(),
    ]);
    assert!(e.contains("old-truth.geojson"), "{e}");
    std::fs::remove_file(bag.join("data/old-truth.geojson")).unwrap();

    // clearsight's own checks read the bag's data/.
    ok(&[
        "verify",
        bag.to_str().unwrap(),
        "--pubkey",
        key.with_extension("pub").to_str().unwrap_or_default(),
    ]);

    if let Some((valid, text)) = bagit_validate(&bag) {
        assert!(valid, "bagit.py says: {text}");
        let p = bag.join("data/zones.geojson");
        let mut b = std::fs::read(&p).unwrap();
        b[5] ^= 1;
        std::fs::write(&p, b).unwrap();
        let (valid, text) = bagit_validate(&bag).unwrap();
        assert!(!valid, "a changed byte must fail validation: {text}");
        assert!(text.contains("zones.geojson"), "{text}");
    }
}
