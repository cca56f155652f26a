//! `report.qgz`'s QGIS project: the report's layers from the GeoPackage beside it.

use std::path::Path;

use crate::geometry::grid::Grid;
use crate::io::styles::project_relative;
use crate::style::project::{qgs, Layer, Source};
use crate::style::raster::{band_style, BandRamp};
use crate::style::SiteStyles;
use crate::Result;

use super::request::ReportRequest;

/// `report.qgz`'s project: the orthomosaic (with `--ortho`), detectability, zones,
/// detections and truth, drawn in that order from the bottom up, from the GeoPackage
/// beside it, in the raster's CRS.
pub(super) fn site_project(
    req: &ReportRequest,
    output: &Path,
    grid: &Grid,
    site: &str,
    styles: &SiteStyles,
) -> Result<String> {
    let gpkg = "./report.gpkg";
    let vector = |name: &str, shape| Source::Vector(format!("{gpkg}|layername={name}"), shape);
    let mut layers = Vec::new();
    // Over an orthomosaic the map is drawn at the page's opacity, so the ground shows.
    let over_ortho;
    let detectability = match &req.ortho {
        Some(o) => {
            layers.push(Layer {
                name: "orthomosaic",
                source: Source::Raster(project_relative(output, o)),
                style: None,
            });
            let title = styles.detectability.name.clone();
            let mut ramp = BandRamp::detectability(1, &title);
            ramp.opacity = 0.55;
            over_ortho = band_style(&ramp);
            &over_ortho
        }
        None => &styles.detectability,
    };
    layers.push(Layer {
        name: "detectability",
        source: Source::Raster(format!("GPKG:{gpkg}:detectability")),
        style: Some(detectability),
    });
    layers.push(Layer {
        name: "zones",
        source: vector("zones", crate::style::vector::Shape::Polygon),
        style: Some(&styles.zones),
    });
    layers.push(Layer {
        name: "detections",
        source: vector("detections", styles.detections_shape),
        style: Some(&styles.detections),
    });
    if let Some(t) = &styles.truth {
        layers.push(Layer {
            name: "truth",
            source: vector("truth", styles.truth_shape),
            style: Some(t),
        });
    }
    let g = &grid.geotransform;
    let (x1, y1) = (
        g[0] + grid.width as f64 * g[1],
        g[3] + grid.height as f64 * g[5],
    );
    let extent = [g[0].min(x1), g[3].min(y1), g[0].max(x1), g[3].max(y1)];
    Ok(qgs(site, &grid.crs_wkt, extent, &layers))
}
