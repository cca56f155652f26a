//! Reading detections, ground truth and zones from GeoJSON, CSV or any OGR source
//! (GeoPackage, Shapefile, KML, FlatGeobuf, …), reprojected to the detectability
//! raster's CRS.
//!
//! CRS rule: the source's own CRS (a GeoJSON legacy `crs` member, an OGR layer's CRS);
//! for a source without one, the CRS given for it (its per-input flag, else
//! `--vector-crs`), else for GeoJSON and CSV RFC 7946 WGS84 longitude/latitude.
//! Coordinates that cannot be WGS84 (|x| > 180 or |y| > 90) under that default are
//! refused with the fix; a per-input flag that contradicts a source's own CRS is refused.

use std::path::{Path, PathBuf};

use gdal::spatial_ref::SpatialRef;
use geojson::{GeoJson, Geometry, Value as Geo};
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::geometry::items::{Footprint, Item, Zone, OUTSIDE_ZONE_ID, WHOLE_SITE_ID};
use crate::io::vector::ogr::{read_source, Source};
use crate::io::vector::read_options::{choose_crs, crs_example, verr, OwnCrs};
pub use crate::io::vector::read_options::{AssumedCrs, ReadNotes, ReadOptions};
use crate::io::vector::{spatial_ref, Reprojector};

fn is_csv(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
}

fn is_geojson(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("geojson") || e.eq_ignore_ascii_case("json"))
}

/// A source's features and its own CRS, if it declares one: GeoJSON through
/// clearsight's own parser (the legacy `crs` member), anything else (or `FILE:LAYER`)
/// through OGR.
fn source_features(arg: &Path) -> Result<(PathBuf, Vec<geojson::Feature>, OwnCrs)> {
    let src = Source::parse(arg);
    if src.layer.is_none() && is_geojson(&src.path) {
        let (features, own) = parse_geojson(&read_text(&src.path)?, &src.path)?;
        return Ok((src.path, features, own));
    }
    let (features, crs) = read_source(&src)?;
    let label = |s: &SpatialRef| {
        let name = s.name().unwrap_or_else(|| "unnamed CRS".into());
        format!("{name} (the source's own CRS)")
    };
    let own = crs.map(|s| {
        let l = label(&s);
        (s, l)
    });
    Ok((src.path, features, own))
}

/// Reads detections or truth items (Points or Polygon boxes) from GeoJSON, CSV or any
/// OGR source (`FILE:LAYER` names a layer), in their canonical order
/// ([`crate::geometry::items::sort_canonical`]): nothing downstream depends on the order of the
/// file's features.
///
/// # Errors
/// [`Error::Vector`] naming the file, the feature and the field; [`Error::Crs`].
pub fn read_items(path: &Path, opts: ReadOptions) -> Result<(Vec<Item>, ReadNotes)> {
    let (mut items, notes) = if is_csv(path) {
        crate::io::vector::items_csv::read_items_csv(path, opts)?
    } else {
        let (file, features, own) = source_features(path)?;
        let rfc7946 = is_geojson(&file);
        items_from_features(&features, own, &file, opts, rfc7946)?
    };
    crate::geometry::items::sort_canonical(&mut items);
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
    let (features, own) = parse_geojson(text, path)?;
    items_from_features(&features, own, path, opts, true)
}

/// Builds items from features known to be in CRS `crs` (`note` says where it came from),
/// e.g. boxes imported from a detector's pixel outputs; `path` names the source in
/// errors. Items come back in their canonical order. Items without a score are not
/// warned about here: the import names them in its own words
/// ([`crate::import::ImportStats::score_warning`]).
///
/// # Errors
/// As [`read_items`].
pub fn items_in_crs(
    features: &[geojson::Feature],
    crs: SpatialRef,
    note: String,
    path: &Path,
    opts: ReadOptions,
) -> Result<(Vec<Item>, ReadNotes)> {
    let (mut items, mut notes) =
        items_from_features(features, Some((crs, note)), path, opts, false)?;
    notes.warnings.retain(|w| !w.contains(NO_SCORE));
    crate::geometry::items::sort_canonical(&mut items);
    Ok((items, notes))
}

/// How the warning about items without a score names them.
const NO_SCORE: &str = "have no 'score' or 'confidence' property";

/// Builds items from features in a source whose own CRS is `own`.
fn items_from_features(
    features: &[geojson::Feature],
    own: OwnCrs,
    path: &Path,
    opts: ReadOptions,
    rfc7946: bool,
) -> Result<(Vec<Item>, ReadNotes)> {
    let (crs, label, check_wgs) = choose_crs(path, own, opts, rfc7946)?;
    let wgs = check_wgs.then(|| crs_example(opts.target));
    let mut notes = ReadNotes {
        crs: label,
        warnings: vec![],
    };
    let proj = opts.reprojector(&crs)?;
    let mut items = Vec::with_capacity(features.len());
    let mut no_score = 0;
    let no_props = Map::new();
    for (i, f) in features.iter().enumerate() {
        let n = i + 1;
        let props = f.properties.as_ref().unwrap_or(&no_props);
        let id = feature_id(f, props).unwrap_or_else(|| n.to_string());
        let at = |what: &str| format!("feature {n} (id {}): {what}", short(&id));
        let geom = f
            .geometry
            .as_ref()
            .ok_or_else(|| verr(path, at("has no geometry; give a Point or a Polygon box")))?;
        let footprint = footprint(path, geom, &proj, wgs.as_deref(), &at)?;
        let class = text_prop(props, &["class", "label", "class_name", "name"]);
        let score = match number_prop(props, &["score", "confidence", "conf"]) {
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
            "{}: {no_score} of {} features {NO_SCORE}; they are kept whatever --min-score says",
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
    let (file, features, own) = source_features(path)?;
    let rfc7946 = is_geojson(&file);
    let (mut zones, notes) = zones_from_features(&features, own, &file, opts, rfc7946)?;
    zones.sort_by(|a, b| a.id.cmp(&b.id));
    if let Some(w) = zones.windows(2).find(|w| w[0].id == w[1].id) {
        return Err(verr(
            &file,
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
    let (features, own) = parse_geojson(text, path)?;
    zones_from_features(&features, own, path, opts, true)
}

/// Builds zones from features in a source whose own CRS is `own`.
fn zones_from_features(
    features: &[geojson::Feature],
    own: OwnCrs,
    path: &Path,
    opts: ReadOptions,
    rfc7946: bool,
) -> Result<(Vec<Zone>, ReadNotes)> {
    let (crs, label, check_wgs) = choose_crs(path, own, opts, rfc7946)?;
    let wgs = check_wgs.then(|| crs_example(opts.target));
    let mut notes = ReadNotes {
        crs: label,
        warnings: vec![],
    };
    let proj = opts.reprojector(&crs)?;
    let mut zones = Vec::with_capacity(features.len());
    let no_props = Map::new();
    for (i, f) in features.iter().enumerate() {
        let n = i + 1;
        let props = f.properties.as_ref().unwrap_or(&no_props);
        let id = feature_id(f, props).unwrap_or_else(|| format!("Z{n}"));
        let name = text_prop(props, &["name", "zone", "title"]).unwrap_or_else(|| id.clone());
        let at = |what: &str| format!("zone feature {n} ('{}'): {what}", short(&name));
        if [OUTSIDE_ZONE_ID, WHOLE_SITE_ID].contains(&id.as_str()) {
            return Err(verr(
                path,
                at(&format!("has the id '{id}', which the outputs give to {}; give it another 'id' property", if id == OUTSIDE_ZONE_ID { "the ground outside every zone" } else { "the whole site" })),
            ));
        }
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
                rings.push(reproject_ring(path, ring, &proj, wgs.as_deref(), &at)?);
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
        if let Err(e) = crate::geometry::validity::check_zone(&zone) {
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

/// How to swap the x and y of the vector file `path`, for messages: QGIS's tool, or
/// GDAL's `ogr2ogr` with SpatiaLite's `SwapCoordinates`, naming the file and its layer.
pub fn swap_fix(path: &Path) -> String {
    let layer = path
        .file_stem()
        .map_or_else(|| "layer".into(), |s| s.to_string_lossy().into_owned());
    let fixed = path.with_file_name(format!("{layer}_xy.geojson"));
    format!(
        "QGIS: Processing ▸ Toolbox ▸ Swap X and Y coordinates; or `ogr2ogr -dialect SQLite -sql \"SELECT SwapCoordinates(geometry) AS geometry, * FROM \\\"{layer}\\\"\" {} {}`",
        fixed.display(),
        path.display()
    )
}

/// A text input (UTF-8), or [`Error::Missing`] / [`Error::Vector`] naming the file.
pub(crate) fn read_text(path: &Path) -> Result<String> {
    if !path.exists() {
        return Err(Error::Missing {
            path: path.to_path_buf(),
        });
    }
    std::fs::read_to_string(path).map_err(|e| verr(path, format!("cannot read as UTF-8 text: {e}")))
}

/// The features of GeoJSON text and the CRS its legacy `crs` member names, if any.
fn parse_geojson(text: &str, path: &Path) -> Result<(Vec<geojson::Feature>, OwnCrs)> {
    // The usual shape straight into features; anything else through `geojson`.
    let (features, crs) = match crate::io::vector::geojson_typed::parse(text) {
        Some(parsed) => parsed,
        None => parse_with_geojson(text, path)?,
    };
    let legacy = crs
        .as_ref()
        .and_then(|c| c.get("properties"))
        .and_then(|p| p.get("name"))
        .and_then(Value::as_str);
    let own = match legacy {
        Some(name) => Some((
            spatial_ref(name, &format!("{}: legacy 'crs' member", path.display()))?,
            format!("{name} (the file's legacy 'crs' member)"),
        )),
        None => None,
    };
    Ok((features, own))
}

/// The features of `text` and its `crs` member, through `geojson`.
fn parse_with_geojson(text: &str, path: &Path) -> Result<(Vec<geojson::Feature>, Option<Value>)> {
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
    Ok((features, foreign.and_then(|mut m| m.remove("crs"))))
}

fn feature_id(f: &geojson::Feature, props: &Map<String, Value>) -> Option<String> {
    text_prop(props, &["id"]).or_else(|| {
        f.id.as_ref().map(|id| match id {
            geojson::feature::Id::String(s) => s.clone(),
            geojson::feature::Id::Number(n) => n.to_string(),
        })
    })
}

/// A property by name: exactly, else ignoring case (KML writes `Name`, some Shapefiles
/// `NAME`).
fn prop<'a>(props: &'a Map<String, Value>, key: &str) -> Option<&'a Value> {
    props.get(key).or_else(|| {
        props
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v)
    })
}

/// The first of `keys` present, as text (numbers become text).
pub(crate) fn text_prop(props: &Map<String, Value>, keys: &[&str]) -> Option<String> {
    keys.iter().find_map(|k| match prop(props, k) {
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
    keys.iter().find_map(|k| match prop(props, k) {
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
    wgs: Option<&str>,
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
        if let Some(example) = wgs.filter(|_| p[0].abs() > 180.0 || p[1].abs() > 90.0) {
            let swapped = p[1].abs() <= 180.0 && p[0].abs() <= 90.0;
            return Err(verr(path, at(&format!(
                "coordinate ({}, {}) is not longitude/latitude; the file has no 'crs' member, so RFC 7946 WGS84 was assumed: {}",
                p[0], p[1],
                if swapped {
                    format!("it reads as latitude, longitude, which GeoJSON gives the other way round: swap them ({})", swap_fix(path))
                } else {
                    format!("give its CRS with --vector-crs ({example})")
                }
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
    wgs: Option<&str>,
    at: &dyn Fn(&str) -> String,
) -> Result<Footprint> {
    let rings: Vec<&Vec<Vec<f64>>> = match &g.value {
        Geo::Point(p) => {
            let (x, y) = reproject_ring(path, std::slice::from_ref(p), proj, wgs, at)?[0];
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
        for (x, y) in reproject_ring(path, r, proj, wgs, at)? {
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
