//! The report as one GeoPackage (`report.gpkg`): the detectability raster as a gridded
//! coverage (Float32 tiles) and the zones, detections and truth as vector layers, all
//! in the raster's CRS, so that QGIS, QField or ArcGIS open a site from one file.
//!
//! Vector layers are built from the same GeoJSON features the report writes; each
//! property becomes a field, in the features' order, typed by what its values are across
//! the layer (booleans, integers, reals, text; a nested value as its JSON text). A
//! property that is null in every feature (a figure the run did not compute) gets no
//! column.

pub mod rtree;

use std::borrow::Cow;
use std::path::Path;

use gdal::cpl::CslStringList;
use gdal::raster::Buffer;
use gdal::spatial_ref::SpatialRef;
use gdal::vector::sql::Dialect;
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
use crate::style::Style;
use rtree::Entry;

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
    /// Table name, also the band's name.
    pub name: &'a str,
    /// What the values are, for a person (the band's quantity definition).
    pub description: String,
    /// Their unit of measurement (`1` for a probability).
    pub unit: &'static str,
    /// Values, rows × columns.
    pub values: ArrayView2<'a, f32>,
    /// Placement and CRS.
    pub grid: &'a Grid,
}

/// The field type a property's values need.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Kind {
    Null,
    Boolean,
    Integer,
    Real,
    Text,
}

fn kind_of(v: &Value) -> Kind {
    match v {
        Value::Null => Kind::Null,
        Value::Bool(_) => Kind::Boolean,
        Value::Number(n) if n.is_i64() || n.is_u64() => Kind::Integer,
        Value::Number(_) => Kind::Real,
        _ => Kind::Text,
    }
}

/// Each property's name and field kind, in first-seen order; properties null in every
/// feature are left out.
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
    out.retain(|(_, k)| *k != Kind::Null);
    out
}

/// A property's value as its field holds it.
#[derive(Debug, Clone, PartialEq)]
enum Field<'a> {
    Integer(i64),
    Real(f64),
    Text(Cow<'a, str>),
}

fn field_value(v: &Value, kind: Kind) -> Option<Field<'_>> {
    match (v, kind) {
        (Value::Null, _) => None,
        (Value::Bool(b), Kind::Boolean | Kind::Integer) => Some(Field::Integer(i64::from(*b))),
        (Value::Number(n), Kind::Integer) => n.as_i64().map(Field::Integer),
        (Value::Number(n), Kind::Real) => n.as_f64().map(Field::Real),
        (Value::Bool(b), Kind::Real) => Some(Field::Real(f64::from(u8::from(*b)))),
        (Value::String(s), _) => Some(Field::Text(c_text(s))),
        (other, _) => Some(Field::Text(Cow::Owned(
            c_text(&other.to_string()).into_owned(),
        ))),
    }
}

/// Sets field `i` of `feat` to `v` (null for `None`).
fn set_field(
    feat: &mut gdal::vector::Feature,
    i: usize,
    v: Option<Field>,
) -> gdal::errors::Result<()> {
    match v {
        None => feat.set_field_null(i),
        Some(Field::Integer(x)) => feat.set_field_integer64(i, x),
        Some(Field::Real(x)) => feat.set_field_double(i, x),
        Some(Field::Text(t)) => feat.set_field_string(i, &t),
    }
}

/// Text as GDAL's C strings can hold it: a NUL (which GDAL would read as the end) becomes
/// U+FFFD, as the HTML report shows it.
fn c_text(s: &str) -> Cow<'_, str> {
    match s.contains('\0') {
        true => Cow::Owned(s.replace('\0', "\u{FFFD}")),
        false => Cow::Borrowed(s),
    }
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

/// Writes the GeoPackage at a temporary path, to be committed with the other outputs:
/// [`GeoPackage::create`], [`GeoPackage::write_layers`], [`GeoPackage::write_styles`],
/// [`GeoPackage::finish`].
///
/// # Errors
/// [`Error::Write`] naming the layer GDAL refused.
pub fn stage_geopackage(
    target: &Path,
    srs: &SpatialRef,
    coverage: Option<CoverageLayer>,
    layers: &[VectorLayer],
    styles: &[TableStyle],
    timestamp: &str,
) -> Result<PendingFile> {
    let mut g = GeoPackage::create(target, srs, coverage, timestamp)?;
    g.write_layers(layers)?;
    g.write_styles(styles, timestamp)?;
    g.finish()
}

/// A table's default style, for the `layer_styles` table.
pub struct TableStyle<'a> {
    /// The table it styles.
    pub table: &'a str,
    /// Whether the table is a vector layer (its geometry column is then named), or the
    /// raster.
    pub vector: bool,
    /// The style.
    pub style: &'a Style,
}

/// A GeoPackage being written at a temporary path: the raster first, then the vector
/// layers (which may be made meanwhile), then closed and handed over for committing.
pub struct GeoPackage {
    target: std::path::PathBuf,
    srs: SpatialRef,
    ds: Dataset,
    pending: PendingFile,
}

impl GeoPackage {
    /// Creates the GeoPackage for `target` (at a temporary path), with the raster layer
    /// if any. `timestamp` (RFC 3339) is recorded as every table's last change, so that
    /// a rerun with the same time (`SOURCE_DATE_EPOCH`) writes the same bytes.
    ///
    /// # Errors
    /// [`Error::Write`] naming what GDAL refused.
    pub fn create(
        target: &Path,
        srs: &SpatialRef,
        coverage: Option<CoverageLayer>,
        timestamp: &str,
    ) -> Result<Self> {
        let pending = PendingFile::new_with_extension(target)?;
        let _ = gdal::config::set_config_option("OGR_CURRENT_DATE", timestamp);
        let werr = write_error(target);
        let driver =
            DriverManager::get_driver_by_name("GPKG").map_err(|e| werr("GPKG driver", e))?;
        let ds = match coverage {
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
                // The band's name, quantity and unit (GDAL's defaults say "Height"), and
                // each value as its cell's (an area), as the GeoTIFF has it.
                for (k, v) in [
                    ("FIELD_NAME", c.name),
                    ("QUANTITY_DEFINITION", &c.description),
                    ("RASTER_DESCRIPTION", &c.description),
                    ("UOM", c.unit),
                    ("GRID_CELL_ENCODING", "grid-value-is-area"),
                ] {
                    opts.set_name_value(k, v).map_err(|e| werr(c.name, e))?;
                }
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
        Ok(GeoPackage {
            target: target.to_path_buf(),
            srs: srs.clone(),
            ds,
            pending,
        })
    }

    /// Writes vector layers, each in a transaction of its own.
    ///
    /// # Errors
    /// [`Error::Write`] naming the layer GDAL refused, or whose geometries do not match
    /// its features one for one.
    pub fn write_layers(&mut self, layers: &[VectorLayer]) -> Result<()> {
        let werr = write_error(&self.target);
        for l in layers {
            if let Some(g) = l.geometries.filter(|g| g.len() != l.features.len()) {
                return Err(Error::Write {
                    path: self.target.clone(),
                    message: format!(
                        "layer {}: {} geometries for {} features",
                        l.name,
                        g.len(),
                        l.features.len()
                    ),
                });
            }
            write_layer(&mut self.ds, &self.srs, l).map_err(|e| werr(l.name, e))?;
        }
        Ok(())
    }

    /// Writes `styles` as each table's default style in the `layer_styles` table,
    /// which QGIS and QField read when they open a layer (the convention QGIS writes:
    /// empty catalog and schema, the table and its geometry column, the QML and SLD,
    /// `useAsDefault` 1), registered among the GeoPackage's contents as attributes.
    /// `timestamp` (RFC 3339) is each style's `update_time`.
    ///
    /// # Errors
    /// [`Error::Write`] when GDAL refuses the table.
    pub fn write_styles(&mut self, styles: &[TableStyle], timestamp: &str) -> Result<()> {
        if styles.is_empty() {
            return Ok(());
        }
        let werr = write_error(&self.target);
        write_style_table(&mut self.ds, styles, timestamp).map_err(|e| werr("layer_styles", e))
    }

    /// Closes the GeoPackage: the file to commit.
    ///
    /// # Errors
    /// [`Error::Write`] when GDAL cannot close it.
    pub fn finish(self) -> Result<PendingFile> {
        let werr = write_error(&self.target);
        self.ds.close().map_err(|e| werr("closing", e))?;
        Ok(self.pending)
    }
}

/// An [`Error::Write`] for `target` of what GDAL refused.
fn write_error(target: &Path) -> impl Fn(&str, gdal::errors::GdalError) -> Error + '_ {
    move |what, e| Error::Write {
        path: target.to_path_buf(),
        message: format!("{what}: {e}"),
    }
}

/// The `layer_styles` table and its rows, in a transaction.
fn write_style_table(
    ds: &mut Dataset,
    styles: &[TableStyle],
    timestamp: &str,
) -> gdal::errors::Result<()> {
    let txn = ds.start_transaction()?;
    exec(
        &txn,
        "CREATE TABLE layer_styles (id INTEGER PRIMARY KEY AUTOINCREMENT, \
         f_table_catalog TEXT(256), f_table_schema TEXT(256), f_table_name TEXT(256), \
         f_geometry_column TEXT(256), styleName TEXT(30), styleQML TEXT, styleSLD TEXT, \
         useAsDefault BOOLEAN, description TEXT, owner TEXT(30), ui TEXT(30), \
         update_time DATETIME DEFAULT (strftime('%Y-%m-%dT%H:%M:%fZ','now')))",
    )?;
    exec(
        &txn,
        &format!(
            "INSERT INTO gpkg_contents (table_name, data_type, identifier, description, \
             last_change) VALUES ('layer_styles', 'attributes', 'layer_styles', \
             'the default style of each layer, as QGIS and QField read it', {})",
            sql_text(timestamp)
        ),
    )?;
    for s in styles {
        let column = if s.vector { GEOMETRY_COLUMN } else { "" };
        exec(
            &txn,
            &format!(
                "INSERT INTO layer_styles (f_table_catalog, f_table_schema, f_table_name, \
                 f_geometry_column, styleName, styleQML, styleSLD, useAsDefault, \
                 description, owner, ui, update_time) \
                 VALUES ('', '', {}, {}, {}, {}, {}, 1, {}, 'clearsight', NULL, {})",
                sql_text(s.table),
                sql_text(column),
                sql_text(&s.style.name),
                sql_text(&s.style.qml()),
                sql_text(&s.style.sld),
                sql_text(&s.style.description),
                sql_text(&datetime(timestamp))
            ),
        )?;
    }
    txn.commit()
}

/// An RFC 3339 UTC time as a GeoPackage DATETIME (`YYYY-MM-DDTHH:MM:SS.SSSZ`): with
/// milliseconds, which a time to the second lacks.
fn datetime(timestamp: &str) -> String {
    match timestamp.strip_suffix('Z') {
        Some(t) if !t.contains('.') => format!("{t}.000Z"),
        _ => timestamp.to_string(),
    }
}

/// The geometry column of every vector layer.
const GEOMETRY_COLUMN: &str = "geom";

/// Writes one vector layer in a transaction of its own, with its spatial index
/// ([`SpatialIndex`]): GDAL makes the index's table and triggers on the empty layer,
/// the insert trigger is left out while the features go in, and the index is filled
/// in bulk from their envelopes.
fn write_layer(ds: &mut Dataset, srs: &SpatialRef, l: &VectorLayer) -> gdal::errors::Result<()> {
    let fields = schema(l.features);
    let mut txn = ds.start_transaction()?;
    {
        let layer = txn.create_layer(LayerOptions {
            name: l.name,
            srs: Some(srs),
            ty: geometry_type(l.features, l.geometries),
            options: Some(&[
                "SPATIAL_INDEX=NO",
                &format!("GEOMETRY_NAME={GEOMETRY_COLUMN}"),
            ]),
        })?;
        for (name, kind) in &fields {
            let t = match kind {
                Kind::Boolean | Kind::Integer => OGRFieldType::OFTInteger64,
                Kind::Text => OGRFieldType::OFTString,
                // A programme merges layers across sites, so a Real column lines up.
                Kind::Null | Kind::Real => OGRFieldType::OFTReal,
            };
            match kind {
                Kind::Boolean => create_boolean_field(&layer, &c_text(name))?,
                _ => layer.create_defn_fields(&[(&c_text(name), t)])?,
            }
        }
    }
    let index = SpatialIndex::prepare(&txn, l.name)?;
    let entries = insert_features(&txn.layer_by_name(l.name)?, l, &fields)?;
    index.fill(&txn, &entries)?;
    txn.commit()
}

/// Adds a Boolean field (an integer of subtype Boolean, which the GeoPackage declares
/// `BOOLEAN` and QGIS shows as a check box) to `layer`. The gdal crate exposes no
/// field subtypes, hence the OGR calls.
#[allow(unsafe_code)]
fn create_boolean_field(layer: &gdal::vector::Layer, name: &str) -> gdal::errors::Result<()> {
    let c_name = std::ffi::CString::new(name)?;
    // SAFETY: the field definition is created, used and destroyed here and never
    // escapes; OGR_L_CreateField copies it; `layer` is a live layer of an open dataset.
    let err = unsafe {
        let fld = gdal_sys::OGR_Fld_Create(c_name.as_ptr(), OGRFieldType::OFTInteger);
        if fld.is_null() {
            return Err(gdal::errors::GdalError::NullPointer {
                method_name: "OGR_Fld_Create",
                msg: String::new(),
            });
        }
        gdal_sys::OGR_Fld_SetSubType(fld, gdal_sys::OGRFieldSubType::OFSTBoolean);
        let err = gdal_sys::OGR_L_CreateField(layer.c_layer(), fld, 1);
        gdal_sys::OGR_Fld_Destroy(fld);
        err
    };
    match err {
        gdal_sys::OGRErr::OGRERR_NONE => Ok(()),
        err => Err(gdal::errors::GdalError::OgrError {
            err,
            method_name: "OGR_L_CreateField",
        }),
    }
}

/// Inserts the layer's features into `layer`, whose fields are `fields`; returns the
/// row id and envelope of each one with a geometry, for its spatial index.
fn insert_features(
    layer: &gdal::vector::Layer,
    l: &VectorLayer,
    fields: &[(String, Kind)],
) -> gdal::errors::Result<Vec<Entry>> {
    let mut entries = Vec::with_capacity(l.features.len());
    for (i, f) in l.features.iter().enumerate() {
        let mut feat = gdal::vector::Feature::new(layer.defn())?;
        let g = match l.geometries {
            Some(g) => &g[i],
            None => &f["geometry"],
        };
        let mut envelope = None;
        if !g.is_null() {
            let geometry = match wkb(g) {
                Some(bytes) => Geometry::from_wkb(&bytes)?,
                None => Geometry::from_geojson(&g.to_string())?,
            };
            if !geometry.is_empty() {
                let e = geometry.envelope();
                envelope = Some([e.MinX, e.MaxX, e.MinY, e.MaxY]);
            }
            feat.set_geometry(geometry)?;
        }
        if let Some(props) = f["properties"].as_object() {
            for (i, (name, kind)) in fields.iter().enumerate() {
                set_field(
                    &mut feat,
                    i,
                    props.get(name).and_then(|v| field_value(v, *kind)),
                )?;
            }
        }
        feat.create(layer)?;
        if let (Some(envelope), Some(fid)) = (envelope, feat.fid()) {
            entries.push(Entry {
                id: fid as i64,
                envelope,
            });
        }
    }
    Ok(entries)
}

/// A layer's R*Tree spatial index (the GeoPackage's `gpkg_rtree_index` extension),
/// between its creation on the empty layer and its bulk filling.
struct SpatialIndex {
    /// The virtual table, `rtree_<table>_<column>`.
    rtree: String,
    /// The trigger that indexes each inserted row, as GDAL wrote it.
    insert_trigger: String,
}

impl SpatialIndex {
    /// Has GDAL make the index of the empty layer `table` (its virtual table, its
    /// extension row and its triggers), then takes out the insert trigger, so that
    /// the features go in without being indexed one by one.
    fn prepare(ds: &Dataset, table: &str) -> gdal::errors::Result<Self> {
        let rtree = format!("rtree_{table}_{GEOMETRY_COLUMN}");
        let trigger = format!("{rtree}_insert");
        // GDAL's SQL function expects the extensions table, which a GeoPackage without
        // a raster does not have yet, made as the specification defines it.
        exec(
            ds,
            "CREATE TABLE IF NOT EXISTS gpkg_extensions (table_name TEXT, \
             column_name TEXT, extension_name TEXT NOT NULL, definition TEXT NOT NULL, \
             scope TEXT NOT NULL, CONSTRAINT ge_tce UNIQUE (table_name, column_name, \
             extension_name))",
        )?;
        exec(
            ds,
            &format!(
                "SELECT gpkgAddSpatialIndex({}, {})",
                sql_text(table),
                sql_text(GEOMETRY_COLUMN)
            ),
        )?;
        let insert_trigger = query_text(
            ds,
            &format!(
                "SELECT sql FROM sqlite_master WHERE type = 'trigger' AND name = {}",
                sql_text(&trigger)
            ),
        )?
        .ok_or_else(|| gdal::errors::GdalError::BadArgument(format!("no trigger {trigger}")))?;
        exec(ds, &format!("DROP TRIGGER {}", sql_name(&trigger)))?;
        // GDAL's SQL function names the extension by its 1.0 title; the file is a
        // GeoPackage 1.2, whose specification gives the extension this definition.
        exec(
            ds,
            &format!(
                "UPDATE gpkg_extensions SET definition = \
                 'http://www.geopackage.org/spec120/#extension_rtree' \
                 WHERE extension_name = 'gpkg_rtree_index' AND table_name = {}",
                sql_text(table)
            ),
        )?;
        Ok(SpatialIndex {
            rtree,
            insert_trigger,
        })
    }

    /// Fills the index with `entries` ([`rtree::pack`]) through its shadow
    /// tables, and puts the insert trigger back.
    fn fill(&self, ds: &Dataset, entries: &[Entry]) -> gdal::errors::Result<()> {
        let shadow = |t: &str| sql_name(&format!("{}_{t}", self.rtree));
        let node_bytes = query_text(
            ds,
            &format!(
                "SELECT length(data) FROM {} WHERE nodeno = 1",
                shadow("node")
            ),
        )?
        .and_then(|t| t.parse::<usize>().ok())
        .ok_or_else(|| {
            gdal::errors::GdalError::BadArgument(format!("no root node in {}", self.rtree))
        })?;
        if let Some(tree) = rtree::pack(entries, rtree::cells_per_node(node_bytes)) {
            for t in ["node", "parent", "rowid"] {
                exec(ds, &format!("DELETE FROM {}", shadow(t)))?;
            }
            let nodes = tree.nodes.iter().map(|n| {
                let blob = rtree::node_blob(n, tree.depth, node_bytes);
                format!(
                    "({}, X'{}')",
                    n.number,
                    crate::io::evidence::provenance::hex(&blob)
                )
            });
            insert_rows(ds, &shadow("node"), "nodeno, data", nodes, 100)?;
            let parents = tree
                .nodes
                .iter()
                .filter_map(|n| n.parent.map(|p| format!("({}, {p})", n.number)));
            insert_rows(ds, &shadow("parent"), "nodeno, parentnode", parents, 1000)?;
            // Each leaf's row ids as JSON, `[[leaf, [ids…]], …]`: SQLite reads JSON far
            // faster than it compiles a VALUES list of 10⁵ rows.
            let leaves: Vec<String> = tree
                .nodes
                .iter()
                .filter(|n| n.leaf)
                .map(|n| {
                    let ids: Vec<String> = n.cells.iter().map(|(id, _)| id.to_string()).collect();
                    format!("[{},[{}]]", n.number, ids.join(","))
                })
                .collect();
            exec(
                ds,
                &format!(
                    "INSERT INTO {} (rowid, nodeno) SELECT i.value, json_extract(l.value, '$[0]') \
                     FROM json_each('[{}]') AS l, json_each(l.value, '$[1]') AS i",
                    shadow("rowid"),
                    leaves.join(",")
                ),
            )?;
        }
        exec(ds, &self.insert_trigger)
    }
}

/// Inserts `rows` (each a parenthesised list of SQL values) into `table`, `per` rows
/// to a statement.
fn insert_rows(
    ds: &Dataset,
    table: &str,
    columns: &str,
    rows: impl Iterator<Item = String>,
    per: usize,
) -> gdal::errors::Result<()> {
    let mut rows = rows.peekable();
    while rows.peek().is_some() {
        let values: Vec<String> = rows.by_ref().take(per).collect();
        exec(
            ds,
            &format!(
                "INSERT INTO {table} ({columns}) VALUES {}",
                values.join(", ")
            ),
        )?;
    }
    Ok(())
}

/// Runs an SQL statement on the GeoPackage, dropping any result.
fn exec(ds: &Dataset, sql: &str) -> gdal::errors::Result<()> {
    ds.execute_sql(sql, None, Dialect::DEFAULT).map(drop)
}

/// The first column of the first row of a query, as text.
fn query_text(ds: &Dataset, sql: &str) -> gdal::errors::Result<Option<String>> {
    let Some(mut rows) = ds.execute_sql(sql, None, Dialect::DEFAULT)? else {
        return Ok(None);
    };
    let first = rows.features().next();
    Ok(first.and_then(|f| match f.field(0) {
        Ok(Some(FieldValue::StringValue(s))) => Some(s),
        Ok(Some(FieldValue::IntegerValue(v))) => Some(v.to_string()),
        Ok(Some(FieldValue::Integer64Value(v))) => Some(v.to_string()),
        _ => None,
    }))
}

/// An SQL string literal.
fn sql_text(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''"))
}

/// An SQL identifier, quoted.
fn sql_name(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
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
            json!({"properties": {"a": 1, "b": null, "c": "x", "d": {"k": 1}, "e": true, "f": null}}),
            json!({"properties": {"a": 1.5, "b": 2, "c": 3, "e": null, "f": null, "g": false}}),
        ];
        let s = schema(&f);
        // In first-seen order; `f`, null everywhere, has no column.
        assert_eq!(
            s,
            vec![
                ("a".into(), Kind::Real),
                ("b".into(), Kind::Integer),
                ("c".into(), Kind::Text),
                ("d".into(), Kind::Text),
                ("e".into(), Kind::Boolean),
                ("g".into(), Kind::Boolean),
            ]
        );
        assert_eq!(
            field_value(&json!(false), Kind::Boolean),
            Some(Field::Integer(0))
        );
        assert_eq!(
            field_value(&json!({"k": 1}), Kind::Text),
            Some(Field::Text("{\"k\":1}".into()))
        );
        assert_eq!(field_value(&json!(null), Kind::Real), None);
        assert_eq!(
            field_value(&json!("a\u{0}b"), Kind::Text),
            Some(Field::Text("a\u{FFFD}b".into()))
        );
        assert_eq!(
            field_value(&json!(true), Kind::Real),
            Some(Field::Real(1.0))
        );
        assert_eq!(
            field_value(&json!(7), Kind::Integer),
            Some(Field::Integer(7))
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
        let Err(err) = stage_geopackage(&target, &srs, None, &[layer], &[], "2026-01-01T00:00:00Z")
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

    /// A GeoPackage with no raster (as the programme writes) gets its extensions table
    /// and a valid spatial index holding every feature.
    #[test]
    fn a_vector_only_geopackage_is_indexed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("v.gpkg");
        let srs = SpatialRef::from_epsg(32636).unwrap();
        let features: Vec<Value> = (0..120)
            .map(|i| {
                json!({"type": "Feature", "properties": {"id": i},
                       "geometry": {"type": "Point",
                                    "coordinates": [412_000.0 + f64::from(i), 5_598_000.0]}})
            })
            .collect();
        let layer = VectorLayer {
            name: "zones",
            features: &features,
            geometries: None,
        };
        let style = crate::style::vector::zone_style(&crate::style::vector::ZoneStyle {
            field: "per_ha",
            rank_field: "rank",
            name_fields: &["name"],
            values: &[Some(1.0)],
        });
        let styles = [TableStyle {
            table: "zones",
            vector: true,
            style: &style,
        }];
        let pending = stage_geopackage(
            &target,
            &srs,
            None,
            &[layer],
            &styles,
            "2026-01-01T00:00:00Z",
        )
        .unwrap();
        let ds = Dataset::open(pending.path()).unwrap();
        let text = |sql: &str| query_text(&ds, sql).unwrap().unwrap();
        assert_eq!(
            text("SELECT f_table_name || '/' || f_geometry_column || '/' || useAsDefault || '/' || f_table_schema || '/' || update_time FROM layer_styles"),
            "zones/geom/1//2026-01-01T00:00:00.000Z"
        );
        assert!(text("SELECT styleQML FROM layer_styles").contains("graduatedSymbol"));
        assert_eq!(
            text("SELECT data_type FROM gpkg_contents WHERE table_name = 'layer_styles'"),
            "attributes"
        );
        assert_eq!(text("SELECT rtreecheck('rtree_zones_geom')"), "ok");
        assert_eq!(text("SELECT count(*) FROM rtree_zones_geom"), "120");
        assert_eq!(
            text("SELECT count(*) FROM rtree_zones_geom WHERE minx >= 412100"),
            "20"
        );
        assert_eq!(
            text("SELECT scope FROM gpkg_extensions WHERE table_name = 'zones'"),
            "write-only"
        );
    }
}
