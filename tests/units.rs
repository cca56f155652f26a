//! Issue 12, item 5: units that are never silently wrong. The same ground is written in
//! metres and in feet (band unit, US-foot CRS), and in Web Mercator, and every twin must
//! give the metre DSM's cells; units clearsight cannot vouch for are refused.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use gdal::spatial_ref::SpatialRef;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Ground: gentle slope with tufts of vegetation up to 8 cm on a 1 cm grid, 300 × 300.
fn height_m(c: usize, r: usize) -> f32 {
    let tuft = ((c * 7919 + r * 104_729) % 13) as f32 / 13.0;
    let veg = if (c / 6 + r / 6) % 3 == 0 {
        0.08 * tuft
    } else {
        0.0
    };
    50.0 + 0.002 * c as f32 + 0.001 * r as f32 + veg
}

const N: usize = 300;
const PIXEL_M: f64 = 0.01;

fn write(path: &Path, gt: [f64; 6], wkt: &str, scale_heights: f64) {
    let data = (0..N)
        .flat_map(|r| (0..N).map(move |c| (height_m(c, r) as f64 / scale_heights) as f32))
        .collect();
    write_f32(path, N, N, data, Some(gt), Some(wkt), None);
}

/// A VRT over `tif` whose band declares `unit` (GDAL's UnitType), and optionally a CRS.
fn with_unit(dir: &Path, tif: &Path, unit: &str, srs: Option<&str>) -> PathBuf {
    let ds = gdal::Dataset::open(tif).unwrap();
    let gt = ds.geo_transform().unwrap();
    let wkt = srs.map_or_else(
        || ds.projection(),
        |s| SpatialRef::from_definition(s).unwrap().to_wkt().unwrap(),
    );
    let esc = |t: &str| {
        t.replace('&', "&amp;")
            .replace('<', "&lt;")
            .replace('>', "&gt;")
            .replace('"', "&quot;")
    };
    let vrt = format!(
        r#"<VRTDataset rasterXSize="{N}" rasterYSize="{N}">
  <SRS>{}</SRS>
  <GeoTransform>{}, {}, {}, {}, {}, {}</GeoTransform>
  <VRTRasterBand dataType="Float32" band="1">
    <UnitType>{unit}</UnitType>
    <SimpleSource><SourceFilename relativeToVRT="0">{}</SourceFilename><SourceBand>1</SourceBand></SimpleSource>
  </VRTRasterBand>
</VRTDataset>"#,
        esc(&wkt),
        gt[0],
        gt[1],
        gt[2],
        gt[3],
        gt[4],
        gt[5],
        esc(s(tif))
    );
    let out = dir.join(format!(
        "{}_{}.vrt",
        tif.file_stem().unwrap().to_string_lossy(),
        unit.replace(' ', "_")
    ));
    std::fs::write(&out, vrt).unwrap();
    out
}

fn detectability(dsm: &Path, out: &Path) -> Vec<Vec<f64>> {
    ok(&[
        "detectability",
        s(dsm),
        "--object-height",
        "4cm",
        "-o",
        s(out),
        "-q",
        "--force",
    ]);
    read_bands(out)
}

/// Every band of two cell rasters agrees: Hv within `hv_m`, Fcover within `fc` points.
fn agree(a: &[Vec<f64>], b: &[Vec<f64>], hv_m: f64, fc: f64, what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: bands");
    assert_eq!(a[0].len(), b[0].len(), "{what}: cells");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        let tol = match k {
            0 => hv_m,
            1 => fc,
            _ => 0.01,
        };
        let worst = x
            .iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert!(worst <= tol, "{what}: band {k} differs by {worst}");
    }
}

fn utm_twin(dir: &Path) -> PathBuf {
    let p = dir.join("utm_m.tif");
    write(
        &p,
        [500_000.0, PIXEL_M, 0.0, 5_600_003.0, 0.0, -PIXEL_M],
        &utm36(),
        1.0,
    );
    p
}

#[test]
fn heights_in_feet_are_read_as_feet() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let metres = detectability(&utm_twin(d), &d.join("m.tif"));
    // The same heights stored in international feet, the band saying so.
    let ft = d.join("utm_ft.tif");
    write(
        &ft,
        [500_000.0, PIXEL_M, 0.0, 5_600_003.0, 0.0, -PIXEL_M],
        &utm36(),
        0.3048,
    );
    let feet = detectability(&with_unit(d, &ft, "ft", None), &d.join("ft.tif"));
    // Heights stored in f32 feet and converted back differ from the metre file's in the
    // last bits: a pixel at the 4 cm threshold may flip, one pixel being 0.04 points of a
    // 2500-pixel cell.
    let one_pixel = 100.0 / 2500.0 + 1e-6;
    agree(&metres, &feet, 1e-5, one_pixel, "band unit ft");
    // Read as metres (no unit), the same file gives Hv 3.3 times too high: the case the
    // unit prevents.
    let wrong = detectability(&ft, &d.join("wrong.tif"));
    let (hv_m, hv_wrong) = (
        metres[0].iter().cloned().fold(0.0, f64::max),
        wrong[0].iter().cloned().fold(0.0, f64::max),
    );
    assert!(
        (hv_wrong / hv_m - 1.0 / 0.3048).abs() < 0.05,
        "{hv_wrong} vs {hv_m}"
    );
    // US survey feet, by their name.
    let us = d.join("utm_usft.tif");
    write(
        &us,
        [500_000.0, PIXEL_M, 0.0, 5_600_003.0, 0.0, -PIXEL_M],
        &utm36(),
        1200.0 / 3937.0,
    );
    let usft = detectability(
        &with_unit(d, &us, "US survey foot", None),
        &d.join("us.tif"),
    );
    agree(&metres, &usft, 1e-5, one_pixel, "band unit US survey foot");
    let meta = gdal::Dataset::open(d.join("us.tif")).unwrap();
    let unit = gdal::Metadata::metadata_item(&meta, "VERTICAL_UNIT", "").unwrap();
    assert!(unit.contains("US survey foot"), "{unit}");
}

#[test]
fn unknown_or_contradictory_vertical_units_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let m = utm_twin(d);
    let err = fails(&[
        "detectability",
        s(&with_unit(d, &m, "furlong", None)),
        "-o",
        s(&d.join("x.tif")),
    ]);
    assert!(
        err.contains("'furlong'") && err.contains("gdal_edit.py -units"),
        "{err}"
    );
    // A compound CRS with heights in metres (EGM96), the band saying feet.
    let err = fails(&[
        "detectability",
        s(&with_unit(d, &m, "ft", Some("EPSG:32636+5773"))),
        "-o",
        s(&d.join("y.tif")),
    ]);
    assert!(err.contains("vertical CRS") && err.contains("ft"), "{err}");
    assert!(!d.join("x.tif").exists() && !d.join("y.tif").exists());
}

/// A State Plane CRS in US survey feet (New York Long Island, EPSG:2263), heights in
/// feet (the horizontal unit, no vertical unit given), against its UTM 18N twin.
#[test]
fn a_crs_in_feet_gives_ground_metres() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let usft = 1200.0 / 3937.0;
    let ft_wkt = SpatialRef::from_epsg(2263).unwrap().to_wkt().unwrap();
    let ft = d.join("stateplane.tif");
    // Near the CRS's origin (scale ≈ 1 there), pixel 1 cm on the ground.
    write(
        &ft,
        [
            1_000_000.0,
            PIXEL_M / usft,
            0.0,
            200_000.0,
            0.0,
            -PIXEL_M / usft,
        ],
        &ft_wkt,
        usft,
    );
    let utm_wkt = SpatialRef::from_epsg(32618).unwrap().to_wkt().unwrap();
    let m = d.join("utm18.tif");
    write(
        &m,
        [600_000.0, PIXEL_M, 0.0, 4_500_003.0, 0.0, -PIXEL_M],
        &utm_wkt,
        1.0,
    );
    let feet = detectability(&ft, &d.join("ft.tif"));
    let metres = detectability(&m, &d.join("m.tif"));
    // The State Plane's own scale (≈ 1.00001 there) against UTM's (0.9996) moves σ by a
    // few hundredths of a percent: Hv within a tenth of a millimetre.
    agree(&metres, &feet, 2e-4, 0.5, "US-foot CRS");
    let ds = gdal::Dataset::open(d.join("ft.tif")).unwrap();
    let gm = gdal::Metadata::metadata_item(&ds, "GROUND_METRES_PER_UNIT", "").unwrap();
    assert!(
        (gm.parse::<f64>().unwrap() / usft - 1.0).abs() < 1e-3,
        "{gm}"
    );
    let cell = gdal::Metadata::metadata_item(&ds, "CELL_EFFECTIVE_M", "").unwrap();
    assert!((cell.parse::<f64>().unwrap() - 0.5).abs() < 1e-3, "{cell}");
}

/// Web Mercator at 50.5° N: a CRS metre is cos φ ≈ 0.64 ground metres; the twin whose
/// pixels are 1 cm on the ground gives the UTM raster's cells, and the report's areas
/// are ground areas.
#[test]
fn web_mercator_is_corrected_by_its_local_scale() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let lat: f64 = 50.5;
    let y = 6_378_137.0
        * (std::f64::consts::FRAC_PI_4 + lat.to_radians() / 2.0)
            .tan()
            .ln();
    let wm_wkt = SpatialRef::from_epsg(3857).unwrap().to_wkt().unwrap();
    // Ground metres per Web Mercator unit there (the mean of east and north, as clearsight).
    let e2 = 6.694_379_990_141_3e-3;
    let phi = lat.to_radians();
    let w2 = 1.0 - e2 * phi.sin().powi(2);
    let k = 0.5 * (phi.cos() / w2.sqrt() + (1.0 - e2) * phi.cos() / w2.powf(1.5));
    let wm = d.join("mercator.tif");
    write(
        &wm,
        [3_500_000.0, PIXEL_M / k, 0.0, y, 0.0, -PIXEL_M / k],
        &wm_wkt,
        1.0,
    );
    let mercator = detectability(&wm, &d.join("wm.tif"));
    let metres = detectability(&utm_twin(d), &d.join("m.tif"));
    agree(&metres, &mercator, 5e-4, 0.5, "Web Mercator");
    // The report measures the site in ground square metres: 3 m × 3 m.
    std::fs::write(
        d.join("dets.geojson"),
        r#"{"type":"FeatureCollection","features":[]}"#,
    )
    .unwrap();
    ok(&[
        "report",
        "-q",
        "--detectability",
        s(&d.join("wm.tif")),
        "--detections",
        s(&d.join("dets.geojson")),
        "--grid",
        "10",
        "-o",
        s(&d.join("rep")),
    ]);
    let sum: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("rep/summary.json")).unwrap()).unwrap();
    let area = sum["site_figures"]["estimate"]["area_m2"].as_f64().unwrap();
    assert!(
        (area - 9.0).abs() < 0.02,
        "site area {area} m² (in CRS units it would be {})",
        9.0 / (k * k)
    );
}
