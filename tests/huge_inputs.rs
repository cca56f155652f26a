//! Huge inputs in reasonable time: a zone of 10⁶ vertices with 10⁶ detections in it,
//! holes, multipolygons and zero-area zones, through the library and the real binary.

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use clearsight::geometry::items::Zone;
use clearsight::geometry::join::ZoneIndex;
use clearsight::geometry::validity::check_zone;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn circle(n: usize, r: f64, c: (f64, f64)) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            (c.0 + r * a.cos(), c.1 + r * a.sin())
        })
        .collect();
    v.push(v[0]);
    v
}

#[test]
fn million_vertex_zone_with_a_million_points() {
    let t = Instant::now();
    let zone = Zone {
        id: "big".into(),
        name: "big".into(),
        polygons: vec![
            vec![
                circle(1_000_000, 100.0, (0.0, 0.0)),
                circle(1_000, 10.0, (0.0, 0.0)),
            ],
            vec![circle(1_000, 5.0, (300.0, 0.0))],
        ],
    };
    check_zone(&zone).unwrap();
    let idx = ZoneIndex::new(std::slice::from_ref(&zone));
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut inside = 0usize;
    for _ in 0..1_000_000 {
        let (x, y): (f64, f64) = (
            rng.random_range(-110.0..110.0),
            rng.random_range(-110.0..110.0),
        );
        let d = (x * x + y * y).sqrt();
        let hit = !idx.zones_at(x, y).is_empty();
        // Away from the boundaries (the polygon's chords lie within 1e-5 of the circle).
        if (d - 100.0).abs() > 1e-3 && (d - 10.0).abs() > 1e-2 {
            assert_eq!(hit, d < 100.0 && d > 10.0, "({x}, {y})");
        }
        inside += usize::from(hit);
    }
    assert!(inside > 500_000);
    assert!(idx.zones_at(300.0, 0.0) == [0]);
    assert!(
        t.elapsed() < Duration::from_secs(120),
        "took {:?}",
        t.elapsed()
    );
}

/// Writes a FeatureCollection of zones given in UTM 36N.
fn write_zones(path: &Path, zones: &[(&str, serde_json::Value)]) {
    let features: Vec<serde_json::Value> = zones
        .iter()
        .map(|(name, g)| serde_json::json!({"type": "Feature", "properties": {"name": name}, "geometry": g}))
        .collect();
    let fc = serde_json::json!({"type": "FeatureCollection", "features": features});
    std::fs::write(path, fc.to_string()).unwrap();
}

fn coords(ring: &[(f64, f64)]) -> Vec<[f64; 2]> {
    ring.iter().map(|p| [p.0, p.1]).collect()
}

#[test]
fn report_on_huge_holed_multi_and_zero_area_zones() {
    let dir = tempfile::tempdir().unwrap();
    let gt = [500_000.0, 0.5, 0.0, 5_600_100.0, 0.0, -0.5];
    let dsm = dir.path().join("dsm.tif");
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let values: Vec<f32> = (0..200 * 200)
        .map(|_| 100.0 + rng.random::<f32>() * 0.05)
        .collect();
    write_f32(&dsm, 200, 200, values, Some(gt), Some(&utm36()), None);
    let det = dir.path().join("det.tif");
    ok(&[
        "detectability",
        // 50 cm pixels: a zones test, not a survey.
        "--allow-coarse-gsd",
        dsm.to_str().unwrap(),
        "--sigma",
        "1",
        "--cell",
        "2",
        "-o",
        det.to_str().unwrap(),
        "-q",
    ]);
    let c = (500_050.0, 5_600_050.0);
    let big = circle(300_000, 40.0, c);
    let hole = circle(500, 5.0, c);
    let zones = dir.path().join("zones.geojson");
    write_zones(
        &zones,
        &[
            (
                "big <with> hole",
                serde_json::json!({"type": "Polygon", "coordinates": [coords(&big), coords(&hole)]}),
            ),
            (
                "two parts",
                serde_json::json!({"type": "MultiPolygon", "coordinates": [
                    [coords(&circle(50, 3.0, (500_005.0, 5_600_005.0)))],
                    [coords(&circle(50, 3.0, (500_095.0, 5_600_005.0)))],
                ]}),
            ),
            (
                "flat",
                serde_json::json!({"type": "Polygon", "coordinates": [[[500_001.0, 5_600_001.0], [500_002.0, 5_600_001.0], [500_003.0, 5_600_001.0], [500_001.0, 5_600_001.0]]]}),
            ),
        ],
    );
    // 300 000 detections, most inside the big zone.
    let mut text = String::from("x,y,score,class\n");
    for _ in 0..300_000 {
        let (a, r) = (
            rng.random::<f64>() * std::f64::consts::TAU,
            39.0 * rng.random::<f64>().sqrt(),
        );
        text.push_str(&format!(
            "{:.3},{:.3},0.9,PFM-1\n",
            c.0 + r * a.cos(),
            c.1 + r * a.sin()
        ));
    }
    let dets = dir.path().join("dets.csv");
    std::fs::write(&dets, text).unwrap();
    let out = dir.path().join("rep");
    let t = Instant::now();
    let o = ok(&[
        "report",
        "--detections",
        dets.to_str().unwrap(),
        "--zones",
        zones.to_str().unwrap(),
        "--detectability",
        det.to_str().unwrap(),
        "--vector-crs",
        "EPSG:32636",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(
        t.elapsed() < Duration::from_secs(180),
        "took {:?}",
        t.elapsed()
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.len() < 8_000_000, "report of {} bytes", html.len());
    assert!(html.contains("markers drawn") && html.contains("evenly spaced"));
    assert!(html.contains("big &lt;with&gt; hole") || html.contains("big &#60;with&#62; hole"));
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let zones_out = summary["zones"].as_array().unwrap();
    assert_eq!(zones_out.len(), 2, "the zero-area zone is left out");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!stderr.contains("panicked"));
    assert!(
        summary["warnings"].to_string().contains("zero area"),
        "{}",
        summary["warnings"]
    );
}
