//! `--ortho`: the orthomosaic under the map, read at map size, and the CRS caption.

use std::path::Path;

use crate::geometry::grid::Grid;
use crate::io::raster::ortho::read_ortho;
use crate::report::map::{MAP_WIDTH_PX, ORTHO_MAX_PX};
use crate::report::page::{MapBackdrop, OrthoLayer};
use gdal::spatial_ref::SpatialRef;

use crate::error::Context;
use crate::{Error, Result};

/// The map's backdrop: the orthomosaic at `ortho` (if given) as a data URI, with a
/// warning when it covers only part of the map; the CRS's name and unit.
pub(super) fn backdrop(
    ortho: Option<&Path>,
    grid: &Grid,
    srs: &SpatialRef,
    warnings: &mut Vec<String>,
) -> Result<MapBackdrop> {
    let mut b = MapBackdrop {
        ortho: None,
        crs: srs.name().unwrap_or_default(),
        units: srs.linear_units_name().unwrap_or_default(),
    };
    let Some(path) = ortho else {
        return Ok(b);
    };
    let extent = grid.bounds();
    let px_per_unit = MAP_WIDTH_PX / (extent.2 - extent.0);
    let img = read_ortho(path, grid, px_per_unit, ORTHO_MAX_PX)?;
    let cover = img.coverage(extent);
    if cover < 0.995 {
        warnings.push(format!(
            "the orthomosaic {} covers {:.0} % of the map; the rest is drawn without it",
            path.display(),
            100.0 * cover
        ));
    }
    let uri = img
        .data_uri()
        .map_err(|e| Error::Refused(e.to_string()))
        .with_context(|| {
            format!(
                "{}: encoding the orthomosaic for the report",
                path.display()
            )
        })?;
    b.ortho = Some(OrthoLayer {
        uri,
        extent: img.extent,
        file: path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        ),
    });
    Ok(b)
}
