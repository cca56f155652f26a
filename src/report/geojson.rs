//! The report's GeoJSON layers: zones, detections and truth with every computed figure
//! as properties. Geometry is passed through a projection closure so the same builders
//! write RFC 7946 WGS84 or the raster's CRS.

use serde_json::{json, Map, Value};

use crate::error::Result;
use crate::geometry::items::{Footprint, Zone};
use crate::io::vector::{feature, point, polygon};
use crate::survey::site::{DetectionResult, ZoneResult};

/// Projects a list of points (raster CRS → output CRS).
pub type Project<'a> = &'a dyn Fn(&[(f64, f64)]) -> Result<Vec<(f64, f64)>>;

/// The map inside a JSON object (empty for any other value).
pub fn obj(v: Value) -> Map<String, Value> {
    match v {
        Value::Object(m) => m,
        _ => Map::new(),
    }
}

/// A footprint as GeoJSON geometry.
pub fn footprint_geometry(f: &Footprint, project: Project) -> Result<Value> {
    Ok(match *f {
        Footprint::Point { x, y } => point(project(&[(x, y)])?[0]),
        Footprint::Box {
            xmin,
            ymin,
            xmax,
            ymax,
        } => polygon(&[project(&[
            (xmin, ymin),
            (xmax, ymin),
            (xmax, ymax),
            (xmin, ymax),
            (xmin, ymin),
        ])?]),
    })
}

/// Zone features in priority order; `zones` gives the geometry by id.
///
/// # Errors
/// Reprojection failures.
pub fn zone_features(
    results: &[ZoneResult],
    zones: &[Zone],
    project: Project,
) -> Result<Vec<Value>> {
    zone_pairs(results, zones)
        .into_iter()
        .map(|(r, z)| Ok(feature(zone_geometry(z, project)?, zone_properties(r))))
        .collect()
}

/// Each result with its zone (the first of that id), in the results' order; a result
/// whose zone is not among `zones` is left out. [`zone_features`] has one feature per
/// pair.
pub fn zone_pairs<'a>(
    results: &'a [ZoneResult],
    zones: &'a [Zone],
) -> Vec<(&'a ZoneResult, &'a Zone)> {
    // By id in a map: a linear search per result is quadratic in the zones (10⁴ zones
    // made it a seventh of a report's time).
    let by_id: std::collections::HashMap<&str, &Zone> =
        zones.iter().rev().map(|z| (z.id.as_str(), z)).collect();
    results
        .iter()
        .filter_map(|r| by_id.get(r.id.as_str()).map(|z| (r, *z)))
        .collect()
}

/// A zone's polygons as a GeoJSON MultiPolygon, each vertex through `project`.
///
/// # Errors
/// Reprojection failures.
pub fn zone_geometry(z: &Zone, project: Project) -> Result<Value> {
    let mut polys = Vec::new();
    for p in &z.polygons {
        let rings: Result<Vec<Vec<(f64, f64)>>> = p.iter().map(|ring| project(ring)).collect();
        polys.push(rings?);
    }
    let coords: Vec<Vec<Vec<[f64; 2]>>> = polys
        .iter()
        .map(|p| {
            p.iter()
                .map(|r| r.iter().map(|q| [q.0, q.1]).collect())
                .collect()
        })
        .collect();
    Ok(json!({"type": "MultiPolygon", "coordinates": coords}))
}

/// Every figure of a zone, flat, for GIS users.
pub fn zone_properties(r: &ZoneResult) -> Map<String, Value> {
    let e = &r.estimate;
    let ht = &e.horvitz_thompson;
    let s =
        |x: &Option<crate::survey::coverage::ZoneRasterStats>| x.as_ref().and_then(|s| s.summary);
    let det = r.layers.detectability.summary;
    let hv = s(&r.layers.hv_m);
    let fc = s(&r.layers.fcover_pct);
    obj(json!({
        "id": r.id,
        "name": r.name,
        "rank": r.rank,
        "area_m2": e.area_m2,
        "n_found": e.n_found,
        "found_by_class": r.found_by_class,
        "mean_detectability": e.mean_detectability,
        "imaged_fraction": e.imaged_fraction,
        "effective_detectability": e.effective_detectability,
        "detectability_by_class": r.layers.detectability_by_class,
        "expected_total_per_area": e.per_area_expected_total,
        "expected_undetected_per_area": e.per_area_expected_undetected,
        "expected_total_ht": ht.expected_total,
        "expected_undetected_ht": ht.expected_undetected,
        "ht_std_error": ht.std_error,
        "ht_floored": ht.n_floored,
        "upper_bound_95": e.upper_bound.map(|u| u.count),
        "upper_bound_capped": e.upper_bound.map(|u| u.capped),
        "p_miss": e.p_miss,
        "found_per_ha": e.found_per_ha,
        "expected_per_ha": e.expected_per_ha,
        "valid_area_fraction": r.layers.detectability.valid_fraction,
        "detectability_mean": det.map(|d| d.mean),
        "detectability_std": det.map(|d| d.std),
        "detectability_p05": det.map(|d| d.p05),
        "detectability_p95": det.map(|d| d.p95),
        "hv_mean_m": hv.map(|d| d.mean),
        "hv_std_m": hv.map(|d| d.std),
        "hv_p05_m": hv.map(|d| d.p05),
        "hv_p95_m": hv.map(|d| d.p95),
        "fcover_mean_pct": fc.map(|d| d.mean),
        "fcover_std_pct": fc.map(|d| d.std),
        "fcover_p05_pct": fc.map(|d| d.p05),
        "fcover_p95_pct": fc.map(|d| d.p95),
        "calibrated_detectability": e.calibrated.as_ref().map(|c| c.mean_detectability),
        "calibrated_expected_total": e.calibrated.as_ref().map(|c| c.expected_total),
        "calibrated_expected_undetected": e.calibrated.as_ref().map(|c| c.expected_undetected),
        "calibrated_interval_95_lo": e.calibrated.as_ref().map(|c| c.interval_95[0]),
        "calibrated_interval_95_hi": e.calibrated.as_ref().map(|c| c.interval_95[1]),
        "calibrated_p_remaining": e.calibrated.as_ref().map(|c| c.p_remaining),
        "ht_mostly_floored": crate::report::page::floors_dominate(ht),
    }))
}

/// Detection features in the order given (the readers' canonical order); `extra(i)` adds
/// properties (e.g. the matched truth id).
///
/// # Errors
/// Reprojection failures.
pub fn detection_features(
    dets: &[DetectionResult],
    project: Project,
    extra: &dyn Fn(usize) -> Map<String, Value>,
) -> Result<Vec<Value>> {
    let mut out = Vec::with_capacity(dets.len());
    for (i, d) in dets.iter().enumerate() {
        let mut p = obj(json!({
            "id": d.item.id,
            "class": d.item.class,
            "score": d.item.score,
            "status": d.status,
            "class_used": d.class_used,
            "class_known": d.class_known,
            "detectability_centre": d.detectability_centre,
            "detectability_box": d.detectability_box,
            "calibrated_detectability": d.calibrated_detectability,
            "zones": d.zones,
        }));
        p.extend(extra(i));
        out.push(feature(footprint_geometry(&d.item.footprint, project)?, p));
    }
    Ok(out)
}
