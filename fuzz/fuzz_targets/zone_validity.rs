//! The large-zone validity sweep against geo's exact O(v²) check. The input's bytes give a
//! small ring of integer points; each edge is cut into a power of two of collinear pieces (exact,
//! since the points are multiples of 1024), so the same shape has over 2000 vertices and takes the
//! sweep. The sweep may be stricter than geo (it refuses spikes that geo lets through),
//! never laxer: what it accepts, geo accepts.
#![no_main]

use clearsight::geometry::items::Zone;
use clearsight::geometry::validity::{check_zone, SMALL_ZONE_VERTICES};
use geo::Validation;
use libfuzzer_sys::fuzz_target;

/// Points are multiples of this, so cutting an edge into a power of two ≤ it is exact.
const SCALE: f64 = 1024.0;

fn zone(ring: Vec<(f64, f64)>) -> Zone {
    Zone {
        id: "f".into(),
        name: "f".into(),
        polygons: vec![vec![ring]],
    }
}

fuzz_target!(|data: &[u8]| {
    let mut pts: Vec<(f64, f64)> = data
        .chunks_exact(2)
        .take(200)
        .map(|c| (f64::from(c[0] % 32) * SCALE, f64::from(c[1] % 32) * SCALE))
        .collect();
    if pts.len() < 3 {
        return;
    }
    pts.push(pts[0]);
    let edges = pts.len() - 1;
    let pieces = (SMALL_ZONE_VERTICES / edges + 1).next_power_of_two();
    let mut fine = Vec::with_capacity(edges * pieces + 1);
    for w in pts.windows(2) {
        let (a, b) = (w[0], w[1]);
        for i in 0..pieces {
            let t = i as f64 / pieces as f64;
            fine.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
        }
    }
    fine.push(pts[0]);
    assert!(fine.len() > SMALL_ZONE_VERTICES);
    let sweep_ok = check_zone(&zone(fine)).is_ok();
    let geo_ok = zone(pts).to_geo().is_valid();
    assert!(!sweep_ok || geo_ok, "the sweep accepted a ring geo refuses");
});
