//! The report's GeoJSON layers: zones, detections and truth with every computed figure
//! as properties. Geometry is passed through a projection closure so the same builders
//! write RFC 7946 WGS84 or the raster's CRS.

use rayon::prelude::*;
use serde::Serialize;
use serde_json::{Map, Value};

use crate::error::Result;
use crate::geometry::items::{Footprint, Zone};
use crate::io::vector::{feature, point, polygon, Geometry};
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

/// Footprints as GeoJSON geometry, every vertex through one call of `project` (one
/// coordinate transformation for all of them, not one per footprint).
pub fn footprint_geometries<'f>(
    footprints: impl Iterator<Item = &'f Footprint> + Clone,
    project: Project,
) -> Result<Vec<Value>> {
    let mut counts = Vec::new();
    let pts: Vec<(f64, f64)> = footprints
        .clone()
        .flat_map(|f| {
            let v = vertices(f);
            counts.push(v.len());
            v
        })
        .collect();
    let projected = project(&pts)?;
    let mut at = 0;
    Ok(footprints
        .zip(counts)
        .map(|(f, n)| {
            let g = geometry_of(f, &projected[at..at + n]);
            at += n;
            g
        })
        .collect())
}

/// A footprint's vertices: its point, or its box's ring (closed, anticlockwise).
fn vertices(f: &Footprint) -> Vec<(f64, f64)> {
    match *f {
        Footprint::Point { x, y } => vec![(x, y)],
        Footprint::Box {
            xmin,
            ymin,
            xmax,
            ymax,
        } => vec![
            (xmin, ymin),
            (xmax, ymin),
            (xmax, ymax),
            (xmin, ymax),
            (xmin, ymin),
        ],
    }
}

/// The geometry of `f` from its [`vertices`], projected.
fn geometry_of(f: &Footprint, projected: &[(f64, f64)]) -> Value {
    match f {
        Footprint::Point { .. } => point(projected[0]),
        Footprint::Box { .. } => polygon(&[projected.to_vec()]),
    }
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
    let pairs = zone_pairs(results, zones);
    let geometries = pair_geometries(&pairs, project)?;
    // The properties in parallel; the features keep their order.
    Ok(pairs
        .par_iter()
        .zip(geometries)
        .map(|((r, _), g)| feature(g, zone_properties(r)))
        .collect())
}

/// The geometry of each of [`zone_features`], in its order, each vertex through
/// `project`.
///
/// # Errors
/// When `project` fails.
pub fn zone_geometries(
    results: &[ZoneResult],
    zones: &[Zone],
    project: Project,
) -> Result<Vec<Value>> {
    pair_geometries(&zone_pairs(results, zones), project)
}

/// Each pair's zone geometry, each vertex through `project`.
fn pair_geometries(pairs: &[(&ZoneResult, &Zone)], project: Project) -> Result<Vec<Value>> {
    pairs
        .iter()
        .map(|(_, z)| zone_geometry(z, project))
        .collect()
}

/// Each result with its zone (the first of that id), in the results' order; a result
/// whose zone is not among `zones` is left out. [`zone_features`] has one feature per
/// pair.
fn zone_pairs<'a>(results: &'a [ZoneResult], zones: &'a [Zone]) -> Vec<(&'a ZoneResult, &'a Zone)> {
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
    Ok(Geometry {
        kind: "MultiPolygon",
        coordinates: coords,
    }
    .to_value())
}

/// Every figure of a zone, flat, for GIS users, in the documented order (docs/commands.md,
/// "Fields of the vector outputs"): who it is (`id`, `name`, `rank`), the headline
/// (what remains), what was seen and found (one `found_<class>` and one
/// `mean_detectability_<class>` column per class), then the diagnostics and the rasters'
/// statistics over the imaged cells.
pub fn zone_properties(r: &ZoneResult) -> Map<String, Value> {
    match serde_json::to_value(ZoneFields::of(r)) {
        Ok(Value::Object(m)) => m,
        _ => Map::new(),
    }
}

/// Named values in their order, written as one JSON object, or as columns when
/// flattened into a struct (one per class in [`ZoneFields`]).
#[derive(Debug, Clone)]
pub struct Entries<T>(pub Vec<(String, T)>);

impl<T: Serialize> Serialize for Entries<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

/// A zone's fields in the vector outputs (zones.geojson, the GeoPackage's `zones`), in
/// their documented order: see [`zone_properties`] and the field table of docs/commands.md.
#[derive(Debug, Clone, Serialize)]
pub struct ZoneFields<'a> {
    /// The zone's id.
    pub id: &'a str,
    /// Its name.
    pub name: &'a str,
    /// Its place in the clearance order (1 first).
    pub rank: usize,
    /// `estimated`, or `not_imaged` (no finite figure).
    pub remaining_status: Option<crate::survey::remaining::Status>,
    /// Expected number of items remaining (the headline).
    pub remaining_expected: Option<f64>,
    /// Lower end of its 95 % interval.
    pub remaining_lo_95: Option<u64>,
    /// Upper end of its 95 % interval.
    pub remaining_hi_95: Option<u64>,
    /// P(at least one item remains).
    pub remaining_p_any: Option<f64>,
    /// Expected remaining per hectare (the default ranking).
    pub remaining_expected_per_ha: Option<f64>,
    /// The interval's lower end per hectare.
    pub remaining_lo_95_per_ha: Option<f64>,
    /// The interval's upper end per hectare.
    pub remaining_hi_95_per_ha: Option<f64>,
    /// Area, m².
    pub area_m2: f64,
    /// Share of the area with a valid detectability.
    pub imaged_fraction: Option<f64>,
    /// Detections counted in the zone.
    pub n_found: usize,
    /// `found_<class>`: detections counted per class, every class (0 where none).
    #[serde(flatten)]
    pub found: Entries<usize>,
    /// The map's D̄ of the reference class over the zone (unimaged as 0).
    pub mean_detectability: Option<f64>,
    /// The same through the calibration: the one the figures use.
    pub calibrated_detectability: Option<f64>,
    /// The D̄ of the diagnostic per-area figures.
    pub effective_detectability: Option<f64>,
    /// `mean_detectability_<class>`: the map's D̄ per class.
    #[serde(flatten)]
    pub mean_detectability_by_class: Entries<Option<f64>>,
    /// Diagnostic: n / D̄.
    pub expected_total_per_area: Option<f64>,
    /// Diagnostic: n / D̄ − n.
    pub expected_undetected_per_area: Option<f64>,
    /// Diagnostic: the Horvitz–Thompson total.
    pub expected_total_ht: f64,
    /// Diagnostic: the Horvitz–Thompson count missed.
    pub expected_undetected_ht: f64,
    /// Its standard error.
    pub ht_std_error: f64,
    /// Detections whose p was floored.
    pub ht_floored: usize,
    /// Whether floored p dominate it.
    pub ht_mostly_floored: bool,
    /// Diagnostic: the map's one-sided 95 % bound on the number present.
    pub upper_bound_95: Option<u64>,
    /// Whether that search stopped at its cap.
    pub upper_bound_capped: Option<bool>,
    /// Diagnostic: 1 − D̄, one present item missed.
    pub p_miss: Option<f64>,
    /// Detections per hectare.
    pub found_per_ha: Option<f64>,
    /// Diagnostic: n / D̄ per hectare.
    pub expected_total_per_area_per_ha: Option<f64>,
    /// Detectability over the imaged cells: mean.
    pub imaged_detectability_mean: Option<f64>,
    /// Its standard deviation.
    pub imaged_detectability_std: Option<f64>,
    /// Its 5th percentile.
    pub imaged_detectability_p05: Option<f64>,
    /// Its 95th percentile.
    pub imaged_detectability_p95: Option<f64>,
    /// Vegetation height over the imaged cells (m): mean.
    pub hv_mean_m: Option<f64>,
    /// Its standard deviation.
    pub hv_std_m: Option<f64>,
    /// Its 5th percentile.
    pub hv_p05_m: Option<f64>,
    /// Its 95th percentile.
    pub hv_p95_m: Option<f64>,
    /// Foliar cover over the imaged cells (%): mean.
    pub fcover_mean_pct: Option<f64>,
    /// Its standard deviation.
    pub fcover_std_pct: Option<f64>,
    /// Its 5th percentile.
    pub fcover_p05_pct: Option<f64>,
    /// Its 95th percentile.
    pub fcover_p95_pct: Option<f64>,
}

impl<'a> ZoneFields<'a> {
    /// The fields of zone `r`.
    pub fn of(r: &'a ZoneResult) -> Self {
        let e = &r.estimate;
        let ht = &e.horvitz_thompson;
        let s = |x: &Option<crate::survey::coverage::ZoneRasterStats>| {
            x.as_ref().and_then(|s| s.summary)
        };
        let (det, hv, fc) = (
            r.layers.detectability.summary,
            s(&r.layers.hv_m),
            s(&r.layers.fcover_pct),
        );
        let rem = e.remaining.as_ref();
        // Every class of the map, 0 where none was found (a detection counts under the
        // map class it was weighed by, so no found class is missing here).
        let found = r
            .layers
            .detectability_by_class
            .keys()
            .map(|c| {
                (
                    format!("found_{c}"),
                    r.found_by_class.get(c).copied().unwrap_or(0),
                )
            })
            .collect();
        ZoneFields {
            id: &r.id,
            name: &r.name,
            rank: r.rank,
            remaining_status: rem.map(|x| x.status),
            remaining_expected: rem.and_then(|x| x.expected),
            remaining_lo_95: rem.and_then(|x| x.interval_95).map(|i| i[0]),
            remaining_hi_95: rem.and_then(|x| x.interval_95).map(|i| i[1]),
            remaining_p_any: rem.and_then(|x| x.p_any),
            remaining_expected_per_ha: rem.and_then(|x| x.expected_per_ha),
            remaining_lo_95_per_ha: rem.and_then(|x| x.interval_95_per_ha).map(|i| i[0]),
            remaining_hi_95_per_ha: rem.and_then(|x| x.interval_95_per_ha).map(|i| i[1]),
            area_m2: e.area_m2,
            imaged_fraction: e.imaged_fraction,
            n_found: e.n_found,
            found: Entries(found),
            mean_detectability: e.mean_detectability,
            calibrated_detectability: e.calibrated.as_ref().map(|c| c.mean_detectability),
            effective_detectability: e.effective_detectability,
            mean_detectability_by_class: Entries(
                r.layers
                    .detectability_by_class
                    .iter()
                    .map(|(c, d)| (format!("mean_detectability_{c}"), *d))
                    .collect(),
            ),
            expected_total_per_area: e.per_area_expected_total,
            expected_undetected_per_area: e.per_area_expected_undetected,
            expected_total_ht: ht.expected_total,
            expected_undetected_ht: ht.expected_undetected,
            ht_std_error: ht.std_error,
            ht_floored: ht.n_floored,
            ht_mostly_floored: crate::report::page::floors_dominate(ht),
            upper_bound_95: e.upper_bound.map(|u| u.count),
            upper_bound_capped: e.upper_bound.map(|u| u.capped),
            p_miss: e.p_miss,
            found_per_ha: e.found_per_ha,
            expected_total_per_area_per_ha: e.expected_total_per_area_per_ha,
            imaged_detectability_mean: det.map(|d| d.mean),
            imaged_detectability_std: det.map(|d| d.std),
            imaged_detectability_p05: det.map(|d| d.p05),
            imaged_detectability_p95: det.map(|d| d.p95),
            hv_mean_m: hv.map(|d| d.mean),
            hv_std_m: hv.map(|d| d.std),
            hv_p05_m: hv.map(|d| d.p05),
            hv_p95_m: hv.map(|d| d.p95),
            fcover_mean_pct: fc.map(|d| d.mean),
            fcover_std_pct: fc.map(|d| d.std),
            fcover_p05_pct: fc.map(|d| d.p05),
            fcover_p95_pct: fc.map(|d| d.p95),
        }
    }
}

/// A detection's fields in the vector outputs (detections.geojson, the GeoPackage's
/// `detections`), in their documented order; the report adds `matched_truth` with
/// `--truth`.
#[derive(Debug, Clone, Serialize)]
pub struct DetectionFields<'a> {
    /// The detection's id.
    pub id: &'a str,
    /// The class it was given.
    pub class: Option<&'a str>,
    /// Its confidence.
    pub score: Option<f64>,
    /// `used`, `below_min_score` or `outside_raster`.
    pub status: crate::survey::site::Status,
    /// The class whose detectability it was weighed by.
    pub class_used: &'a str,
    /// Whether its class is one of the model's.
    pub class_known: bool,
    /// The detectability at its centre.
    pub detectability_centre: Option<f64>,
    /// The mean detectability over its box.
    pub detectability_box: Option<f64>,
    /// The calibrated detectability at it, with a calibration.
    pub calibrated_detectability: Option<f64>,
    /// The zones it counts in.
    pub zones: &'a [String],
}

impl<'a> DetectionFields<'a> {
    /// The fields of detection `d`.
    pub fn of(d: &'a DetectionResult) -> Self {
        DetectionFields {
            id: &d.item.id,
            class: d.item.class.as_deref(),
            score: d.item.score,
            status: d.status,
            class_used: &d.class_used,
            class_known: d.class_known,
            detectability_centre: d.detectability_centre,
            detectability_box: d.detectability_box,
            calibrated_detectability: d.calibrated_detectability,
            zones: &d.zones,
        }
    }
}

/// A reference item's fields in the vector outputs (truth.geojson, the GeoPackage's
/// `truth`), in their documented order.
#[derive(Debug, Clone, Serialize)]
pub struct TruthFields<'a> {
    /// The item's id.
    pub id: &'a str,
    /// `used` or `outside_raster`.
    pub status: crate::survey::field_qa::TruthStatus,
    /// Its class as given.
    pub class: Option<&'a str>,
    /// The class whose detectability predicts it.
    pub class_used: &'a str,
    /// Whether its class is one of the model's.
    pub class_known: bool,
    /// The map's detectability at it.
    pub predicted_detectability: Option<f64>,
    /// Foliar cover above its height in its cell, %.
    pub fcover_pct: Option<f64>,
    /// Vegetation height in its cell, m.
    pub hv_m: Option<f64>,
    /// The median Hv of its cell's eight neighbours, m.
    pub hv_around_m: Option<f64>,
    /// Whether a detection matched it.
    pub found: bool,
    /// The detection that did.
    pub detection: Option<&'a str>,
    /// The zone it is counted in: the first zone its centre lies in, or `outside` (the
    /// id of the "outside zones" row) when it lies in none.
    pub zone: &'a str,
}

impl<'a> TruthFields<'a> {
    /// The fields of reference item `t`.
    pub fn of(t: &'a crate::survey::field_qa::TruthResult) -> Self {
        TruthFields {
            id: &t.item.id,
            status: t.status,
            class: t.item.class.as_deref(),
            class_used: &t.class_used,
            class_known: t.class_known,
            predicted_detectability: t.predicted,
            fcover_pct: t.fcover_pct,
            hv_m: t.hv_m,
            hv_around_m: t.hv_around_m,
            found: t.found,
            detection: t.detection.as_deref(),
            zone: t
                .zone
                .as_deref()
                .unwrap_or(crate::geometry::items::OUTSIDE_ZONE_ID),
        }
    }
}

/// Detection features in the order given (the readers' canonical order); `extra(i)` adds
/// properties (e.g. the matched truth id).
///
/// # Errors
/// Reprojection failures.
pub fn detection_features(
    dets: &[DetectionResult],
    project: Project,
    extra: &(dyn Fn(usize) -> Map<String, Value> + Sync),
) -> Result<Vec<Value>> {
    let geometries = footprint_geometries(dets.iter().map(|d| &d.item.footprint), project)?;
    // The properties, the bulk of the work, in parallel; the features keep their order.
    Ok(dets
        .par_iter()
        .zip(geometries)
        .enumerate()
        .map(|(i, (d, g))| {
            let mut p = match serde_json::to_value(DetectionFields::of(d)) {
                Ok(Value::Object(m)) => m,
                _ => Map::new(),
            };
            p.extend(extra(i));
            feature(g, p)
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use std::cell::Cell;

    /// One transformation for all footprints, each geometry from its own vertices, in
    /// order: a box as its closed ring, a point as itself.
    #[test]
    fn footprints_are_projected_in_one_call_each_from_its_own_vertices() {
        let fps = [
            Footprint::Point { x: 1.0, y: 2.0 },
            Footprint::Box {
                xmin: 10.0,
                ymin: 20.0,
                xmax: 11.0,
                ymax: 22.0,
            },
            Footprint::Point { x: -3.0, y: 4.5 },
        ];
        let calls = Cell::new(0);
        let shift = |pts: &[(f64, f64)]| -> Result<Vec<(f64, f64)>> {
            calls.set(calls.get() + 1);
            Ok(pts.iter().map(|&(x, y)| (x + 100.0, 2.0 * y)).collect())
        };
        let got = footprint_geometries(fps.iter(), &shift).unwrap();
        assert_eq!(calls.get(), 1);
        assert_eq!(got.len(), 3);
        assert_eq!(
            got[0],
            json!({"type": "Point", "coordinates": [101.0, 4.0]})
        );
        assert_eq!(
            got[1]["coordinates"],
            json!([[
                [110.0, 40.0],
                [111.0, 40.0],
                [111.0, 44.0],
                [110.0, 44.0],
                [110.0, 40.0]
            ]])
        );
        assert_eq!(got[1]["type"], "Polygon");
        assert_eq!(got[2], json!({"type": "Point", "coordinates": [97.0, 9.0]}));
    }
}
