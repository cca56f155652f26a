//! Reading detections, ground truth and zones from GeoJSON or CSV, reprojected to the
//! detectability raster's CRS.
//!
//! CRS rule: RFC 7946 WGS84 longitude/latitude unless the file's legacy `crs` member
//! names another, or the caller overrides it (`--vector-crs`). Coordinates that cannot be
//! WGS84 (|x| > 180 or |y| > 90) under the default are refused with the fix.

use std::path::Path;

use gdal::spatial_ref::SpatialRef;
use geojson::{GeoJson, Geometry, Value as Geo};
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::io::vector::{spatial_ref, wgs84, Reprojector};
use crate::items::{Footprint, Item, Zone};

/// How to read a vector file.
#[derive(Clone, Copy)]
pub struct ReadOptions<'a> {
    /// The CRS to reproject into (the raster's).
    pub target: &'a SpatialRef,
    /// A CRS that overrides the file's (`--vector-crs`).
    pub override_crs: Option<&'a str>,
}

/// What was read, besides the items.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ReadNotes {
    /// The CRS the file was read in, and why.
    pub crs: String,
    /// Problems that did not stop the report.
    pub warnings: Vec<String>,
}

fn verr(path: &Path, message: impl Into<String>) -> Error {
    Error::Vector {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

fn is_csv(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
}

/// Reads detections or truth items (GeoJSON Points or Polygon boxes, or CSV), in
/// their canonical order ([`crate::items::sort_canonical`]): nothing downstream depends
/// on the order of the file's features.
///
/// # Errors
/// [`Error::Vector`] naming the file, the feature and the field; [`Error::Crs`].
pub fn read_items(path: &Path, opts: ReadOptions) -> Result<(Vec<Item>, ReadNotes)> {
    let (mut items, notes) = if is_csv(path) {
        crate::io::items_csv::read_items_csv(path, opts)?
    } else {
        items_from_geojson(&read_text(path)?, path, opts)?
    };
    crate::items::sort_canonical(&mut items);
    Ok((items, notes))
}

/// Parses detections or truth items from GeoJSON text; `path` names the source in errors.
///
/// # Errors
/// As [`read_items`].
pub fn items_from_geojson(
    text: &str,
    path: &Path,
    opts: ReadOptions,
) -> Result<(Vec<Item>, ReadNotes)> {
    let (features, crs, mut notes) = parse_geojson(text, path, opts)?;
    let proj = Reprojector::new(&crs, opts.target)?;
    let mut items = Vec::with_capacity(features.len());
    let mut no_score = 0;
    for (i, f) in features.iter().enumerate() {
        let n = i + 1;
        let props = f.properties.clone().unwrap_or_default();
        let id = feature_id(f, &props).unwrap_or_else(|| n.to_string());
        let at = |what: &str| format!("feature {n} (id {}): {what}", short(&id));
        let geom = f
            .geometry
            .as_ref()
            .ok_or_else(|| verr(path, at("has no geometry; give a Point or a Polygon box")))?;
        let footprint = footprint(
            path,
            geom,
            &proj,
            opts.override_crs.is_none() && is_wgs84(&crs),
            &at,
        )?;
        let class = text_prop(&props, &["class", "label", "class_name", "name"]);
        let score = match number_prop(&props, &["score", "confidence", "conf"]) {
            Some(Ok(s)) if (0.0..=1.0).contains(&s) => Some(s),
            Some(Ok(s)) => {
                return Err(verr(
                    path,
                    at(&format!(
                        "score {s} is outside 0–1; give confidence as a fraction (0.87, not 87)"
                    )),
                ))
            }
            Some(Err(v)) => {
                return Err(verr(
                    path,
                    at(&format!("score '{}' is not a number", short(&v))),
                ))
            }
            None => {
                no_score += 1;
                None
            }
        };
        items.push(Item {
            id,
            class,
            score,
            footprint,
            feature: n,
        });
    }
    if no_score > 0 {
        notes.warnings.push(format!(
            "{}: {no_score} of {} features have no 'score' or 'confidence' property; they are kept whatever --min-score says",
            path.display(),
            items.len()
        ));
    }
    Ok((items, notes))
}

/// Reads zones: GeoJSON Polygons or MultiPolygons with a `name`.
///
/// # Errors
/// [`Error::Vector`] for missing or invalid geometry (self-intersections, too few
/// points) and for two zones with one id. Zones come sorted by id, whatever the
/// file's order.
pub fn read_zones(path: &Path, opts: ReadOptions) -> Result<(Vec<Zone>, ReadNotes)> {
    let (mut zones, notes) = zones_from_geojson(&read_text(path)?, path, opts)?;
    zones.sort_by(|a, b| a.id.cmp(&b.id));
    if let Some(w) = zones.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(verr(
            path,
            format!(
                "two zones have the id '{}' ('{}' and '{}'); give every zone a unique 'id' property, or none (zones are then numbered)",
                short(&w[0].id),
                short(&w[0].name),
                short(&w[1].name)
            ),
        ));
    }
    Ok((zones, notes))
}

/// Parses zones from GeoJSON text; `path` names the source in errors.
///
/// # Errors
/// As [`read_zones`].
pub fn zones_from_geojson(
    text: &str,
    path: &Path,
    opts: ReadOptions,
) -> Result<(Vec<Zone>, ReadNotes)> {
    let (features, crs, mut notes) = parse_geojson(text, path, opts)?;
    let proj = Reprojector::new(&crs, opts.target)?;
    let check_wgs = opts.override_crs.is_none() && is_wgs84(&crs);
    let mut zones = Vec::with_capacity(features.len());
    for (i, f) in features.iter().enumerate() {
        let n = i + 1;
        let props = f.properties.clone().unwrap_or_default();
        let id = feature_id(f, &props).unwrap_or_else(|| format!("Z{n}"));
        let name = text_prop(&props, &["name", "zone", "title"]).unwrap_or_else(|| id.clone());
        let at = |what: &str| format!("zone feature {n} ('{}'): {what}", short(&name));
        let geom = f
            .geometry
            .as_ref()
            .ok_or_else(|| verr(path, at("has no geometry; give a Polygon")))?;
        let polys: Vec<&Vec<Vec<Vec<f64>>>> = match &geom.value {
            Geo::Polygon(p) => vec![p],
            Geo::MultiPolygon(mp) => mp.iter().collect(),
            other => {
                return Err(verr(
                    path,
                    at(&format!(
                        "is a {}, not a Polygon or MultiPolygon",
                        geo_type(other)
                    )),
                ))
            }
        };
        let mut polygons = Vec::new();
        for p in polys {
            let mut rings = Vec::new();
            for ring in p {
                if ring.len() < 4 {
                    return Err(verr(path, at("has a ring of fewer than 4 positions; a closed polygon ring needs at least 4")));
                }
                rings.push(reproject_ring(path, ring, &proj, check_wgs, &at)?);
            }
            if !rings.is_empty() {
                polygons.push(rings);
            }
        }
        let zone = Zone {
            id,
            name: name.clone(),
            polygons,
        };
        if let Err(e) = crate::validity::check_zone(&zone) {
            return Err(verr(path, at(&format!("is not a valid polygon ({e}); repair it, e.g. QGIS Vector ▸ Geometry Tools ▸ Fix Geometries"))));
        }
        if geo::Area::unsigned_area(&zone.to_geo()) == 0.0 {
            notes.warnings.push(format!(
                "{}: {}",
                path.display(),
                at("has zero area and is left out")
            ));
            continue;
        }
        zones.push(zone);
    }
    Ok((zones, notes))
}

fn short(s: &str) -> String {
    crate::text::short(s, 80)
}

fn read_text(path: &Path) -> Result<String> {
    if !path.exists() {
        return Err(Error::Missing {
            path: path.to_path_buf(),
        });
    }
    std::fs::read_to_string(path).map_err(|e| verr(path, format!("cannot read as UTF-8 text: {e}")))
}

fn parse_geojson(
    text: &str,
    path: &Path,
    opts: ReadOptions,
) -> Result<(Vec<geojson::Feature>, SpatialRef, ReadNotes)> {
    let gj: GeoJson = text.parse().map_err(|e| {
        verr(
            path,
            format!("not valid GeoJSON ({e}); the file may be truncated, or not GeoJSON at all"),
        )
    })?;
    let (features, foreign) = match gj {
        GeoJson::FeatureCollection(fc) => (fc.features, fc.foreign_members),
        GeoJson::Feature(f) => (vec![f], None),
        GeoJson::Geometry(_) => return Err(verr(
            path,
            "is a bare Geometry; give a FeatureCollection (or a Feature) so items have properties",
        )),
    };
    let legacy = foreign
        .as_ref()
        .and_then(|m| m.get("crs"))
        .and_then(|c| c.get("properties"))
        .and_then(|p| p.get("name"))
        .and_then(Value::as_str);
    let (crs, label) = match (opts.override_crs, legacy) {
        (Some(o), _) => (
            spatial_ref(o, "--vector-crs")?,
            format!("{o} (--vector-crs)"),
        ),
        (None, Some(name)) => (
            spatial_ref(name, &format!("{}: legacy 'crs' member", path.display()))?,
            format!("{name} (the file's legacy 'crs' member)"),
        ),
        (None, None) => (
            wgs84()?,
            "WGS84 longitude/latitude (RFC 7946 default)".to_string(),
        ),
    };
    Ok((
        features,
        crs,
        ReadNotes {
            crs: label,
            warnings: vec![],
        },
    ))
}

/// Whether a CRS is geographic WGS84-like (degrees), for the sanity check on coordinates.
fn is_wgs84(crs: &SpatialRef) -> bool {
    crs.is_geographic()
}

fn feature_id(f: &geojson::Feature, props: &Map<String, Value>) -> Option<String> {
    text_prop(props, &["id"]).or_else(|| {
        f.id.as_ref().map(|id| match id {
            geojson::feature::Id::String(s) => s.clone(),
            geojson::feature::Id::Number(n) => n.to_string(),
        })
    })
}

/// The first of `keys` present, as text (numbers become text).
pub(crate) fn text_prop(props: &Map<String, Value>, keys: &[&str]) -> Option<String> {
    keys.iter().find_map(|k| match props.get(*k) {
        Some(Value::String(s)) if !s.trim().is_empty() => Some(s.trim().to_string()),
        Some(Value::Number(n)) => Some(n.to_string()),
        _ => None,
    })
}

/// The first of `keys` present, as a number; `Err(text)` when present but not a finite number.
fn number_prop(
    props: &Map<String, Value>,
    keys: &[&str],
) -> Option<std::result::Result<f64, String>> {
    keys.iter().find_map(|k| match props.get(*k) {
        None | Some(Value::Null) => None,
        Some(Value::Number(n)) => Some(
            n.as_f64()
                .filter(|v| v.is_finite())
                .ok_or_else(|| n.to_string()),
        ),
        Some(Value::String(s)) => Some(
            s.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| s.clone()),
        ),
        Some(other) => Some(Err(other.to_string())),
    })
}

fn geo_type(v: &Geo) -> &'static str {
    match v {
        Geo::Point(_) => "Point",
        Geo::MultiPoint(_) => "MultiPoint",
        Geo::LineString(_) => "LineString",
        Geo::MultiLineString(_) => "MultiLineString",
        Geo::Polygon(_) => "Polygon",
        Geo::MultiPolygon(_) => "MultiPolygon",
        Geo::GeometryCollection(_) => "GeometryCollection",
    }
}

fn reproject_ring(
    path: &Path,
    ring: &[Vec<f64>],
    proj: &Reprojector,
    check_wgs: bool,
    at: &dyn Fn(&str) -> String,
) -> Result<Vec<(f64, f64)>> {
    let mut pts = Vec::with_capacity(ring.len());
    for p in ring {
        if p.len() < 2 || !p[0].is_finite() || !p[1].is_finite() {
            return Err(verr(
                path,
                at("has a position that is not two finite numbers"),
            ));
        }
        if check_wgs && (p[0].abs() > 180.0 || p[1].abs() > 90.0) {
            return Err(verr(path, at(&format!(
                "coordinate ({}, {}) is not longitude/latitude; the file has no 'crs' member, so RFC 7946 WGS84 was assumed: give its CRS with --vector-crs (e.g. EPSG:32636)",
                p[0], p[1]
            ))));
        }
        pts.push((p[0], p[1]));
    }
    proj.points(&pts)
        .map_err(|e| verr(path, at(&format!("cannot be reprojected: {e}"))))
}

fn footprint(
    path: &Path,
    g: &Geometry,
    proj: &Reprojector,
    check_wgs: bool,
    at: &dyn Fn(&str) -> String,
) -> Result<Footprint> {
    let rings: Vec<&Vec<Vec<f64>>> = match &g.value {
        Geo::Point(p) => {
            let (x, y) = reproject_ring(path, std::slice::from_ref(p), proj, check_wgs, at)?[0];
            return Ok(Footprint::Point { x, y });
        }
        Geo::Polygon(p) => p.iter().take(1).collect(),
        Geo::MultiPolygon(mp) => mp.iter().filter_map(|p| p.first()).collect(),
        other => {
            return Err(verr(
                path,
                at(&format!(
                    "is a {}; give a Point or a Polygon box",
                    geo_type(other)
                )),
            ))
        }
    };
    let mut b = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for r in rings {
        for (x, y) in reproject_ring(path, r, proj, check_wgs, at)? {
            b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
        }
    }
    if !b.0.is_finite() {
        return Err(verr(path, at("has an empty polygon")));
    }
    Ok(Footprint::Box {
        xmin: b.0,
        ymin: b.1,
        xmax: b.2,
        ymax: b.3,
    })
}
