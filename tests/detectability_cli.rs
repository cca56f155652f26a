//! `clearsight detectability` end to end: real GeoTIFFs through GDAL, compared with an
//! independent direct computation; georeferencing; strip independence; bad input.

mod common;

use common::*;
use gdal::{Dataset, Metadata};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const GT: [f64; 6] = [500_000.0, 0.01, 0.0, 5_600_000.0, 0.0, -0.01];

fn reflect(i: isize, n: usize) -> usize {
    let n = n as isize;
    let m = i.rem_euclid(2 * n);
    (if m < n { m } else { 2 * n - 1 - m }) as usize
}

/// Direct 2-D truncated-kernel normalized convolution high-pass (NaN = nodata).
fn direct_veg(dsm: &[f32], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    let r = (4.0 * sigma + 0.5) as isize;
    let g = |d: isize| (-0.5 * (d as f64 / sigma).powi(2)).exp();
    let mut out = vec![f64::NAN; w * h];
    for y in 0..h {
        for x in 0..w {
            let c = dsm[y * w + x];
            if c.is_nan() {
                continue;
            }
            let (mut sv, mut sm) = (0.0, 0.0);
            for dy in -r..=r {
                for dx in -r..=r {
                    let v = dsm[reflect(y as isize + dy, h) * w + reflect(x as isize + dx, w)];
                    if !v.is_nan() {
                        sv += g(dy) * g(dx) * v as f64;
                        sm += g(dy) * g(dx);
                    }
                }
            }
            out[y * w + x] = c as f64 - sv / sm;
        }
    }
    out
}

fn synthetic_dsm(w: usize, h: usize, seed: u64) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..w * h)
        .map(|i| {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            if (x as usize / 5 + y as usize / 3) % 11 == 0 {
                f32::NAN
            } else {
                (210.0 + 0.002 * x - 0.001 * y + 0.12 * rng.random::<f64>().powi(3)) as f32
            }
        })
        .collect()
}

#[test]
fn output_matches_direct_computation_through_gdal() {
    let dir = tempfile::tempdir().unwrap();
    let (w, h) = (57, 43);
    let dsm = synthetic_dsm(w, h, 5);
    // Nodata written as a sentinel, as Pix4D and Agisoft do.
    let stored: Vec<f32> = dsm
        .iter()
        .map(|v| if v.is_nan() { -32767.0 } else { *v })
        .collect();
    let path = dir.path().join("dsm.tif");
    write_f32(
        &path,
        w,
        h,
        stored,
        Some(GT),
        Some(&utm36()),
        Some(-32767.0),
    );
    let out = dir.path().join("det.tif");
    ok(&[
        "detectability",
        path.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--sigma",
        "3cm",
        "--cell",
        "10cm",
        "--object-height",
        "2cm",
        "--object-height",
        "50mm",
        "-q",
    ]);

    let veg = direct_veg(&dsm, w, h, 3.0);
    let bands = read_bands(&out);
    assert_eq!(bands.len(), 5);
    let (cw, ch) = (w.div_ceil(10), h.div_ceil(10));
    for cy in 0..ch {
        for cx in 0..cw {
            let mut vals: Vec<f64> = (cy * 10..((cy + 1) * 10).min(h))
                .flat_map(|y| (cx * 10..((cx + 1) * 10).min(w)).map(move |x| (y, x)))
                .map(|(y, x)| veg[y * w + x])
                .filter(|v| !v.is_nan())
                .collect();
            let i = cy * cw + cx;
            if vals.len() < 50 {
                assert_eq!(
                    bands[0][i],
                    -9999.0,
                    "cell {cx},{cy} with {} valid must be nodata",
                    vals.len()
                );
                continue;
            }
            vals.sort_by(f64::total_cmp);
            let p = 0.99 * (vals.len() - 1) as f64;
            let k = p.floor() as usize;
            let hv = vals[k] + (p - k as f64) * (vals[(k + 1).min(vals.len() - 1)] - vals[k]);
            assert!(
                (bands[0][i] - hv).abs() <= 1e-4,
                "Hv cell {cx},{cy}: {} vs {hv}",
                bands[0][i]
            );
            for (b, ho) in [(1, 0.02), (3, 0.05)] {
                let cover =
                    100.0 * vals.iter().filter(|&&v| v > ho).count() as f64 / vals.len() as f64;
                assert!(
                    (bands[b][i] - cover).abs() < 1e-3,
                    "Fcover {ho} cell {cx},{cy}: {} vs {cover}",
                    bands[b][i]
                );
                let det = 1.0 - 1.0 / (1.0 + (-0.132379 * (bands[b][i] - 35.80863)).exp());
                assert!((bands[b + 1][i] - det).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn georeferencing_bands_and_metadata_read_back() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    ok(&[
        "simulate",
        "--seed",
        "3",
        "--size-m",
        "6",
        "--gsd",
        "0.02",
        "-o",
        site.to_str().unwrap(),
        "-q",
    ]);
    let out = dir.path().join("det.tif");
    let veg = dir.path().join("veg.tif");
    let dsm = site.join("dsm.tif");
    ok(&[
        "detectability",
        dsm.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--vegetation-height",
        veg.to_str().unwrap(),
        "-q",
    ]);

    let src = Dataset::open(&dsm).unwrap();
    let ds = Dataset::open(&out).unwrap();
    let gt = ds.geo_transform().unwrap();
    let sgt = src.geo_transform().unwrap();
    assert_eq!(
        (gt[0], gt[3]),
        (sgt[0], sgt[3]),
        "aligned to the DSM's origin"
    );
    assert!((gt[1] - 0.5).abs() < 1e-12 && (gt[5] + 0.5).abs() < 1e-12);
    assert_eq!(ds.raster_size(), (12, 12));
    assert_eq!(ds.spatial_ref().unwrap(), src.spatial_ref().unwrap());
    assert_eq!(ds.spatial_ref().unwrap().auth_code().unwrap(), 32636);
    let names: Vec<String> = (1..=ds.raster_count())
        .map(|i| ds.rasterband(i).unwrap().description().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "hv_m",
            "fcover_pct_2cm",
            "detectability_2cm",
            "fcover_pct_4cm",
            "detectability_4cm",
            "fcover_pct_6cm",
            "detectability_6cm",
            "fcover_pct_8cm",
            "detectability_8cm"
        ]
    );
    for i in 1..=ds.raster_count() {
        assert_eq!(ds.rasterband(i).unwrap().no_data_value(), Some(-9999.0));
    }
    assert_eq!(
        ds.metadata_item("CLEARSIGHT_VERSION", "").as_deref(),
        Some(env!("CARGO_PKG_VERSION"))
    );
    assert_eq!(ds.metadata_item("SIGMA_M", "").as_deref(), Some("0.125"));
    assert_eq!(ds.metadata_item("CELL_PX", "").as_deref(), Some("25"));
    assert_eq!(
        ds.metadata_item("COMPRESSION", "IMAGE_STRUCTURE")
            .as_deref(),
        Some("DEFLATE")
    );
    // Tiled, in square tiles of 256 px or of the raster's size rounded up to 16.
    let (w, h) = ds.raster_size();
    let side = w.max(h).next_multiple_of(16).min(256);
    assert_eq!(
        ds.rasterband(1).unwrap().block_size(),
        (side, side),
        "tiled"
    );
    assert_eq!(
        ds.rasterband(3)
            .unwrap()
            .metadata_item("CLASS", "")
            .as_deref(),
        Some("Ho=2cm")
    );
    let v = Dataset::open(&veg).unwrap();
    assert_eq!(v.raster_size(), src.raster_size());
    assert_eq!(v.geo_transform().unwrap(), sgt);
    // Detectability lies in 0–1, Fcover in 0–100, wherever there is data.
    let bands = read_bands(&out);
    for (b, hi) in [(1, 100.0), (2, 1.0)] {
        assert!(bands[b]
            .iter()
            .filter(|&&v| v != -9999.0)
            .all(|&v| (0.0..=hi).contains(&v)));
    }
}

#[test]
fn strip_height_does_not_change_the_output() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    ok(&[
        "simulate",
        "--seed",
        "9",
        "--size-m",
        "5",
        "--gsd",
        "0.01",
        "-o",
        site.to_str().unwrap(),
        "-q",
    ]);
    let dsm = site.join("dsm.tif");
    let run = |strip: &str| {
        let out = dir.path().join(format!("det-{strip}.tif"));
        let veg = dir.path().join(format!("veg-{strip}.tif"));
        ok(&[
            "detectability",
            dsm.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--vegetation-height",
            veg.to_str().unwrap(),
            "--strip-cells",
            strip,
            "-q",
        ]);
        (read_bands(&out), read_bands(&veg))
    };
    let whole = run("100000");
    for strip in ["1", "7", "64"] {
        let got = run(strip);
        assert!(
            got == whole,
            "strip of {strip} cell rows differs from the whole raster"
        );
    }
}

#[test]
fn model_file_sets_the_bands() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    ok(&[
        "simulate",
        "--seed",
        "2",
        "--size-m",
        "4",
        "--gsd",
        "0.02",
        "-o",
        site.to_str().unwrap(),
        "-q",
    ]);
    let out = dir.path().join("det.tif");
    let model = root().join("samples/recall-model.toml");
    ok(&[
        "detectability",
        site.join("dsm.tif").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        "-q",
    ]);
    let ds = Dataset::open(&out).unwrap();
    assert_eq!(ds.raster_count(), 9);
    let b = ds.rasterband(6).unwrap();
    assert_eq!(b.description().unwrap(), "fcover_pct_5.4cm");
    assert_eq!(b.metadata_item("CLASS", "").as_deref(), Some("PMN-2"));
    assert_eq!(
        b.metadata_item("RECALL_K", "").as_deref(),
        Some("-0.132379")
    );
}

#[test]
fn simulator_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let make = |name: &str, seed: &str| {
        let d = dir.path().join(name);
        ok(&[
            "simulate",
            "--seed",
            seed,
            "--size-m",
            "8",
            "--gsd",
            "0.02",
            "-o",
            d.to_str().unwrap(),
            "-q",
        ]);
        d
    };
    let (a, b, c) = (make("a", "5"), make("b", "5"), make("c", "6"));
    assert_eq!(
        listing(&a),
        [
            "detections.geojson",
            "dsm.qml",
            "dsm.tif",
            "manifest.json",
            "truth.geojson",
            "zones.geojson"
        ]
    );
    for f in ["truth.geojson", "detections.geojson", "zones.geojson"] {
        assert_eq!(
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
            "{f}"
        );
    }
    assert_ne!(
        std::fs::read(a.join("truth.geojson")).unwrap(),
        std::fs::read(c.join("truth.geojson")).unwrap()
    );
    assert_eq!(
        read_bands(&a.join("dsm.tif")),
        read_bands(&b.join("dsm.tif"))
    );
    // Truth carries class and height for every mine; detections carry class and score.
    let truth: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.join("truth.geojson")).unwrap()).unwrap();
    let feats = truth["features"].as_array().unwrap();
    assert!(feats.len() >= 5);
    for f in feats {
        assert!(
            f["properties"]["class"].is_string()
                && f["properties"]["height_m"].as_f64().unwrap() >= 0.02
        );
        let lon = f["geometry"]["coordinates"][0].as_f64().unwrap();
        assert!((29.0..36.0).contains(&lon), "WGS84 longitude, got {lon}");
    }
}

/// `--timings` prints every stage once, with thread seconds and ns per DSM pixel that
/// agree, and time in the stages every run goes through.
#[test]
fn timings_name_every_stage_with_consistent_figures() {
    let dir = tempfile::tempdir().unwrap();
    let site = small_site(dir.path(), 5, 12, "0.01");
    let out = dir.path().join("det.tif");
    let run = ok(&[
        "-q",
        "detectability",
        site.join("dsm.tif").to_str().unwrap(),
        "--object-height",
        "4cm",
        "--timings",
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    let px = 1200.0 * 1200.0;
    assert!(err.contains("(1200 × 1200 px"), "{err}");
    for stage in [
        "decode",
        "blur rows",
        "blur columns",
        "quantile",
        "cover counts",
        "write",
        "hash",
    ] {
        let lines: Vec<&str> = err
            .lines()
            .filter(|l| l.starts_with(stage) && l[stage.len()..].starts_with("  "))
            .collect();
        assert_eq!(lines.len(), 1, "{stage}: {err}");
        let nums: Vec<f64> = lines[0][stage.len()..]
            .split_whitespace()
            .map(|v| v.parse().unwrap())
            .collect();
        let (secs, ns) = (nums[0], nums[1]);
        assert!(
            (secs * 1e9 / px - ns).abs() <= 0.05 + 5e5 / px,
            "{stage}: {secs} s vs {ns} ns/px"
        );
        if ["decode", "blur rows", "blur columns", "quantile", "hash"].contains(&stage) {
            assert!(secs > 0.0, "{stage} took no time: {err}");
        }
    }
}
