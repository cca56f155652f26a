//! Any vector source GDAL's OGR reads (GeoPackage, Shapefile, KML/KMZ, FlatGeobuf, GML,
//! …), as GeoJSON features with the layer's CRS, so that one code path builds items and
//! zones whatever the format. A layer is named `FILE:LAYER`; without a name a source
//! must hold one layer.

use std::path::{Path, PathBuf};

use gdal::spatial_ref::{AxisMappingStrategy, SpatialRef};
use gdal::vector::{FieldValue, LayerAccess};
use gdal::{Dataset, DatasetOptions, GdalOpenFlags};
use serde_json::{Map, Value};

use crate::error::{Error, Result};

/// A vector input: the file, and the layer named after a `:` when there is one.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Source {
    /// The file (or folder, for a Shapefile set).
    pub path: PathBuf,
    /// The layer, from `FILE:LAYER`.
    pub layer: Option<String>,
}

impl Source {
    /// Splits `FILE:LAYER` when `FILE` exists and the whole does not; otherwise the
    /// whole is the file.
    pub fn parse(arg: &Path) -> Source {
        let text = arg.to_string_lossy();
        if !arg.exists() {
            if let Some((file, layer)) = text.rsplit_once(':') {
                let f = PathBuf::from(file);
                if f.exists() && !layer.is_empty() {
                    return Source {
                        path: f,
                        layer: Some(layer.to_string()),
                    };
                }
            }
        }
        Source {
            path: arg.to_path_buf(),
            layer: None,
        }
    }
}

impl Source {
    /// Every file the source reads: the file itself and, for a Shapefile, the sidecar
    /// files that exist (attributes, index, CRS, encoding), so that provenance hashes
    /// what the figures came from.
    pub fn files(&self) -> Vec<PathBuf> {
        let mut v = vec![self.path.clone()];
        let shp = self
            .path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("shp"));
        if shp {
            for ext in ["dbf", "shx", "prj", "cpg"] {
                let side = self.path.with_extension(ext);
                if side.exists() {
                    v.push(side);
                }
            }
        }
        v
    }
}

fn verr(path: &Path, message: impl Into<String>) -> Error {
    Error::Vector {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A field's value as JSON.
fn json_value(v: FieldValue) -> Value {
    match v {
        FieldValue::IntegerValue(i) => Value::from(i),
        FieldValue::Integer64Value(i) => Value::from(i),
        FieldValue::RealValue(r) => {
            serde_json::Number::from_f64(r).map_or(Value::Null, Value::Number)
        }
        FieldValue::StringValue(s) => Value::String(s),
        FieldValue::IntegerListValue(l) => Value::from(l),
        FieldValue::Integer64ListValue(l) => Value::from(l),
        FieldValue::RealListValue(l) => Value::from(l),
        FieldValue::StringListValue(l) => Value::from(l),
        FieldValue::DateValue(d) => Value::String(d.to_string()),
        FieldValue::DateTimeValue(d) => Value::String(d.to_string()),
    }
}

/// Reads every feature of the source's layer as GeoJSON, with the layer's CRS (`None`
/// when the source declares none, e.g. a Shapefile without its `.prj`).
///
/// # Errors
/// [`Error::Missing`], or [`Error::Vector`] naming the file: not a vector source, no
/// such layer, several layers and none named, a geometry OGR cannot write as GeoJSON.
pub fn read_source(src: &Source) -> Result<(Vec<geojson::Feature>, Option<SpatialRef>)> {
    let path = &src.path;
    if !path.exists() {
        return Err(Error::Missing { path: path.clone() });
    }
    let ds = Dataset::open_ex(
        path,
        DatasetOptions {
            open_flags: GdalOpenFlags::GDAL_OF_VECTOR | GdalOpenFlags::GDAL_OF_READONLY,
            ..Default::default()
        },
    )
    .map_err(|e| verr(path, format!("cannot open as a vector source ({e}); give GeoJSON, CSV, GeoPackage, Shapefile, KML/KMZ, FlatGeobuf or another format GDAL reads")))?;
    let names: Vec<String> = ds.layers().map(|l| l.name()).collect();
    let mut layer = match &src.layer {
        Some(name) => ds.layer_by_name(name).map_err(|_| {
            verr(
                path,
                format!(
                    "has no layer '{}'; its layers are: {}",
                    crate::text::short(name, 80),
                    names.join(", ")
                ),
            )
        })?,
        None if names.len() == 1 => ds
            .layer(0)
            .map_err(|e| verr(path, format!("cannot read its layer: {e}")))?,
        None if names.is_empty() => return Err(verr(path, "holds no vector layer")),
        None => {
            return Err(verr(
                path,
                format!(
                    "holds {} layers ({}); name one as FILE:LAYER, e.g. {}:{}",
                    names.len(),
                    names.join(", "),
                    path.display(),
                    names[0]
                ),
            ))
        }
    };
    let crs = layer.spatial_ref().map(|mut s| {
        s.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
        s
    });
    let mut out = Vec::new();
    for (i, f) in layer.features().enumerate() {
        let geometry = match f.geometry() {
            Some(g) => {
                let text = g
                    .json()
                    .map_err(|e| verr(path, format!("feature {}: geometry: {e}", i + 1)))?;
                Some(
                    text.parse::<geojson::Geometry>()
                        .map_err(|e| verr(path, format!("feature {}: geometry: {e}", i + 1)))?,
                )
            }
            None => None,
        };
        let mut props = Map::new();
        for (name, value) in f.fields() {
            props.insert(name, value.map_or(Value::Null, json_value));
        }
        out.push(geojson::Feature {
            bbox: None,
            geometry,
            id: None,
            properties: Some(props),
            foreign_members: None,
        });
    }
    Ok((out, crs))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_and_layer_are_split_only_when_the_file_exists() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("z.gpkg");
        std::fs::write(&f, b"").unwrap();
        let s = Source::parse(Path::new(&format!("{}:zones", f.display())));
        assert_eq!((s.path, s.layer.as_deref()), (f.clone(), Some("zones")));
        let whole = Source::parse(&f);
        assert_eq!((whole.path, whole.layer), (f, None));
        let missing = Source::parse(Path::new("/nowhere/a:b"));
        assert_eq!(missing.layer, None);
    }
}
