//! Everything that touches files, by concern:
//!
//! - [`raster`]: GDAL rasters read and written (DSMs, mosaics read from their tiles,
//!   orthomosaics, ground scale, the files GDAL reads beside a raster, ODM projects);
//! - [`vector`]: vector inputs and outputs (GeoJSON, CSV, any OGR source, detector
//!   outputs as YOLO or COCO, reprojection);
//! - [`gpkg`]: the GeoPackage writer and its R*Tree spatial index;
//! - [`evidence`]: manifests, provenance, signatures, BagIt bags, the PDF;
//! - [`sites`]: what programmes and calibrations read and run (report folders, site
//!   lists, field tables, child runs);
//! - [`styles`] (QGIS sidecars and projects), [`images`] (occlusion runs),
//!   [`outcomes`] (calibration tables), [`atomic`] (write, then rename) and [`targets`]
//!   (an output never replaces an input).
//!
//! Nothing outside this module opens a path; the algorithms receive arrays and values.

pub mod atomic;
pub mod evidence;
pub mod gpkg;
pub mod images;
pub mod outcomes;
pub mod raster;
pub mod sites;
pub mod styles;
pub mod targets;
pub mod vector;

/// Caps GDAL's block cache so memory stays flat whatever the raster size, and routes
/// GDAL's messages through clearsight's: a GDAL failure comes back from the call that
/// met it as clearsight's error, with GDAL's text as its cause, so it is not also printed
/// as GDAL's own `ERROR 1: …` line; a warning is printed once, as
/// `clearsight: GDAL warning: …`. `CLEARSIGHT_GDAL_MESSAGES=1` prints every message.
pub fn init_gdal() {
    let all = std::env::var_os("CLEARSIGHT_GDAL_MESSAGES").is_some_and(|v| v == "1");
    let seen = std::sync::Mutex::new(std::collections::BTreeSet::<String>::new());
    gdal::config::set_error_handler(move |class, number, message| {
        use gdal::errors::CplErrType;
        let text = message.trim();
        if all {
            eprintln!("clearsight: GDAL {class:?} {number}: {text}");
        } else if class == CplErrType::Warning {
            let mut seen = seen.lock().unwrap_or_else(|e| e.into_inner());
            if seen.insert(text.to_string()) {
                eprintln!("clearsight: GDAL warning: {text}");
            }
        }
    });
    // Tiles go down one column of tiles at a time, so the cache only has to hold the
    // halo rows two consecutive tiles share (a few MB); GDAL's default is 5 % of RAM.
    let _ = gdal::config::set_config_option("GDAL_CACHEMAX", "32");
}
