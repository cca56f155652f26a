//! Vector output and coordinate reprojection (GDAL/PROJ).

pub mod detector_output;
pub mod features;
pub mod geojson_typed;
pub mod import_file;
pub mod items_csv;
pub mod ogr;
pub mod read_options;

use std::path::Path;

use gdal::spatial_ref::{AxisMappingStrategy, CoordTransform, SpatialRef};
use rayon::prelude::*;
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::io::atomic::{stage, PendingFile};

/// Reads a CRS definition (WKT, `EPSG:n`, PROJ string) with x/y = east/north (lon/lat) order.
///
/// # Errors
/// [`Error::Crs`] naming `what`.
pub fn spatial_ref(definition: &str, what: &str) -> Result<SpatialRef> {
    let mut srs = SpatialRef::from_definition(definition).map_err(|e| Error::Crs {
        what: what.to_string(),
        message: format!("cannot read CRS '{}': {e}", short(definition)),
    })?;
    srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
    Ok(srs)
}

fn short(s: &str) -> String {
    crate::text::short(s, 60)
}

/// WGS84 longitude/latitude (RFC 7946).
///
/// # Errors
/// [`Error::Crs`] if PROJ's database is missing.
pub fn wgs84() -> Result<SpatialRef> {
    spatial_ref("EPSG:4326", "WGS84")
}

/// Transforms coordinates between two CRSs.
pub struct Reprojector {
    ct: Option<CoordTransform>,
    /// Whether every input point's x and y trade places first.
    swap: bool,
}

impl Reprojector {
    /// A transform from `from` to `to`; the identity when they are the same CRS.
    ///
    /// # Errors
    /// [`Error::Crs`].
    pub fn new(from: &SpatialRef, to: &SpatialRef) -> Result<Self> {
        if from == to {
            return Ok(Reprojector {
                ct: None,
                swap: false,
            });
        }
        let ct = CoordTransform::new(from, to).map_err(|e| Error::Crs {
            what: "reprojection".into(),
            message: e.to_string(),
        })?;
        Ok(Reprojector {
            ct: Some(ct),
            swap: false,
        })
    }

    /// The same transform, taking each input point as `(y, x)` when `swap`: for
    /// trying whether a file's coordinates were given latitude first.
    pub fn swapping_axes(mut self, swap: bool) -> Self {
        self.swap = swap;
        self
    }

    /// Transforms points in place.
    ///
    /// # Errors
    /// [`Error::Crs`] when a point cannot be transformed.
    pub fn transform(&self, xs: &mut [f64], ys: &mut [f64]) -> Result<()> {
        if self.swap {
            xs.swap_with_slice(ys);
        }
        match &self.ct {
            None => Ok(()),
            Some(ct) => ct
                .transform_coords(xs, ys, &mut [])
                .map_err(|e| Error::Crs {
                    what: "reprojection".into(),
                    message: e.to_string(),
                }),
        }
    }

    /// Transforms a list of points.
    ///
    /// # Errors
    /// As [`Reprojector::transform`].
    pub fn points(&self, pts: &[(f64, f64)]) -> Result<Vec<(f64, f64)>> {
        let mut xs: Vec<f64> = pts.iter().map(|p| p.0).collect();
        let mut ys: Vec<f64> = pts.iter().map(|p| p.1).collect();
        self.transform(&mut xs, &mut ys)?;
        Ok(xs.into_iter().zip(ys).collect())
    }
}

/// A GeoJSON feature: geometry and properties, moved in (`json!` would copy the
/// properties value by value, a fifth of a large report's time).
pub fn feature(geometry: Value, properties: Map<String, Value>) -> Value {
    let mut f = Map::new();
    f.insert("type".into(), Value::String("Feature".into()));
    f.insert("properties".into(), Value::Object(properties));
    f.insert("geometry".into(), geometry);
    Value::Object(f)
}

/// A GeoJSON geometry as written: its type and coordinates.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Geometry<'a, C> {
    /// `Point`, `Polygon`, `MultiPolygon`.
    #[serde(rename = "type")]
    pub kind: &'a str,
    /// The coordinates, nested as the type asks.
    pub coordinates: C,
}

impl<C: serde::Serialize> Geometry<'_, C> {
    /// The geometry as a JSON value (null for coordinates JSON cannot hold).
    pub fn to_value(&self) -> Value {
        serde_json::to_value(self).unwrap_or(Value::Null)
    }
}

/// A GeoJSON feature whose properties are `properties`' fields, in their order: for
/// the serde structs that give every writer of a product the same fields.
///
/// # Errors
/// [`Error::Json`] when `properties` does not serialize to an object.
pub fn feature_of<T: serde::Serialize>(geometry: Value, properties: &T) -> Result<Value> {
    match serde_json::to_value(properties)? {
        Value::Object(m) => Ok(feature(geometry, m)),
        other => Err(Error::Refused(format!(
            "feature properties must be an object, not {other}"
        ))),
    }
}

/// A GeoJSON Point.
pub fn point(p: (f64, f64)) -> Value {
    Geometry {
        kind: "Point",
        coordinates: [p.0, p.1],
    }
    .to_value()
}

/// A GeoJSON Polygon from exterior ring(s).
pub fn polygon(rings: &[Vec<(f64, f64)>]) -> Value {
    let rings: Vec<Vec<[f64; 2]>> = rings
        .iter()
        .map(|r| r.iter().map(|p| [p.0, p.1]).collect())
        .collect();
    Geometry {
        kind: "Polygon",
        coordinates: rings,
    }
    .to_value()
}

/// A FeatureCollection's legacy `crs` member, naming its CRS.
#[derive(serde::Serialize)]
struct NamedCrs<'a> {
    #[serde(rename = "type")]
    kind: &'a str,
    properties: CrsName<'a>,
}

/// The `properties` of a [`NamedCrs`].
#[derive(serde::Serialize)]
struct CrsName<'a> {
    name: &'a str,
}

/// Writes a FeatureCollection atomically, one feature per line. `crs_name`, when given,
/// adds the legacy `crs` member (for files kept in a projected CRS).
///
/// # Errors
/// [`Error::Write`].
pub fn write_feature_collection(
    path: &Path,
    features: &[Value],
    crs_name: Option<&str>,
) -> Result<()> {
    stage_feature_collection(path, features, crs_name)?.commit()
}

/// As [`write_feature_collection`], left at a temporary path to be committed.
///
/// # Errors
/// [`Error::Write`].
pub fn stage_feature_collection(
    path: &Path,
    features: &[Value],
    crs_name: Option<&str>,
) -> Result<PendingFile> {
    let mut out = String::from("{\"type\":\"FeatureCollection\",\n");
    if let Some(name) = crs_name {
        let crs = NamedCrs {
            kind: "name",
            properties: CrsName { name },
        };
        let crs = serde_json::to_string(&crs).map_err(|e| Error::Write {
            path: path.to_path_buf(),
            message: format!("its crs member: {e}"),
        })?;
        out.push_str(&format!("\"crs\":{crs},\n"));
    }
    out.push_str("\"features\":[\n");
    // Chunks of features written on every core, joined in their order.
    let chunks: Vec<String> = features
        .par_chunks(1024)
        .map(|chunk| {
            chunk
                .iter()
                .map(Value::to_string)
                .collect::<Vec<_>>()
                .join(",\n")
        })
        .collect();
    out.push_str(&chunks.join(",\n"));
    if !features.is_empty() {
        out.push('\n');
    }
    out.push_str("]}\n");
    stage(path, out.as_bytes())
}
