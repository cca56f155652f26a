//! Bad input to `clearsight detectability`: a clear error naming the file and the fix,
//! exit code 1, no panic, and no output (not even a partial file) left behind.

mod common;

use std::path::Path;

use common::*;
use gdal::spatial_ref::SpatialRef;

const GT: [f64; 6] = [500_000.0, 0.01, 0.0, 5_600_000.0, 0.0, -0.01];

fn flat(w: usize, h: usize) -> Vec<f32> {
    (0..w * h).map(|i| 100.0 + (i % 7) as f32 * 0.01).collect()
}

/// Runs detectability on `dsm` with extra args; asserts failure, that stderr holds every
/// `needle`, and that the output folder holds nothing but the inputs.
fn refuse(dir: &Path, dsm: &Path, extra: &[&str], needles: &[&str]) {
    let before = listing(dir);
    let out = dir.join("out.tif");
    let mut args = vec![
        "detectability",
        dsm.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let err = fails(&args);
    for n in needles {
        assert!(err.contains(n), "stderr should mention {n:?}:\n{err}");
    }
    assert_eq!(listing(dir), before, "no output may be left:\n{err}");
}

#[test]
fn missing_file() {
    let dir = tempfile::tempdir().unwrap();
    refuse(
        dir.path(),
        &dir.path().join("nope.tif"),
        &[],
        &["nope.tif", "no such file"],
    );
}

#[test]
fn not_a_raster() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("notes.tif");
    std::fs::write(&p, "this is not a raster").unwrap();
    refuse(
        dir.path(),
        &p,
        &[],
        &["notes.tif", "cannot open as a raster"],
    );
}

#[test]
fn no_georeference() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bare.tif");
    write_f32(&p, 20, 20, flat(20, 20), None, None, None);
    refuse(
        dir.path(),
        &p,
        &[],
        &["bare.tif", "no geotransform", "assign one"],
    );
    let q = dir.path().join("nocrs.tif");
    write_f32(&q, 20, 20, flat(20, 20), Some(GT), None, None);
    refuse(
        dir.path(),
        &q,
        &[],
        &["nocrs.tif", "no coordinate reference system"],
    );
}

#[test]
fn geographic_crs_is_refused_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("wgs84.tif");
    let wkt = SpatialRef::from_epsg(4326).unwrap().to_wkt().unwrap();
    write_f32(
        &p,
        20,
        20,
        flat(20, 20),
        Some([30.0, 1e-7, 0.0, 50.0, 0.0, -1e-7]),
        Some(&wkt),
        None,
    );
    refuse(
        dir.path(),
        &p,
        &[],
        &["wgs84.tif", "geographic", "gdalwarp"],
    );
}

#[test]
fn rotated_and_non_square_rasters_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("rot.tif");
    write_f32(
        &p,
        20,
        20,
        flat(20, 20),
        Some([500_000.0, 0.01, 0.001, 5_600_000.0, 0.001, -0.01]),
        Some(&utm36()),
        None,
    );
    refuse(dir.path(), &p, &[], &["rot.tif", "rotated"]);
    let q = dir.path().join("rect.tif");
    write_f32(
        &q,
        20,
        20,
        flat(20, 20),
        Some([500_000.0, 0.01, 0.0, 5_600_000.0, 0.0, -0.02]),
        Some(&utm36()),
        None,
    );
    refuse(dir.path(), &q, &[], &["rect.tif", "not square"]);
}

#[test]
fn all_nodata_dsm() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("empty.tif");
    write_f32(
        &p,
        80,
        80,
        vec![-9999.0; 6400],
        Some(GT),
        Some(&utm36()),
        Some(-9999.0),
    );
    refuse(
        dir.path(),
        &p,
        &["--sigma", "2cm", "--cell", "10cm"],
        &["empty.tif", "no cell", "nodata"],
    );
    let q = dir.path().join("nan.tif");
    write_f32(
        &q,
        80,
        80,
        vec![f32::NAN; 6400],
        Some(GT),
        Some(&utm36()),
        None,
    );
    refuse(
        dir.path(),
        &q,
        &["--sigma", "2cm", "--cell", "10cm"],
        &["nan.tif", "no cell"],
    );
}

#[test]
fn bad_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dsm.tif");
    write_f32(&p, 60, 60, flat(60, 60), Some(GT), Some(&utm36()), None);
    refuse(
        dir.path(),
        &p,
        &["--object-height", "0"],
        &["--object-height", "positive"],
    );
    refuse(
        dir.path(),
        &p,
        &["--object-height", "-2cm"],
        &["--object-height", "positive"],
    );
    refuse(
        dir.path(),
        &p,
        &["--sigma", "5mm"],
        &["--sigma", "at least one pixel"],
    );
    refuse(
        dir.path(),
        &p,
        &["--cell", "0.001"],
        &["--cell", "at least one pixel"],
    );
    refuse(dir.path(), &p, &["--quantile", "1.5"], &["--quantile"]);
    refuse(dir.path(), &p, &["--band", "2"], &["--band", "1 band"]);
    // clap rejects what is not a length at all (exit code 2, with the reason).
    let out = clearsight(&[
        "detectability",
        p.to_str().unwrap(),
        "-o",
        "x.tif",
        "--sigma",
        "3in",
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown unit 'in'"));
}

#[test]
fn malformed_model_file_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dsm.tif");
    write_f32(&p, 60, 60, flat(60, 60), Some(GT), Some(&utm36()), None);
    let m = dir.path().join("model.toml");
    std::fs::write(
        &m,
        "[[class]]\nname = \"PFM-1\"\nheight = \"2cm\"\nk = -0.13\nxo = 35.8\n",
    )
    .unwrap();
    refuse(
        dir.path(),
        &p,
        &[
            "--model",
            m.to_str().unwrap(),
            "--sigma",
            "2cm",
            "--cell",
            "10cm",
        ],
        &["model.toml", "xo"],
    );
    std::fs::write(
        &m,
        "[[class]]\nname = \"PFM-1\"\nheight = \"two cm\"\nk = -0.13\nx0 = 35.8\n",
    )
    .unwrap();
    refuse(
        dir.path(),
        &p,
        &["--model", m.to_str().unwrap()],
        &["model.toml", "class[1].height"],
    );
    refuse(
        dir.path(),
        &p,
        &["--model", dir.path().join("none.toml").to_str().unwrap()],
        &["none.toml"],
    );
}

#[test]
fn output_over_the_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("dsm.tif");
    write_f32(&p, 60, 60, flat(60, 60), Some(GT), Some(&utm36()), None);
    let before = std::fs::read(&p).unwrap();
    let err = fails(&[
        "detectability",
        p.to_str().unwrap(),
        "-o",
        p.to_str().unwrap(),
    ]);
    assert!(err.contains("over the input"), "{err}");
    assert_eq!(std::fs::read(&p).unwrap(), before);
}
