//! `clearsight import`'s work: a detector's pixel boxes on image tiles imported
//! ([`super::detector_output`]) and written as one RFC 7946 detections file (WGS84).

use std::path::Path;

use serde_json::Value;

use crate::io::targets::check_targets;
use crate::io::vector::detector_output::{
    detection_features, import_detections, ImportRequest, Imported,
};
use crate::io::vector::{feature, polygon, wgs84, write_feature_collection, Reprojector};
use crate::Result;

/// The imported boxes as RFC 7946 features (WGS84).
///
/// # Errors
/// A reprojection failure.
pub fn wgs84_features(imported: &Imported) -> Result<Vec<Value>> {
    let to_wgs = Reprojector::new(&imported.crs, &wgs84()?)?;
    let mut out = Vec::new();
    for f in detection_features(imported) {
        let Some(geojson::Geometry {
            value: geojson::Value::Polygon(rings),
            ..
        }) = &f.geometry
        else {
            continue;
        };
        let ring: Vec<(f64, f64)> = rings[0].iter().map(|p| (p[0], p[1])).collect();
        let ring = to_wgs.points(&ring)?;
        out.push(feature(polygon(&[ring]), f.properties.unwrap_or_default()));
    }
    Ok(out)
}

/// Imports the boxes `req` names and writes them to `output` (GeoJSON, WGS84); an
/// existing `output` is replaced only with `force`, an input never.
///
/// # Errors
/// Bad input (named), an output that is an input or exists, I/O failures; nothing is
/// half-written.
pub fn import_to_file(req: &ImportRequest, output: &Path, force: bool) -> Result<Imported> {
    check_targets(&req.paths(), &[output], force)?;
    let imported = import_detections(req)?;
    let features = wgs84_features(&imported)?;
    write_feature_collection(output, &features, None)?;
    Ok(imported)
}
