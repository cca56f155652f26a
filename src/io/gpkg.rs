//! The report as one GeoPackage (`report.gpkg`): the detectability raster as a gridded
//! coverage (Float32 tiles) and the zones, detections and truth as vector layers, all
//! in the raster's CRS, so that QGIS, QField or ArcGIS open a site from one file.
//!
//! Vector layers are built from the same GeoJSON features the report writes; each
//! property becomes a field typed by what its values are across the layer (integers,
//! reals, text; a nested value as its JSON text).

use std::path::Path;

use gdal::cpl::CslStringList;
use gdal::raster::Buffer;
use gdal::spatial_ref::SpatialRef;
use gdal::vector::{
    FieldValue, Geometry, LayerAccess, LayerOptions, OGRFieldType, OGRwkbGeometryType,
};
use gdal::{Dataset, DatasetOptions, DriverManager, GdalOpenFlags};
use ndarray::ArrayView2;
use serde_json::Value;

use crate::error::{Error, Result};
use crate::geometry::grid::Grid;
use crate::io::atomic::PendingFile;
use crate::io::raster::NODATA;

/// A vector layer to write: GeoJSON features in the GeoPackage's CRS.
pub struct VectorLayer<'a> {
    /// Table name.
    pub name: &'a str,
    /// The features.
    pub features: &'a [Value],
    /// Each feature's geometry in the GeoPackage's CRS, when the features' own are in
    /// another (the report's WGS84 GeoJSON): as many as `features`, in their order.
    pub geometries: Option<&'a [Value]>,
}

/// The raster layer: one band at the grid's placement, NaN as nodata.
pub struct CoverageLayer<'a> {
    /// Table name.
    pub name: &'a str,
    /// Values, rows × columns.
    pub values: ArrayView2<'a, f32>,
    /// Placement and CRS.
    pub grid: &'a Grid,
}

/// The field type a property's values need.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Null,
    Integer,
    Real,
    Text,
}

fn kind_of(v: &Value) -> Kind {
    match v {
        Value::Null => Kind::Null,
        Value::Bool(_) => Kind::Integer,
        Value::Number(n) if n.is_i64() || n.is_u64() => Kind::Integer,
        Value::Number(_) => Kind::Real,
        _ => Kind::Text,
    }
}

/// Each property's name and field kind, in first-seen order.
fn schema(features: &[Value]) -> Vec<(String, Kind)> {
    let mut out: Vec<(String, Kind)> = Vec::new();
    for f in features {
        let Some(props) = f["properties"].as_object() else {
            continue;
        };
        for (k, v) in props {
            let kind = kind_of(v);
            match out.iter_mut().find(|(n, _)| n == k) {
                Some((_, have)) => *have = (*have).max(kind),
                None => out.push((k.clone(), kind)),
            }
        }
    }
    out
}

fn field_value(v: &Value, kind: Kind) -> Option<FieldValue> {
    match (v, kind) {
        (Value::Null, _) => None,
        (Value::Bool(b), Kind::Integer) => Some(FieldValue::Integer64Value(i64::from(*b))),
        (Value::Number(n), Kind::Integer) => n.as_i64().map(FieldValue::Integer64Value),
        (Value::Number(n), Kind::Real) => n.as_f64().map(FieldValue::RealValue),
        (Value::Bool(b), Kind::Real) => Some(FieldValue::RealValue(f64::from(u8::from(*b)))),
        (Value::String(s), _) => Some(FieldValue::StringValue(c_text(s))),
        (other, _) => Some(FieldValue::StringValue(c_text(&other.to_string()))),
    }
}

/// Text as GDAL's C strings can hold it: a NUL (which GDAL would read as the end) becomes
/// U+FFFD, as the HTML report shows it.
fn c_text(s: &str) -> String {
    s.replace('\0', "\u{FFFD}")
}

fn geometry_type(features: &[Value], geometries: Option<&[Value]>) -> OGRwkbGeometryType::Type {
    let mut types = match geometries {
        Some(g) => g.iter().filter_map(|g| g["type"].as_str()).collect(),
        None => features
            .iter()
            .filter_map(|f| f["geometry"]["type"].as_str())
            .collect::<Vec<_>>(),
    };
    types.sort_unstable();
    types.dedup();
    match types.as_slice() {
        ["Point"] => OGRwkbGeometryType::wkbPoint,
        ["Polygon"] => OGRwkbGeometryType::wkbPolygon,
        ["MultiPolygon"] => OGRwkbGeometryType::wkbMultiPolygon,
        _ => OGRwkbGeometryType::wkbUnknown,
    }
}

/// Writes the GeoPackage at a temporary path, to be committed with the other outputs.
/// `timestamp` (RFC 3339) is recorded as every table's last change, so that a rerun
/// with the same time (`SOURCE_DATE_EPOCH`) writes the same bytes.
///
/// # Errors
/// [`Error::Write`] naming the layer GDAL refused.
pub fn stage_geopackage(
    target: &Path,
    srs: &SpatialRef,
    coverage: Option<CoverageLayer>,
    layers: &[VectorLayer],
    timestamp: &str,
) -> Result<PendingFile> {
    let pending = PendingFile::new_with_extension(target)?;
    let _ = gdal::config::set_config_option("OGR_CURRENT_DATE", timestamp);
    let werr = |what: &str, e: gdal::errors::GdalError| Error::Write {
        path: target.to_path_buf(),
        message: format!("{what}: {e}"),
    };
    let driver = DriverManager::get_driver_by_name("GPKG").map_err(|e| werr("GPKG driver", e))?;
    let mut ds = match coverage {
        Some(c) => {
            let mem =
                DriverManager::get_driver_by_name("MEM").map_err(|e| werr("MEM driver", e))?;
            let (h, w) = c.values.dim();
            let mut m = mem
                .create_with_band_type::<f32, _>("", w, h, 1)
                .map_err(|e| werr(c.name, e))?;
            m.set_geo_transform(&c.grid.geotransform)
                .map_err(|e| werr(c.name, e))?;
            m.set_spatial_ref(srs).map_err(|e| werr(c.name, e))?;
            {
                let mut band = m.rasterband(1).map_err(|e| werr(c.name, e))?;
                band.set_no_data_value(Some(NODATA))
                    .map_err(|e| werr(c.name, e))?;
                let data: Vec<f32> = c
                    .values
                    .iter()
                    .map(|&v| if v.is_nan() { NODATA as f32 } else { v })
                    .collect();
                let mut buf = Buffer::new((w, h), data);
                band.write((0, 0), (w, h), &mut buf)
                    .map_err(|e| werr(c.name, e))?;
            }
            let mut opts = CslStringList::new();
            opts.set_name_value("RASTER_TABLE", c.name)
                .map_err(|e| werr(c.name, e))?;
            opts.set_name_value("TILE_FORMAT", "TIFF")
                .map_err(|e| werr(c.name, e))?;
            m.create_copy(&driver, pending.path(), &opts)
                .map_err(|e| werr(c.name, e))?
                .close()
                .map_err(|e| werr(c.name, e))?;
            Dataset::open_ex(
                pending.path(),
                DatasetOptions {
                    open_flags: GdalOpenFlags::GDAL_OF_UPDATE | GdalOpenFlags::GDAL_OF_VECTOR,
                    ..Default::default()
                },
            )
            .map_err(|e| werr("reopening for the vector layers", e))?
        }
        None => driver
            .create_vector_only(pending.path())
            .map_err(|e| werr("creating", e))?,
    };
    for l in layers {
        if let Some(g) = l.geometries.filter(|g| g.len() != l.features.len()) {
            return Err(Error::Write {
                path: target.to_path_buf(),
                message: format!(
                    "layer {}: {} geometries for {} features",
                    l.name,
                    g.len(),
                    l.features.len()
                ),
            });
        }
        write_layer(&mut ds, srs, l).map_err(|e| werr(l.name, e))?;
    }
    ds.close().map_err(|e| werr("closing", e))?;
    Ok(pending)
}

fn write_layer(ds: &mut Dataset, srs: &SpatialRef, l: &VectorLayer) -> gdal::errors::Result<()> {
    let fields = schema(l.features);
    let mut txn = ds.start_transaction()?;
    let layer = txn.create_layer(LayerOptions {
        name: l.name,
        srs: Some(srs),
        ty: geometry_type(l.features, l.geometries),
        options: None,
    })?;
    let names: Vec<String> = fields.iter().map(|(n, _)| c_text(n)).collect();
    let defs: Vec<(&str, OGRFieldType::Type)> = fields
        .iter()
        .zip(&names)
        .map(|((_, k), n)| {
            let t = match k {
                Kind::Integer => OGRFieldType::OFTInteger64,
                Kind::Text => OGRFieldType::OFTString,
                // Never given here: most report properties are figures, and a
                // programme merges layers across sites, so a Real column lines up.
                Kind::Null | Kind::Real => OGRFieldType::OFTReal,
            };
            (n.as_str(), t)
        })
        .collect();
    layer.create_defn_fields(&defs)?;
    for (i, f) in l.features.iter().enumerate() {
        let mut feat = gdal::vector::Feature::new(layer.defn())?;
        let g = match l.geometries {
            Some(g) => &g[i],
            None => &f["geometry"],
        };
        if !g.is_null() {
            feat.set_geometry(match wkb(g) {
                Some(bytes) => Geometry::from_wkb(&bytes)?,
                None => Geometry::from_geojson(&g.to_string())?,
            })?;
        }
        if let Some(props) = f["properties"].as_object() {
            for (i, (name, kind)) in fields.iter().enumerate() {
                match props.get(name).and_then(|v| field_value(v, *kind)) {
                    Some(v) => feat.set_field(i, &v)?,
                    None => feat.set_field_null(i)?,
                }
            }
        }
        feat.create(&layer)?;
    }
    txn.commit()
}

/// A GeoJSON Point, Polygon or MultiPolygon as little-endian WKB (ISO 19125: a byte
/// order, the type, then counts and x y pairs), which GDAL reads without parsing text;
/// `None` for any other geometry or a malformed one (then GDAL's GeoJSON reader has it).
fn wkb(geometry: &Value) -> Option<Vec<u8>> {
    let coords = &geometry["coordinates"];
    let mut out = Vec::new();
    match geometry["type"].as_str()? {
        "Point" => wkb_point(&mut out, coords)?,
        "Polygon" => wkb_polygon(&mut out, coords)?,
        "MultiPolygon" => {
            let polys = coords.as_array()?;
            wkb_header(&mut out, 6, polys.len())?;
            for p in polys {
                wkb_polygon(&mut out, p)?;
            }
        }
        _ => return None,
    }
    Some(out)
}

/// Byte order (1: little-endian), geometry type, and a count.
fn wkb_header(out: &mut Vec<u8>, ty: u32, n: usize) -> Option<()> {
    out.push(1);
    out.extend_from_slice(&ty.to_le_bytes());
    out.extend_from_slice(&u32::try_from(n).ok()?.to_le_bytes());
    Some(())
}

/// A position's x and y as two little-endian doubles (a 2-D position only).
fn wkb_xy(out: &mut Vec<u8>, p: &Value) -> Option<()> {
    let p = p.as_array()?;
    if p.len() != 2 {
        return None;
    }
    for c in p {
        out.extend_from_slice(&c.as_f64()?.to_le_bytes());
    }
    Some(())
}

/// A Point: byte order, type 1, x y.
fn wkb_point(out: &mut Vec<u8>, coords: &Value) -> Option<()> {
    out.push(1);
    out.extend_from_slice(&1u32.to_le_bytes());
    wkb_xy(out, coords)
}

/// A Polygon: byte order, type 3, the ring count, then each ring's point count and
/// points.
fn wkb_polygon(out: &mut Vec<u8>, coords: &Value) -> Option<()> {
    let rings = coords.as_array()?;
    wkb_header(out, 3, rings.len())?;
    for ring in rings {
        let ring = ring.as_array()?;
        out.extend_from_slice(&u32::try_from(ring.len()).ok()?.to_le_bytes());
        for p in ring {
            wkb_xy(out, p)?;
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn field_kinds_widen_across_features() {
        let f = vec![
            json!({"properties": {"a": 1, "b": null, "c": "x", "d": {"k": 1}}}),
            json!({"properties": {"a": 1.5, "b": 2, "c": 3}}),
        ];
        let s = schema(&f);
        assert_eq!(
            s,
            vec![
                ("a".into(), Kind::Real),
                ("b".into(), Kind::Integer),
                ("c".into(), Kind::Text),
                ("d".into(), Kind::Text)
            ]
        );
        assert_eq!(
            field_value(&json!({"k": 1}), Kind::Text),
            Some(FieldValue::StringValue("{\"k\":1}".into()))
        );
        assert_eq!(field_value(&json!(null), Kind::Real), None);
        assert_eq!(
            field_value(&json!("a\u{0}b"), Kind::Text),
            Some(FieldValue::StringValue("a\u{FFFD}b".into()))
        );
    }

    /// The WKB gives GDAL the geometry its GeoJSON reader gives, for every shape the
    /// report writes; other shapes, and 3-D or malformed coordinates, are left to it.
    #[test]
    fn wkb_is_the_geometry_geojson_gives() {
        let shapes = [
            json!({"type": "Point", "coordinates": [412000.25, -5598000.5]}),
            json!({"type": "Polygon", "coordinates": [
                [[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 0.0]],
                [[1.0, 1.0], [2.0, 1.0], [2.0, 2.0], [1.0, 1.0]]]}),
            json!({"type": "MultiPolygon", "coordinates": [
                [[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 0.0]]],
                [[[5.0, 5.0], [6.0, 5.0], [6.0, 7.5], [5.0, 5.0]]]]}),
        ];
        for g in &shapes {
            let ours = Geometry::from_wkb(&wkb(g).unwrap()).unwrap();
            let theirs = Geometry::from_geojson(&g.to_string()).unwrap();
            assert_eq!(ours.wkt().unwrap(), theirs.wkt().unwrap(), "{g}");
        }
        for g in [
            json!({"type": "LineString", "coordinates": [[0.0, 0.0], [1.0, 1.0]]}),
            json!({"type": "Point", "coordinates": [1.0, 2.0, 3.0]}),
            json!({"type": "Polygon", "coordinates": [[[0.0, "x"]]]}),
        ] {
            assert!(wkb(&g).is_none(), "{g}");
        }
    }

    /// Geometries that do not match the features one for one are an error naming the
    /// layer, and nothing is left at the target.
    #[test]
    fn geometries_must_match_the_features() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("r.gpkg");
        let srs = SpatialRef::from_epsg(32636).unwrap();
        let features = vec![
            json!({"type": "Feature", "properties": {"id": "a"}, "geometry": null}),
            json!({"type": "Feature", "properties": {"id": "b"}, "geometry": null}),
        ];
        let one = vec![json!({"type": "Point", "coordinates": [1.0, 2.0]})];
        let layer = VectorLayer {
            name: "detections",
            features: &features,
            geometries: Some(&one),
        };
        let Err(err) = stage_geopackage(&target, &srs, None, &[layer], "2026-01-01T00:00:00Z")
        else {
            panic!("an error");
        };
        assert!(
            err.to_string()
                .contains("detections: 1 geometries for 2 features"),
            "{err}"
        );
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert!(left.is_empty(), "{left:?}");
    }
}
