//! Issue 30, item 5: heights implausible for their unit are refused. The demo site's DSM
//! written in centimetres with no unit tag reads as metres 100 × too tall; every command
//! that reads a DSM refuses it, naming the file, the likely unit and the fix, and leaves
//! nothing behind; with `--z-unit cm` it gives the metre DSM's figures. A real canopy
//! raster at a coarse GSD, whose heights are metres tall, is not refused.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use gdal::Dataset;
use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn sample(name: &str) -> PathBuf {
    root().join("samples/demo-site").join(name)
}

/// The demo DSM × 100 (centimetres), with no unit tag, its nodata kept. Float64: a
/// Float32 height × 100 is exact there, and × 0.01 rounds back to the same Float32, so
/// the twin read in centimetres is the metre DSM to the bit.
fn centimetre_twin(dir: &Path) -> PathBuf {
    let ds = Dataset::open(sample("dsm.tif")).unwrap();
    let (w, h) = ds.raster_size();
    let band = ds.rasterband(1).unwrap();
    let nodata = band.no_data_value();
    assert_eq!(band.unit(), "", "the sample carries no unit tag");
    let data: Vec<f64> = band
        .read_as::<f32>((0, 0), (w, h), (w, h), None)
        .unwrap()
        .data()
        .iter()
        .map(|&v| v as f64)
        .map(|v| if Some(v) == nodata { v } else { v * 100.0 })
        .collect();
    let out = dir.join("dsm_cm.tif");
    let driver = gdal::DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut cm = driver
        .create_with_band_type::<f64, _>(&out, w, h, 1)
        .unwrap();
    cm.set_geo_transform(&ds.geo_transform().unwrap()).unwrap();
    cm.set_projection(&ds.projection()).unwrap();
    {
        let mut b = cm.rasterband(1).unwrap();
        b.set_no_data_value(nodata).unwrap();
        b.write((0, 0), (w, h), &mut gdal::raster::Buffer::new((w, h), data))
            .unwrap();
    }
    drop(cm);
    assert_eq!(
        Dataset::open(&out).unwrap().rasterband(1).unwrap().unit(),
        ""
    );
    out
}

fn report(dsm: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut a: Vec<String> = vec!["report".into(), "-q".into()];
    for (flag, p) in [
        ("--dsm", dsm.to_path_buf()),
        ("--detections", sample("detections.geojson")),
        ("--zones", sample("zones.geojson")),
        ("--model", root().join("samples/recall-model.toml")),
        ("-o", out.to_path_buf()),
    ] {
        a.push(flag.into());
        a.push(s(&p).into());
    }
    a.extend(extra.iter().map(|e| e.to_string()));
    a
}

fn refs(a: &[String]) -> Vec<&str> {
    a.iter().map(String::as_str).collect()
}

fn json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// Every number under `a` equals the one at the same place under `b`, to `rel`.
fn same_numbers(a: &Value, b: &Value, rel: f64, at: &str) -> usize {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!(
                (x - y).abs() <= rel * x.abs().max(y.abs()) + 1e-12,
                "{at}: {x} against {y}"
            );
            1
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            x.iter()
                .zip(y)
                .enumerate()
                .map(|(i, (x, y))| same_numbers(x, y, rel, &format!("{at}[{i}]")))
                .sum()
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}"
            );
            x.iter()
                .map(|(k, v)| same_numbers(v, &y[k], rel, &format!("{at}.{k}")))
                .sum()
        }
        (x, y) => {
            assert_eq!(x, y, "{at}");
            0
        }
    }
}

#[test]
fn a_centimetre_dsm_without_a_unit_tag_is_refused_and_read_with_z_unit_cm() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cm = centimetre_twin(d);
    // report: refused, naming the file, the figures, the likely unit and the fix.
    let out = d.join("rep_cm");
    let e = fails(&refs(&report(&cm, &out, &[])));
    for want in [
        "dsm_cm.tif",
        "implausible",
        "most likely in cm",
        "--z-unit cm",
        "gdal_edit.py -units cm",
    ] {
        assert!(e.contains(want), "{want}: {e}");
    }
    let left: Vec<_> = std::fs::read_dir(&out)
        .map(|r| r.flatten().map(|e| e.path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "left behind: {left:?}");
    // With --z-unit cm: the metre DSM's figures, zone by zone.
    let metre = d.join("rep_m");
    ok(&refs(&report(&sample("dsm.tif"), &metre, &[])));
    ok(&refs(&report(&cm, &out, &["--z-unit", "cm"])));
    let (a, b) = (
        json(&metre.join("summary.json")),
        json(&out.join("summary.json")),
    );
    let n = same_numbers(&a["zones"], &b["zones"], 0.0, "zones")
        + same_numbers(&a["site_figures"], &b["site_figures"], 0.0, "site_figures");
    assert!(n > 100, "only {n} numbers compared");
    // The figures are those of a site with vegetation of centimetres: the metre read's
    // mean detectability is not the collapsed one (issue 30: 17.5 % read as metres).
    let site = a["zones"][0]["estimate"]["mean_detectability"]
        .as_f64()
        .unwrap();
    assert!(site > 0.3, "{site}");

    // detectability: refused with no raster or manifest; accepted with --z-unit cm, its
    // bands those of the metre DSM.
    let tif = d.join("det_cm.tif");
    let e = fails(&["detectability", "-q", s(&cm), "-o", s(&tif)]);
    assert!(e.contains("--z-unit cm") && e.contains("dsm_cm.tif"), "{e}");
    assert!(!tif.exists() && !d.join("det_cm.tif.manifest.json").exists());
    ok(&[
        "detectability",
        "-q",
        s(&cm),
        "--z-unit",
        "cm",
        "-o",
        s(&tif),
    ]);
    let mtif = d.join("det_m.tif");
    ok(&["detectability", "-q", s(&sample("dsm.tif")), "-o", s(&mtif)]);
    let (bm, bc) = (read_bands(&mtif), read_bands(&tif));
    assert_eq!(bm.len(), bc.len());
    for (k, (x, y)) in bm.iter().zip(&bc).enumerate() {
        let worst = x
            .iter()
            .zip(y)
            .map(|(p, q)| (p - q).abs())
            .fold(0.0, f64::max);
        assert_eq!(worst, 0.0, "band {k}");
    }
    let manifest = std::fs::read_to_string(d.join("det_cm.tif.manifest.json")).unwrap();
    assert!(manifest.contains("\"z_unit\": \"cm\""), "{manifest}");

    // forecast: refused likewise, and read with --z-unit cm.
    let fc = d.join("fc");
    let forecast = |extra: &[&str]| {
        let mut a = vec![
            "forecast",
            "-q",
            s(&cm),
            "--growth",
            "1cm/day",
            "--days",
            "7",
            "-o",
            s(&fc),
        ];
        a.extend_from_slice(extra);
        a.into_iter().map(String::from).collect::<Vec<_>>()
    };
    let e = fails(&refs(&forecast(&[])));
    assert!(e.contains("--z-unit cm"), "{e}");
    assert!(!fc.join("summary.json").exists() && !fc.join("forecast.tif").exists());
    ok(&refs(&forecast(&["--z-unit", "cm"])));
    // A bad unit is refused by name.
    // A unit it does not know is a usage error, named.
    let o = clearsight(&["detectability", s(&cm), "--z-unit", "inch", "-o", s(&tif)]);
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(
        e.contains("'inch'") && e.contains("m, cm, mm, ft or us-ft"),
        "{e}"
    );
}

/// A real UAV canopy height model at 0.25 m (ForestTools' test CHM, metres): its cells'
/// Hv runs to metres, past both limits, yet at a coarse GSD heights say nothing of their
/// unit, and it is read as it is.
#[test]
fn a_real_canopy_raster_at_a_coarse_gsd_is_not_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("chm.tif");
    ok(&[
        "detectability",
        "--allow-coarse-gsd",
        "-q",
        s(&root().join("tests/data/chmtest_f32_nan_crop.tif")),
        "--sigma",
        "0.5",
        "--cell",
        "1",
        "-o",
        s(&out),
    ]);
    let mut hv: Vec<f64> = read_bands(&out)[0]
        .iter()
        .copied()
        .filter(|v| v.is_finite() && *v > -9000.0)
        .collect();
    hv.sort_by(f64::total_cmp);
    let q = |p: f64| hv[((p * (hv.len() - 1) as f64).round()) as usize];
    assert!(
        q(0.5) > clearsight::terrain::plausible::MEDIAN_LIMIT_M
            && q(0.99) > clearsight::terrain::plausible::P99_LIMIT_M,
        "median {} p99 {}: the raster no longer tests the GSD rule",
        q(0.5),
        q(0.99)
    );
}
