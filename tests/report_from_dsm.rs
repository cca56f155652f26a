//! A report made from a DSM by a Rust program through [`clearsight::report::run`], with
//! no host of its own: the library makes the detectability map, the same map
//! `clearsight detectability` makes from that DSM.

mod common;

use clearsight::geometry::items::{Footprint, Item, Zone};
use clearsight::report::run::{DetectionSource, DsmMap, MapSource, Silent, ZoneSource};
use clearsight::report::{run, ReportRequest};

use common::{ok, read_bands, write_tiff_at_1cm};

/// The DSM's corner (UTM 36N, as [`common::tiff_at_1cm`] places it) and size in pixels.
const X0: f64 = 500_000.0;
const Y0: f64 = 5_600_000.0;
const W: usize = 400;
const H: usize = 200;

/// A 4 m × 2 m DSM at 1 cm: the west half bare ground, the east half grass 15 cm tall
/// (three pixels in four), with a hole of nodata in the west half.
fn dsm() -> Vec<f32> {
    (0..W * H)
        .map(|i| {
            let (x, y) = (i % W, i / W);
            let ground = 200.0 + 0.0005 * y as f32;
            if (20..40).contains(&x) && (30..60).contains(&y) {
                -9999.0
            } else if x >= W / 2 && (x * 7 + y * 3) % 4 != 0 {
                ground + 0.15
            } else {
                ground
            }
        })
        .collect()
}

/// A zone `name` of the DSM's full height from `west` to `west + 2` m.
fn half(name: &str, west: f64) -> Zone {
    let south = Y0 - H as f64 * 0.01;
    Zone {
        id: name.into(),
        name: name.into(),
        polygons: vec![vec![vec![
            (west, south),
            (west + 2.0, south),
            (west + 2.0, Y0),
            (west, Y0),
            (west, south),
        ]]],
    }
}

#[test]
fn a_report_from_a_dsm_needs_no_host_of_its_own() {
    clearsight::io::init_gdal();
    let dir = tempfile::tempdir().unwrap();
    let dsm_path = dir.path().join("dsm.tif");
    write_tiff_at_1cm(&dsm_path, (W, H), dsm(), Some(-9999.0), &[]);
    let found = Item {
        id: "D1".into(),
        class: None,
        score: Some(0.9),
        footprint: Footprint::Point {
            x: X0 + 1.0,
            y: Y0 - 1.0,
        },
        feature: 0,
    };
    let mut request = ReportRequest::new(
        DetectionSource::Items(vec![found]),
        MapSource::Dsm(DsmMap::new(&dsm_path)),
        dir.path().join("report"),
    );
    request.zones = ZoneSource::Zones(vec![half("west", X0), half("east", X0 + 2.0)]);

    let written = run(&request, &Silent).unwrap();

    assert_eq!(written.zones, 2);
    assert!(written.report().is_file());
    for f in ["detectability.tif", "detectability.qml", "summary.json"] {
        assert!(written.files.contains(&f), "{f} in {:?}", written.files);
        assert!(written.folder.join(f).is_file(), "{f} written");
    }
    // The map is the one `clearsight detectability` makes from the DSM for the default
    // model's one class (PFM-1, 2 cm tall), value for value.
    let by_cli = dir.path().join("by_cli.tif");
    ok(&[
        "detectability",
        "-q",
        "--object-height",
        "2cm",
        dsm_path.to_str().unwrap(),
        "-o",
        by_cli.to_str().unwrap(),
    ]);
    let made = read_bands(&written.folder.join("detectability.tif"));
    assert_eq!(made.len(), 3, "Hv, Fcover, detectability");
    assert_eq!(made, read_bands(&by_cli));
    // The bare half was seen; the grass half hardly at all.
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(written.folder.join("summary.json")).unwrap(),
    )
    .unwrap();
    let seen = |name: &str| {
        summary["zones"]
            .as_array()
            .unwrap()
            .iter()
            .find(|z| z["name"] == name)
            .unwrap_or_else(|| panic!("zone {name} in {summary}"))["estimate"]["mean_detectability"]
            .as_f64()
            .unwrap()
    };
    assert!(seen("west") > 0.8, "west: {}", seen("west"));
    assert!(seen("east") < 0.1, "east: {}", seen("east"));
}
