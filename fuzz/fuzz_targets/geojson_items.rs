//! Any bytes as a detections/truth GeoJSON file: an error or items, never a panic or hang.
#![no_main]

use std::path::Path;

use clearsight::io::features::{items_from_geojson, ReadOptions};
use gdal::spatial_ref::SpatialRef;
use libfuzzer_sys::fuzz_target;

thread_local! {
    static UTM: SpatialRef = SpatialRef::from_epsg(32636).expect("EPSG:32636");
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    UTM.with(|utm| {
        let opts = ReadOptions::new(utm, "--vector-crs", None, None);
        let _ = items_from_geojson(text, Path::new("fuzz.geojson"), opts);
    });
});
