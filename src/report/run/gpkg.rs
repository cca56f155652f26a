//! `report.gpkg`: the detectability band, the zones, detections and truth with their
//! styles, in the raster's CRS, staged for the bundle.

use std::path::Path;

use crate::geometry::grid::Grid;
use crate::io::atomic::PendingFile;
use crate::io::gpkg::{CoverageLayer, GeoPackage, TableStyle, VectorLayer};
use crate::io::vector::spatial_ref;
use crate::style::SiteStyles;
use crate::{Error, Result};

use super::features::{geometry_sets, FeatureSets, Figures};

/// `report.gpkg`, staged: the detectability band and every layer in the raster's CRS.
/// `features` gives the report's features and their layers' styles once they are made
/// (`None` when they were not); when `reproject`, their geometry is in another CRS and is made again from the
/// figures in the raster's.
pub(super) fn geopackage<'f, 'a>(
    target: &Path,
    figures: Figures,
    (features, reproject): (impl FnOnce() -> Option<&'f (FeatureSets, SiteStyles)>, bool),
    (band, reference): (ndarray::ArrayView2<'a, f32>, &str),
    grid: &'a Grid,
    generated: &str,
) -> Result<PendingFile> {
    let srs = spatial_ref(&grid.crs_wkt, "raster CRS")?;
    let description = format!(
        "detectability of {reference}: the probability that the detector finds an item present in the cell (0-1)"
    );
    let coverage = CoverageLayer {
        name: "detectability",
        description,
        unit: "1",
        values: band,
        grid,
    };
    let mut gpkg = GeoPackage::create(target, &srs, Some(coverage), generated)?;
    let geoms = match reproject {
        true => Some(geometry_sets(figures, &|pts| Ok(pts.to_vec()))?),
        false => None,
    };
    let Some(((gz, gd, gt), styles)) = features() else {
        return Err(Error::Refused(format!(
            "{}: the report's features were not made",
            target.display()
        )));
    };
    let mut vector_layers = vec![
        VectorLayer {
            name: "zones",
            features: gz,
            geometries: geoms.as_ref().map(|g| g.0.as_slice()),
        },
        VectorLayer {
            name: "detections",
            features: gd,
            geometries: geoms.as_ref().map(|g| g.1.as_slice()),
        },
    ];
    if let Some(t) = gt {
        vector_layers.push(VectorLayer {
            name: "truth",
            features: t,
            geometries: geoms.as_ref().map(|g| g.2.as_slice()),
        });
    }
    gpkg.write_layers(&vector_layers)?;
    let mut table_styles = vec![
        TableStyle {
            table: "zones",
            vector: true,
            style: &styles.zones,
        },
        TableStyle {
            table: "detections",
            vector: true,
            style: &styles.detections,
        },
        TableStyle {
            table: "detectability",
            vector: false,
            style: &styles.detectability,
        },
    ];
    if let Some(t) = &styles.truth {
        table_styles.push(TableStyle {
            table: "truth",
            vector: true,
            style: t,
        });
    }
    gpkg.write_styles(&table_styles, generated)?;
    gpkg.finish()
}
