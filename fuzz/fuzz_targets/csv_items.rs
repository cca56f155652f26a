//! Any bytes as a detections/truth CSV file: an error or items, never a panic or hang.
#![no_main]

use std::path::Path;

use clearsight::io::features::ReadOptions;
use clearsight::io::items_csv::items_from_csv;
use gdal::spatial_ref::SpatialRef;
use libfuzzer_sys::fuzz_target;

thread_local! {
    static UTM: SpatialRef = SpatialRef::from_epsg(32636).expect("EPSG:32636");
}

fuzz_target!(|data: &[u8]| {
    UTM.with(|utm| {
        let opts = ReadOptions::new(utm, "--vector-crs", None, None);
        let _ = items_from_csv(data, Path::new("fuzz.csv"), opts);
    });
});
