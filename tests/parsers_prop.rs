//! Property tests on every parser and on the zone join: any input gives a value or an
//! error, never a panic; well-formed inputs read back what was written; the R-tree join
//! agrees with a brute-force test. A fixed seed and a bounded number of cases keep the
//! pass reproducible and fast (raise `PROPTEST_CASES` locally for a longer hunt).

mod common;

use std::path::Path;

use clearsight::geometry::items::{grid_zones, Zone};
use clearsight::geometry::join::ZoneIndex;
use clearsight::io::vector::features::{items_from_geojson, zones_from_geojson, ReadOptions};
use clearsight::io::vector::items_csv::items_from_csv;
use clearsight::model::RecallModel;
use clearsight::units::parse_length_m;
use common::proptest_config;
use gdal::spatial_ref::SpatialRef;
use geo::{Contains, Point};
use proptest::prelude::*;
use serde_json::{json, Value};

fn utm() -> SpatialRef {
    let mut s = SpatialRef::from_epsg(32636).unwrap();
    s.set_axis_mapping_strategy(gdal::spatial_ref::AxisMappingStrategy::TraditionalGisOrder);
    s
}

/// Text that users, tools and attackers put in names.
fn odd_text() -> impl Strategy<Value = String> {
    prop_oneof![
        ".{0,40}",
        Just("<script>alert(1)</script>".to_string()),
        Just("javascript:alert(document.cookie)".to_string()),
        Just("\u{202E}gnp.exe\u{202C} \u{05D0}\u{05D1}".to_string()),
        Just("\u{0}\u{7}\u{1b}[31mred\r\n\t".to_string()),
        Just("../../etc/passwd".to_string()),
        Just("\"'`&;|$(rm -rf /)".to_string()),
        "[\\x00-\\x1f]{1,8}",
    ]
}

fn odd_value() -> impl Strategy<Value = Value> {
    prop_oneof![
        odd_text().prop_map(Value::from),
        any::<f64>().prop_map(|v| json!(v)),
        any::<i64>().prop_map(Value::from),
        Just(Value::Null),
        Just(json!([1, 2])),
        Just(json!({"a": {"b": []}})),
        Just(json!(1e308)),
        Just(json!("NaN")),
        Just(json!("inf")),
    ]
}

fn position() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => (30.0f64..34.0, 40.0f64..50.0).prop_map(|(x, y)| json!([x, y])),
        1 => (any::<f64>(), any::<f64>()).prop_map(|(x, y)| json!([x, y])),
        1 => Just(json!([1.0])),
        1 => Just(json!([])),
        1 => Just(json!(["a", "b"])),
        1 => (30.0f64..34.0, 40.0f64..50.0, any::<f64>()).prop_map(|(x, y, z)| json!([x, y, z])),
    ]
}

fn geometry() -> impl Strategy<Value = Value> {
    let ring = || prop::collection::vec(position(), 0..7);
    prop_oneof![
        position().prop_map(|p| json!({"type": "Point", "coordinates": p})),
        prop::collection::vec(ring(), 0..3)
            .prop_map(|r| json!({"type": "Polygon", "coordinates": r})),
        prop::collection::vec(prop::collection::vec(ring(), 0..3), 0..3)
            .prop_map(|m| json!({"type": "MultiPolygon", "coordinates": m})),
        Just(json!({"type": "LineString", "coordinates": [[31, 45], [32, 46]]})),
        Just(json!({"type": "GeometryCollection", "geometries": []})),
        Just(Value::Null),
    ]
}

fn feature() -> impl Strategy<Value = Value> {
    let keys = prop::sample::select(vec![
        "id",
        "name",
        "class",
        "label",
        "score",
        "confidence",
        "zone",
        "title",
        "x",
    ]);
    (geometry(), prop::collection::vec((keys, odd_value()), 0..5)).prop_map(|(g, props)| {
        let p: serde_json::Map<String, Value> =
            props.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
        json!({"type": "Feature", "geometry": g, "properties": p})
    })
}

fn collection() -> impl Strategy<Value = String> {
    (
        prop::collection::vec(feature(), 0..6),
        prop::option::of(prop::sample::select(vec![
            "EPSG:32636",
            "urn:ogc:def:crs:OGC:1.3:CRS84",
            "not a crs",
            "",
        ])),
    )
        .prop_map(|(f, crs)| {
            let mut fc = json!({"type": "FeatureCollection", "features": f});
            if let Some(c) = crs {
                fc["crs"] = json!({"type": "name", "properties": {"name": c}});
            }
            fc.to_string()
        })
}

proptest! {
    #![proptest_config(proptest_config(256))]

    #[test]
    fn geojson_items_and_zones_never_panic(text in collection()) {
        let t = utm();
        let opts = ReadOptions::new(&t, "--vector-crs", None, None);
        let path = Path::new("p.geojson");
        if let Ok((items, _)) = items_from_geojson(&text, path, opts) {
            prop_assert!(items.iter().all(|i| i.footprint.is_finite()));
            prop_assert!(items.iter().all(|i| i.score.is_none_or(|s| (0.0..=1.0).contains(&s))));
        }
        if let Ok((zones, _)) = zones_from_geojson(&text, path, opts) {
            let idx = ZoneIndex::new(&zones);
            for z in &zones {
                let (a, b, c, d) = z.bbox();
                let _ = idx.zones_at(0.5 * (a + c), 0.5 * (b + d));
            }
        }
    }

    #[test]
    fn any_text_as_geojson_never_panics(text in "\\PC{0,200}") {
        let t = utm();
        let opts = ReadOptions::new(&t, "--vector-crs", None, Some("EPSG:32636"));
        let _ = items_from_geojson(&text, Path::new("p.geojson"), opts);
        let _ = zones_from_geojson(&text, Path::new("p.geojson"), opts);
    }

    #[test]
    fn csv_never_panics(
        header in prop::sample::subsequence(vec!["x", "y", "xmin", "ymin", "xmax", "ymax", "score", "class", "id", "X"], 0..10),
        rows in prop::collection::vec(prop::collection::vec(prop_oneof![
            (30.0f64..34.0).prop_map(|v| v.to_string()),
            any::<f64>().prop_map(|v| v.to_string()),
            odd_text(),
            Just("\"quoted, comma\"".to_string()),
        ], 0..11), 0..6),
    ) {
        let mut text = header.join(",") + "\n";
        for r in rows {
            text.push_str(&r.join(","));
            text.push('\n');
        }
        let t = utm();
        let opts = ReadOptions::new(&t, "--vector-crs", None, None);
        if let Ok((items, _)) = items_from_csv(text.as_bytes(), Path::new("p.csv"), opts) {
            prop_assert!(items.iter().all(|i| i.footprint.is_finite()));
        }
    }

    #[test]
    fn well_formed_points_are_all_read(pts in prop::collection::vec((30.1f64..33.9, 40.1f64..49.9, 0.0f64..=1.0, odd_text()), 1..20)) {
        let features: Vec<Value> = pts.iter().map(|(x, y, s, name)| json!({
            "type": "Feature", "geometry": {"type": "Point", "coordinates": [x, y]},
            "properties": {"score": s, "class": name},
        })).collect();
        let text = json!({"type": "FeatureCollection", "features": features}).to_string();
        let t = utm();
        let (items, _) = items_from_geojson(&text, Path::new("p.geojson"), ReadOptions::new(&t, "--vector-crs", None, None)).unwrap();
        prop_assert_eq!(items.len(), pts.len());
        for (i, (_, _, s, _)) in items.iter().zip(&pts) {
            prop_assert_eq!(i.score, Some(*s));
        }
    }

    #[test]
    fn any_text_as_a_model_never_panics(text in "\\PC{0,300}") {
        let _ = RecallModel::from_toml_str(&text, "p.toml");
    }

    #[test]
    fn models_round_trip(
        classes in prop::collection::vec((odd_text(), 0.001f64..1.0, -1.0f64..-0.001, -50.0f64..150.0), 1..5),
        detector in odd_text(),
        height_as_text in any::<bool>(),
    ) {
        let mut toml = format!("detector = {}\n", toml_string(&detector));
        for (i, (name, h, k, x0)) in classes.iter().enumerate() {
            let h = if height_as_text { format!("\"{}cm\"", h * 100.0) } else { h.to_string() };
            toml.push_str(&format!("[[class]]\nname = {}\nheight = {h}\nk = {k:?}\nx0 = {x0:?}\n", toml_string(&format!("{i}{name}"))));
        }
        match RecallModel::from_toml_str(&toml, "p.toml") {
            Ok(m) => {
                let again = RecallModel::from_toml_str(&m.to_toml(None), "again").unwrap();
                prop_assert_eq!(again.classes.len(), m.classes.len());
                for (a, b) in again.classes.iter().zip(&m.classes) {
                    prop_assert_eq!(&a.name, &b.name);
                    prop_assert!((a.height_m - b.height_m).abs() <= 1e-12 * b.height_m);
                }
            }
            // Only names that are blank once trimmed may be refused.
            Err(e) => prop_assert!(e.to_string().contains("name"), "{e}\n{toml}"),
        }
    }

    #[test]
    fn any_text_as_a_length_never_panics(text in "\\PC{0,30}") {
        if let Ok(m) = parse_length_m(&text) {
            prop_assert!(m.is_finite());
        }
    }

    #[test]
    fn lengths_with_units_scale(v in -1e6f64..1e6, unit in prop::sample::select(vec![("m", 1.0), ("cm", 0.01), ("mm", 0.001), ("", 1.0), (" CM", 0.01)])) {
        let got = parse_length_m(&format!("{v}{}", unit.0)).unwrap();
        prop_assert!((got - v * unit.1).abs() <= 1e-12 * v.abs().max(1.0));
    }

    #[test]
    fn zone_index_agrees_with_brute_force(
        side in 1.0f64..9.0,
        stars in prop::collection::vec((0.0f64..40.0, 0.0f64..40.0, 0.5f64..8.0, 3usize..40, any::<bool>()), 0..6),
        pts in prop::collection::vec((-2.0f64..42.0, -2.0f64..42.0), 1..60),
    ) {
        let mut zones = grid_zones((0.0, 0.0, 40.0, 40.0), side);
        for (i, (cx, cy, r, n, hole)) in stars.iter().enumerate() {
            zones.push(star_zone(i, *cx, *cy, *r, *n, *hole));
        }
        let idx = ZoneIndex::new(&zones);
        let n_grid = zones.len() - stars.len();
        // Random points, plus every vertex of the star zones and of about 30 grid zones
        // (on their boundaries, the grid's shared by up to four zones).
        let step = n_grid.div_ceil(30).max(1);
        let vertices = zones[..n_grid].iter().step_by(step).chain(&zones[n_grid..])
            .flat_map(|z| z.polygons[0][0].clone());
        for (x, y) in pts.into_iter().chain(vertices) {
            // Half-open membership is strict containment of the point moved a little
            // east and a very little south (a symbolic perturbation): geo decides that.
            let moved = Point::new(x + 1e-6, y - 1e-12);
            let brute: Vec<usize> = zones.iter().enumerate()
                .filter(|(_, z)| z.to_geo().contains(&moved))
                .map(|(i, _)| i).collect();
            prop_assert_eq!(idx.zones_at(x, y), brute, "({}, {})", x, y);
            // The grid is a partition of [0, 40) × (0, 40]: every point there is in
            // exactly one of its zones.
            if (0.0..40.0).contains(&x) && y > 0.0 && y <= 40.0 {
                let grid_hits = idx.zones_at(x, y).iter().filter(|&&z| z < n_grid).count();
                prop_assert_eq!(grid_hits, 1, "({}, {}) is in {} grid zones", x, y, grid_hits);
            }
        }
    }
}

proptest! {
    #![proptest_config(proptest_config(12))]

    /// Above 2000 vertices validity is a sweep, not geo's O(v²) test: both must agree.
    #[test]
    fn large_zone_validity_agrees_with_geo(
        radii in prop::collection::vec(1.0f64..10.0, 2001..2400),
        swap in prop::option::of((0usize..2000, 0usize..2000)),
    ) {
        let n = radii.len();
        let mut ring: Vec<(f64, f64)> = radii.iter().enumerate().map(|(k, r)| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            (r * a.cos(), r * a.sin())
        }).collect();
        if let Some((i, j)) = swap {
            ring.swap(i, j);
        }
        ring.push(ring[0]);
        let z = Zone { id: "z".into(), name: "z".into(), polygons: vec![vec![ring]] };
        use geo::Validation;
        prop_assert_eq!(clearsight::geometry::validity::check_zone(&z).is_ok(), z.to_geo().is_valid());
    }
}

fn toml_string(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

/// A star-shaped zone of `n` points around (cx, cy), optionally with a square hole.
fn star_zone(i: usize, cx: f64, cy: f64, r: f64, n: usize, hole: bool) -> Zone {
    let mut ring: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let a = k as f64 / n as f64 * std::f64::consts::TAU;
            let rr = if k % 2 == 0 { r } else { 0.6 * r };
            (cx + rr * a.cos(), cy + rr * a.sin())
        })
        .collect();
    ring.push(ring[0]);
    let mut rings = vec![ring];
    if hole {
        let h = 0.2 * r;
        rings.push(vec![
            (cx - h, cy - h),
            (cx + h, cy - h),
            (cx + h, cy + h),
            (cx - h, cy + h),
            (cx - h, cy - h),
        ]);
    }
    Zone {
        id: format!("S{i}"),
        name: format!("star {i}"),
        polygons: vec![rings],
    }
}
