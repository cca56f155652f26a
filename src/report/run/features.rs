//! The report's features: zones, detections and truth as GeoJSON features in the
//! output CRS, and their geometries again in the raster's CRS for the GeoPackage.

use serde_json::{Map, Value};

use crate::geometry::items::Zone;
use crate::report::geojson::{
    detection_features, footprint_geometries, obj, zone_features, zone_geometries, Project,
    TruthFields,
};
use crate::survey::field_qa::QaResult;
use crate::survey::site::SiteAnalysis;
use crate::Result;

/// Zones, detections and truth (when given) as GeoJSON features.
pub(super) type FeatureSets = (Vec<Value>, Vec<Value>, Option<Vec<Value>>);

/// What the figures are: the analysis, the zones' geometry, the field QA.
pub(super) type Figures<'a> = (&'a SiteAnalysis, &'a [Zone], Option<&'a QaResult>);

/// The zones, detections and truth features, each point through `project`.
pub(super) fn feature_sets(
    (analysis, zones, qa): Figures,
    project: Project,
) -> Result<FeatureSets> {
    let zone_feats = zone_features(&analysis.zones, zones, project)?;
    let detections = detection_features(&analysis.detections, project, &|i| {
        let mut m = Map::new();
        if let Some(q) = qa {
            m.insert(
                "matched_truth".into(),
                q.detection_truth[i]
                    .clone()
                    .map_or(Value::Null, Value::String),
            );
        }
        m
    })?;
    let truth = match qa {
        Some(q) => Some(truth_features(q, project)?),
        None => None,
    };
    Ok((zone_feats, detections, truth))
}

/// The geometries of [`feature_sets`], each point through `project`, feature for
/// feature.
pub(super) fn geometry_sets(
    (analysis, zones, qa): Figures,
    project: Project,
) -> Result<(Vec<Value>, Vec<Value>, Vec<Value>)> {
    let zone_geoms = zone_geometries(&analysis.zones, zones, project)?;
    let det_geoms = footprint_geometries(
        analysis.detections.iter().map(|d| &d.item.footprint),
        project,
    )?;
    let truth_geoms = match qa {
        Some(q) => footprint_geometries(q.truth.iter().map(|t| &t.item.footprint), project)?,
        None => vec![],
    };
    Ok((zone_geoms, det_geoms, truth_geoms))
}

/// The truth's features: each reference item with its [`TruthFields`].
fn truth_features(q: &QaResult, project: Project) -> Result<Vec<Value>> {
    let geometries = footprint_geometries(q.truth.iter().map(|t| &t.item.footprint), project)?;
    Ok(q.truth
        .iter()
        .zip(geometries)
        .map(|(t, g)| {
            let props = serde_json::to_value(TruthFields::of(t)).unwrap_or_default();
            crate::io::vector::feature(g, obj(props))
        })
        .collect())
}
