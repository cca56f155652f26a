//! Everything that touches files: GDAL rasters, vector files, images, CSV tables,
//! atomic output.
//!
//! Nothing outside this module opens a path; the algorithms receive arrays and values.

pub mod atomic;
pub mod bagit;
pub mod detector_output;
pub mod features;
pub mod field_bundle;
pub mod field_table;
pub mod gpkg;
pub mod ground_scale;
pub mod images;
pub mod items_csv;
pub mod manifest;
pub mod ogr;
pub mod ortho;
pub mod outcomes;
pub mod pdf;
pub mod provenance;
pub mod raster;
pub mod rgb;
pub mod signing;
pub mod targets;
pub mod vector;

/// Caps GDAL's block cache so memory stays flat whatever the raster size.
pub fn init_gdal() {
    // Tiles go down one column of tiles at a time, so the cache only has to hold the
    // halo rows two consecutive tiles share (a few MB); GDAL's default is 5 % of RAM.
    let _ = gdal::config::set_config_option("GDAL_CACHEMAX", "32");
}
