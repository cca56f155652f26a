//! Large rasters come out as Cloud-Optimized GeoTIFFs with overviews (what GIS and web
//! viewers open at any zoom without reading the whole file); small ones stay plain tiled
//! GeoTIFFs. Checked with GDAL's own reading of the files' layout.

mod common;

use common::*;
use gdal::{Dataset, Metadata};

fn info(path: &std::path::Path) -> String {
    let out = std::process::Command::new("gdalinfo")
        .arg(path)
        .output()
        .expect("gdalinfo (package gdal-bin)");
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_raster_wider_than_2048_px_is_a_cog_with_overviews() {
    let tmp = tempfile::tempdir().unwrap();
    let site = tmp.path().join("site");
    // 26 m at 1.25 cm: 2080 px, just over the COG threshold.
    ok(&[
        "simulate",
        "--seed",
        "2",
        "--size-m",
        "26",
        "--gsd",
        "0.0125",
        "-q",
        "-o",
        site.to_str().unwrap(),
    ]);
    let (veg, cells) = (tmp.path().join("veg.tif"), tmp.path().join("cells.tif"));
    ok(&[
        "detectability",
        site.join("dsm.tif").to_str().unwrap(),
        "--vegetation-height",
        veg.to_str().unwrap(),
        "-o",
        cells.to_str().unwrap(),
        "-q",
    ]);
    let vi = info(&veg);
    assert!(vi.contains("LAYOUT=COG"), "{vi}");
    let ds = Dataset::open(&veg).unwrap();
    let band = ds.rasterband(1).unwrap();
    assert!(band.overview_count().unwrap() >= 3, "{vi}");
    assert_eq!(band.no_data_value(), Some(-9999.0));
    assert_eq!(band.description().unwrap(), "vegetation_height_m");
    assert_eq!(ds.metadata_item("SIGMA_PX", "").as_deref(), Some("10"));
    // The coarsest overview averages the full raster (nodata left out).
    let full = read_bands(&veg).remove(0);
    let valid: Vec<f64> = full.into_iter().filter(|v| *v != -9999.0).collect();
    let mean = valid.iter().sum::<f64>() / valid.len() as f64;
    let ov = band
        .overview(band.overview_count().unwrap() as usize - 1)
        .unwrap();
    let (w, h) = ov.size();
    let o: Vec<f64> = ov
        .read_as::<f64>((0, 0), (w, h), (w, h), None)
        .unwrap()
        .into_shape_and_vec()
        .1
        .into_iter()
        .filter(|v| *v != -9999.0)
        .collect();
    let omean = o.iter().sum::<f64>() / o.len() as f64;
    assert!(
        (omean - mean).abs() < 0.02 * mean.abs().max(1e-3),
        "{omean} vs {mean}"
    );
    // No temporary file is left beside the outputs.
    assert!(listing(tmp.path()).iter().all(|n| !n.contains("partial")));
    // The 52 × 52 cell raster stays a plain tiled GeoTIFF.
    let ci = info(&cells);
    assert!(!ci.contains("LAYOUT=COG"), "{ci}");
}
