//! `clearsight detectability` on real public elevation data (`tests/data/`, see its
//! SOURCES.md): LiDAR and UAV-photogrammetry DSMs and CHMs of every common sample type,
//! with NaN, sentinel, declared-but-unused and absent nodata; rasters that must be refused
//! (no CRS, rotated, non-square) and a cell that is not a whole number of pixels.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use gdal::{Dataset, Metadata};

fn data(name: &str) -> PathBuf {
    root().join("tests/data").join(name)
}

/// One band read as f64 with its declared nodata turned into NaN, plus the pixel size.
fn input_values(path: &Path) -> (Vec<f64>, usize, usize, f64) {
    let ds = Dataset::open(path).unwrap();
    let (w, h) = ds.raster_size();
    let band = ds.rasterband(1).unwrap();
    let nodata = band.no_data_value();
    let scale = band.scale().unwrap_or(1.0);
    let offset = band.offset().unwrap_or(0.0);
    let v = band
        .read_as::<f64>((0, 0), (w, h), (w, h), None)
        .unwrap()
        .into_shape_and_vec()
        .1
        .into_iter()
        .map(|v| {
            if !v.is_finite() || Some(v) == nodata {
                f64::NAN
            } else {
                v * scale + offset
            }
        })
        .collect();
    (v, w, h, ds.geo_transform().unwrap()[1])
}

struct Checked {
    /// Cells whose input block holds no valid pixel.
    empty_cells: usize,
    /// Cells that hold a tree (input maximum ≥ 2 m above the block's minimum).
    tree_cells: usize,
}

/// Runs detectability and checks the output against the input: cell grid and metadata,
/// nodata where the input block is empty, value ranges, Hv ≥ 0 on trees.
fn process(name: &str, extra: &[&str], block_px: usize) -> Checked {
    process_with(name, extra, block_px, 0.95)
}

/// As [`process`]; at least `tree_share` of the tree cells must have Hv ≥ 0 (cells much
/// smaller than a crown can lie wholly on its flank, below the smoothed surface).
fn process_with(name: &str, extra: &[&str], block_px: usize, tree_share: f64) -> Checked {
    let dir = tempfile::tempdir().unwrap();
    let input = data(name);
    let out = dir.path().join("det.tif");
    let mut args = vec![
        "detectability",
        // Forestry rasters, decimetres per pixel: the method is run on them anyway.
        "--allow-coarse-gsd",
        input.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    ok(&args);
    let (values, w, h, px) = input_values(&input);
    let ds = Dataset::open(&out).unwrap();
    assert_eq!(
        ds.metadata_item("CELL_PX", "").as_deref(),
        Some(block_px.to_string().as_str()),
        "{name}"
    );
    let gt = ds.geo_transform().unwrap();
    assert!(
        (gt[1] - px * block_px as f64).abs() < 1e-9,
        "{name}: {gt:?}"
    );
    let (cw, ch) = ds.raster_size();
    assert_eq!((cw, ch), (w.div_ceil(block_px), h.div_ceil(block_px)));
    let bands = read_bands(&out);
    let nodata = -9999.0;
    let valid = values.iter().filter(|v| !v.is_nan());
    let range = valid.clone().cloned().fold(f64::NEG_INFINITY, f64::max)
        - valid.cloned().fold(f64::INFINITY, f64::min);
    let mut c = Checked {
        empty_cells: 0,
        tree_cells: 0,
    };
    let mut hv_ok = 0;
    for cy in 0..ch {
        for cx in 0..cw {
            let block: Vec<f64> = (cy * block_px..((cy + 1) * block_px).min(h))
                .flat_map(|y| (cx * block_px..((cx + 1) * block_px).min(w)).map(move |x| (x, y)))
                .map(|(x, y)| values[y * w + x])
                .filter(|v| !v.is_nan())
                .collect();
            let i = cy * cw + cx;
            if block.is_empty() {
                c.empty_cells += 1;
                for b in &bands {
                    assert_eq!(b[i], nodata, "{name}: empty cell ({cx}, {cy})");
                }
                continue;
            }
            for (k, b) in bands.iter().enumerate().skip(1) {
                let v = b[i];
                let max = if k % 2 == 1 { 100.0 } else { 1.0 };
                assert!(
                    v == nodata || (0.0..=max).contains(&v),
                    "{name} band {k}: {v}"
                );
            }
            let lo = block.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = block.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let hv = bands[0][i];
            assert!(hv == nodata || hv.abs() <= range, "{name}: hv {hv}");
            if hi - lo >= 2.0 && hv != nodata {
                c.tree_cells += 1;
                hv_ok += usize::from(hv >= 0.0);
            }
        }
    }
    assert!(c.tree_cells > 0, "{name}: no tree cell");
    assert!(
        hv_ok as f64 >= tree_share * c.tree_cells as f64,
        "{name}: Hv ≥ 0 in only {hv_ok} of {} tree cells",
        c.tree_cells
    );
    c
}

const SCALED: &[&str] = &["--sigma", "2", "--cell", "5"];

#[test]
fn float32_lidar_dsm_without_nodata() {
    // pycrown DSM, 1 m: b = 5.
    let c = process("pycrown_dsm_f32.tif", SCALED, 5);
    assert_eq!(c.empty_cells, 0);
}

#[test]
fn float32_chm_with_declared_but_unused_nodata() {
    let c = process("pycrown_chm_f32_nodata0.tif", SCALED, 5);
    assert_eq!(c.empty_cells, 0);
}

#[test]
fn int16_dsm_with_scale() {
    // Decimetres with scale 0.1: the same terrain as the Float32 file, in metres.
    process("pycrown_dsm_i16_dm.tif", SCALED, 5);
    let a = input_values(&data("pycrown_dsm_i16_dm.tif")).0;
    let b = input_values(&data("pycrown_dsm_f32.tif")).0;
    assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= 0.051));
}

#[test]
fn float64_uav_chm_with_sentinel_nodata() {
    // −1.7e308 on 6814 of 62566 pixels, 0.5 m: b = 10.
    let c = process("kootenay_chm_f64_sentinel.tif", SCALED, 10);
    assert!(c.empty_cells > 0, "sentinel areas become nodata cells");
    process("chmdemo_f64_sentinel.tif", SCALED, 20);
}

#[test]
fn uint16_chm_with_scale_and_nodata() {
    let c = process("kootenay_chm_u16_cm.tif", SCALED, 10);
    let f64_run = process("kootenay_chm_f64_sentinel.tif", SCALED, 10);
    assert_eq!(c.empty_cells, f64_run.empty_cells);
}

#[test]
fn float32_chm_with_nan_nodata() {
    // 0.25 m: b = 20; 34986 of 90000 pixels NaN.
    let c = process("chmtest_f32_nan_crop.tif", SCALED, 20);
    assert!(c.empty_cells > 0, "NaN areas become nodata cells");
}

#[test]
fn cell_that_is_not_a_whole_number_of_pixels_is_rounded() {
    // 0.5 m cells on 0.3 m pixels: b = round(1.67) = 2 pixels, so 0.6 m cells.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("det.tif");
    let o = ok(&[
        "detectability",
        // Forestry rasters, decimetres per pixel: the method is run on them anyway.
        "--allow-coarse-gsd",
        data("mixedconifer_dsm_0p3.tif").to_str().unwrap(),
        "--sigma",
        "1",
        "--cell",
        "0.5",
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("0.6 m") && err.contains("round"),
        "the rounding is said: {err}"
    );
    let ds = Dataset::open(&out).unwrap();
    assert_eq!(ds.metadata_item("CELL_PX", "").as_deref(), Some("2"));
    assert_eq!(ds.metadata_item("CELL_M", "").as_deref(), Some("0.5"));
    assert_eq!(
        ds.metadata_item("CELL_EFFECTIVE_M", "").as_deref(),
        Some("0.6")
    );
    assert!(ds
        .metadata_item("CELL_RULE", "")
        .unwrap()
        .contains("round(CELL_M / pixel size)"));
    assert!((ds.geo_transform().unwrap()[1] - 0.6).abs() < 1e-12);
    // 0.6 m cells on 10–30 m crowns: many lie on a flank.
    process_with(
        "mixedconifer_dsm_0p3.tif",
        &["--sigma", "1", "--cell", "0.5"],
        2,
        0.75,
    );
}

#[test]
fn int16_without_crs_is_refused_with_how_to_assign_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("det.tif");
    let err = fails(&[
        "detectability",
        // Forestry rasters, decimetres per pixel: the method is run on them anyway.
        "--allow-coarse-gsd",
        data("topography_i16_nocrs.tif").to_str().unwrap(),
        "--sigma",
        "2",
        "--cell",
        "5",
        "-o",
        out.to_str().unwrap(),
    ]);
    for needle in [
        "topography_i16_nocrs.tif",
        "no coordinate reference system",
        "gdal_edit.py -a_srs",
        "gdal_translate -a_srs",
    ] {
        assert!(err.contains(needle), "{needle:?} in {err}");
    }
    assert!(!err.contains("-a_ullr"), "the geotransform is there: {err}");
    assert!(listing(dir.path()).is_empty());
}

#[test]
fn rotated_and_non_square_real_rasters_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("det.tif");
    for (name, needles) in [
        ("pycrown_dsm_rotated.vrt", ["rotated", "gdalwarp"]),
        ("pycrown_dsm_nonsquare.vrt", ["not square", "-tr"]),
    ] {
        let err = fails(&[
            "detectability",
            // Forestry rasters, decimetres per pixel: the method is run on them anyway.
            "--allow-coarse-gsd",
            data(name).to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
        assert!(err.contains(name), "{err}");
        for n in needles {
            assert!(err.contains(n), "{n:?} in {err}");
        }
        assert!(listing(dir.path()).is_empty());
    }
}

/// A refused DSM exits with 1 every time, not now and then with a signal. The run ends
/// while the input's hashing thread may still be inside GDAL; before the thread was
/// joined on the way out, about one run in ten died of SIGSEGV in GDAL's static
/// destructors, which 40 runs catch with a probability of about 98 % (1 − 0.9⁴⁰). With
/// the join, no run can.
#[test]
fn a_refused_dsm_exits_with_1_every_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("det.tif");
    let dsm = data("pycrown_dsm_rotated.vrt");
    for _ in 0..40 {
        fails(&[
            "detectability",
            // Forestry rasters, decimetres per pixel: the method is run on them anyway.
            "--allow-coarse-gsd",
            dsm.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
        ]);
    }
    assert!(listing(dir.path()).is_empty());
}

/// The reader's direct path (`read_window_into`, straight into the caller's buffer for
/// Float32 in metres) gives `read_window`'s bits on every real raster it opens, and both
/// agree with an independent read through GDAL (nodata, NaN and infinities as NaN).
#[test]
fn the_direct_read_gives_the_copying_reads_bits() {
    use clearsight::io::raster::DsmReader;
    use clearsight::terrain::RowSource;
    clearsight::io::init_gdal();
    let mut f32_seen = 0;
    for name in [
        "chmdemo_f64_sentinel.tif",
        "chmtest_f32_nan_crop.tif",
        "kootenay_chm_f64_sentinel.tif",
        "kootenay_chm_u16_cm.tif",
        "mixedconifer_dsm_0p3.tif",
        "pycrown_chm_f32_nodata0.tif",
        "pycrown_dsm_f32.tif",
        "pycrown_dsm_i16_dm.tif",
    ] {
        let path = data(name);
        let mut reader = DsmReader::open(&path, 1).unwrap();
        let (w, h) = reader.size();
        let band_type = Dataset::open(&path)
            .unwrap()
            .rasterband(1)
            .unwrap()
            .band_type();
        f32_seen += usize::from(band_type == gdal::raster::GdalDataType::Float32);
        let (want, ..) = input_values(&path);
        // The whole raster, and a window off the origin that ends inside it.
        for (rows, cols) in [((0, h), (0, w)), ((h / 3, h - 1), (w / 4, w / 2 + 1))] {
            let copied = reader.read_window(rows, cols).unwrap();
            let mut direct = vec![0.0f32; (rows.1 - rows.0) * (cols.1 - cols.0)];
            reader.read_window_into(rows, cols, &mut direct).unwrap();
            let same = copied
                .iter()
                .zip(&direct)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{name}: rows {rows:?} cols {cols:?}");
            for (k, v) in direct.iter().enumerate() {
                let (y, x) = (
                    rows.0 + k / (cols.1 - cols.0),
                    cols.0 + k % (cols.1 - cols.0),
                );
                let g = want[y * w + x];
                assert!(
                    (v.is_nan() && g.is_nan()) || (*v as f64 - g).abs() <= 1e-6 * g.abs().max(1.0),
                    "{name} ({x}, {y}): {v} vs GDAL's {g}"
                );
            }
        }
    }
    assert!(
        f32_seen >= 3,
        "the Float32 path was exercised on {f32_seen} rasters"
    );
}
