//! Any bytes as a zones GeoJSON file, then the zones indexed and queried: an error or
//! zones, never a panic or hang.
#![no_main]

use std::path::Path;

use clearsight::io::features::{zones_from_geojson, ReadOptions};
use clearsight::geometry::join::ZoneIndex;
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
        // The CRS override keeps coordinates as written, so small numbers stay small.
        let opts = ReadOptions::new(utm, "--vector-crs", None, Some("EPSG:32636"));
        if let Ok((zones, _)) = zones_from_geojson(text, Path::new("fuzz.geojson"), opts) {
            let idx = ZoneIndex::new(&zones);
            for z in &zones {
                let (x0, y0, x1, y1) = z.bbox();
                let _ = idx.zones_at(0.5 * (x0 + x1), 0.5 * (y0 + y1));
            }
        }
    });
});
