//! One quantity, one value everywhere: each zone's figures of what remains are the same
//! in summary.json, zones.geojson, report.gpkg and the page a browser shows, and the
//! site's are the sum of its zones' and of the ground outside them.

mod common;

use std::collections::HashMap;
use std::path::Path;

use gdal::vector::LayerAccess;
use gdal::{Dataset, Metadata};
use serde_json::Value;

fn json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap()).unwrap()
}

/// The report of the shipped sample site, as the README's quick start makes it.
fn sample_report(out: &Path, extra: &[&str]) {
    let s = |n: &str| {
        common::root()
            .join("samples/demo-site")
            .join(n)
            .to_string_lossy()
            .into_owned()
    };
    let model = common::root().join("samples/recall-model.toml");
    let (dsm, labels, images, zones, truth) = (
        s("dsm.tif"),
        s("tiles/labels"),
        s("tiles/images"),
        s("zones.geojson"),
        s("truth.geojson"),
    );
    let mut args = vec![
        "report",
        "-q",
        "--dsm",
        &dsm,
        "--yolo",
        &labels,
        "--images",
        &images,
        "--zones",
        &zones,
        "--truth",
        &truth,
        "--model",
        model.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    common::ok(&args);
}

/// `(expected, lo, hi, p_any, per_ha)` of one zone.
type Figures = (f64, u64, u64, f64, f64);

fn from_summary(z: &Value) -> Figures {
    let r = &z["estimate"]["remaining"];
    (
        r["expected"].as_f64().unwrap(),
        r["interval_95"][0].as_u64().unwrap(),
        r["interval_95"][1].as_u64().unwrap(),
        r["p_any"].as_f64().unwrap(),
        r["expected_per_ha"].as_f64().unwrap(),
    )
}

fn check(out: &Path) {
    let summary = json(&out.join("summary.json"));
    let zones = summary["zones"].as_array().unwrap();
    let by_id: HashMap<String, Figures> = zones
        .iter()
        .map(|z| (z["id"].as_str().unwrap().to_string(), from_summary(z)))
        .collect();

    // The site is the sum of its zones and the ground outside them.
    let outside = &summary["outside_zones"];
    assert!(
        outside.is_object(),
        "the sample's zones leave ground outside them"
    );
    let sum: f64 = by_id.values().map(|f| f.0).sum::<f64>() + from_summary(outside).0;
    let site = from_summary(&summary["site_figures"]);
    assert!(
        (site.0 - sum).abs() < 1e-9 * sum,
        "site {} ≠ Σ {sum}",
        site.0
    );
    assert!(outside["estimate"]["n_found"].as_u64().unwrap() > 0);

    // zones.geojson carries the same numbers.
    let geo = json(&out.join("zones.geojson"));
    for f in geo["features"].as_array().unwrap() {
        let p = &f["properties"];
        let want = by_id[p["id"].as_str().unwrap()];
        let got = (
            p["remaining_expected"].as_f64().unwrap(),
            p["remaining_lo_95"].as_u64().unwrap(),
            p["remaining_hi_95"].as_u64().unwrap(),
            p["remaining_p_any"].as_f64().unwrap(),
            p["remaining_expected_per_ha"].as_f64().unwrap(),
        );
        assert_eq!(got, want, "zones.geojson, zone {}", p["id"]);
    }

    // So does the GeoPackage, as GDAL reads it.
    let ds = Dataset::open(out.join("report.gpkg")).unwrap();
    let mut layer = ds.layer_by_name("zones").unwrap();
    let mut seen = 0;
    for f in layer.features() {
        let at = |n: &str| f.field_index(n).unwrap();
        let id = f.field_as_string(at("id")).unwrap().unwrap();
        let num = |n: &str| f.field_as_double(at(n)).unwrap().unwrap();
        let int = |n: &str| f.field_as_integer64(at(n)).unwrap().unwrap() as u64;
        let got = (
            num("remaining_expected"),
            int("remaining_lo_95"),
            int("remaining_hi_95"),
            num("remaining_p_any"),
            num("remaining_expected_per_ha"),
        );
        assert_eq!(got, by_id[&id], "report.gpkg, zone {id}");
        seen += 1;
    }
    assert_eq!(seen, by_id.len());

    // zones.csv: the same figures, rounded to a hundredth of an item (a thousandth for
    // P(any), a tenth per ha), the zones in rank order, then outside zones and the site.
    let csv_text = std::fs::read_to_string(out.join("zones.csv")).unwrap();
    let mut rows = csv_text.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    assert_eq!(
        &header[..5],
        [
            "id",
            "name",
            "rank",
            "remaining_status",
            "remaining_expected"
        ]
    );
    let col = |n: &str| header.iter().position(|h| *h == n).unwrap();
    let mut ids = vec![];
    for line in rows {
        // The sample's names hold no comma or quote.
        let c: Vec<&str> = line.split(',').collect();
        let want = match c[0] {
            "outside" => from_summary(outside),
            "site" => site,
            id => by_id[id],
        };
        let num = |n: &str| c[col(n)].parse::<f64>().unwrap();
        assert!(
            (num("remaining_expected") - want.0).abs() <= 0.005 + 1e-12,
            "{line}"
        );
        assert_eq!(num("remaining_lo_95") as u64, want.1, "{line}");
        assert_eq!(num("remaining_hi_95") as u64, want.2, "{line}");
        assert!(
            (num("remaining_p_any") - want.3).abs() <= 0.0005 + 1e-12,
            "{line}"
        );
        assert!(
            (num("remaining_expected_per_ha") - want.4).abs() <= 0.05 + 1e-9,
            "{line}"
        );
        ids.push(c[0].to_string());
    }
    let ranked: Vec<String> = zones
        .iter()
        .map(|z| z["id"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(
        ids[..ranked.len()],
        ranked[..],
        "zones.csv in the page's order"
    );
    assert_eq!(ids[ranked.len()..], ["outside", "site"]);

    // And the page, as a browser lays it out: the zone table's row of each zone.
    let chromium = common::chromium::find().expect("chromium (installed by .ci/setup)");
    let tmp = tempfile::tempdir().unwrap();
    let dom = common::chromium::dump_dom(
        chromium,
        &out.join("report.html"),
        tmp.path(),
        "dom",
        "1280,900",
    );
    let table = &dom[dom.find("id=\"zone-table\"").unwrap()..];
    let table = &table[..table.find("</table>").unwrap()];
    for z in zones {
        let name = z["name"].as_str().unwrap();
        let (e, lo, hi, p, per_ha) = from_summary(z);
        let row_at = table
            .find(&format!(">{name}<"))
            .unwrap_or_else(|| panic!("{name} not in the table"));
        let row = &table[row_at..];
        let row = &row[..row.find("</tr>").unwrap()];
        for text in [
            format!("<b>{e:.1}</b>"),
            format!("<b>{lo}–{hi}</b>"),
            format!(">{:.1} %<", 100.0 * p),
            format!(">{}<", common::per_ha_text(per_ha)),
        ] {
            assert!(
                row.contains(&text),
                "zone {name}: {text} not in the page's row {row}"
            );
        }
    }
}

#[test]
fn the_same_figures_in_every_output_with_the_default_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    sample_report(&out, &[]);
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["calibration"], "table1");
    assert_eq!(summary["remaining_model"]["detectability"], "calibrated");
    check(&out);
}

#[test]
fn the_same_figures_in_every_output_with_the_map_as_is() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    sample_report(&out, &["--map-as-is"]);
    let summary = json(&out.join("summary.json"));
    assert_eq!(summary["calibration"], "map_as_is");
    assert_eq!(summary["remaining_model"]["detectability"], "map");
    check(&out);
    // The default calibration runs below the map: trusting the map leaves less.
    let dir2 = tempfile::tempdir().unwrap();
    let calibrated = dir2.path().join("out");
    sample_report(&calibrated, &[]);
    let total = |p: &Path| {
        json(&p.join("summary.json"))["site_figures"]["estimate"]["remaining"]["expected"]
            .as_f64()
            .unwrap()
    };
    assert!(total(&calibrated) > total(&out));
}

/// The fields of the GeoPackage layer `layer` as `ogrinfo` lists them: `(name, type)`.
fn gpkg_fields(gpkg: &Path, layer: &str) -> Vec<(String, String)> {
    let o = std::process::Command::new("ogrinfo")
        .args(["-so", "-nomd", gpkg.to_str().unwrap(), layer])
        .output()
        .expect("ogrinfo (gdal-bin, installed by .ci/setup)");
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let after = &text[text.find("Geometry Column").unwrap()..];
    after
        .lines()
        .skip(1)
        .filter_map(|l| l.split_once(": "))
        .map(|(n, t)| {
            (
                n.trim().to_string(),
                t.split(' ').next().unwrap().to_string(),
            )
        })
        .collect()
}

/// Fields a person can read: who first, then the headline; true/false as booleans; a
/// column per class; no column that is null in every zone.
#[test]
fn vector_fields_come_in_the_documented_order_and_types() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    sample_report(&out, &["--map-as-is"]);
    let gpkg = out.join("report.gpkg");
    let zones = gpkg_fields(&gpkg, "zones");
    let names: Vec<&str> = zones.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names[..6],
        [
            "id",
            "name",
            "rank",
            "remaining_status",
            "remaining_expected",
            "remaining_lo_95"
        ]
    );
    let ty = |n: &str| zones.iter().find(|(f, _)| f == n).map(|(_, t)| t.as_str());
    assert_eq!(ty("ht_mostly_floored"), Some("Integer(Boolean)"));
    assert_eq!(ty("upper_bound_capped"), Some("Integer(Boolean)"));
    assert_eq!(ty("found_PFM-1"), Some("Integer64"), "{names:?}");
    assert_eq!(
        ty("found_by_class"),
        None,
        "one column per class, not a JSON text"
    );
    // Uncalibrated: no calibrated column at all, where GeoJSON has it null.
    assert_eq!(ty("calibrated_detectability"), None, "{names:?}");
    let geo = json(&out.join("zones.geojson"));
    let first = &geo["features"][0]["properties"];
    assert!(first["calibrated_detectability"].is_null());
    let keys: Vec<&str> = first
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(
        keys[..3],
        ["id", "name", "rank"],
        "zones.geojson in the same order"
    );
    // The look-alike names are gone: one name per quantity.
    for gone in [
        "valid_area_fraction",
        "detectability_mean",
        "expected_per_ha",
    ] {
        assert!(!keys.contains(&gone), "{gone} in {keys:?}");
    }
    // The raster's band says what it holds, not GDAL's default "Height".
    let raster = Dataset::open(&gpkg).unwrap();
    let band = raster.rasterband(1).unwrap();
    assert_eq!(band.description().unwrap(), "detectability");
    assert_eq!(band.unit(), "1");
    let truth = gpkg_fields(&gpkg, "truth");
    assert_eq!(truth[0].0, "id");
    assert!(
        truth.contains(&("found".into(), "Integer(Boolean)".into())),
        "{truth:?}"
    );
}

/// The detectability layer's PNG on the page, decoded: `(width, height, RGBA)`.
fn map_png(html: &str) -> (usize, usize, Vec<u8>) {
    use base64::Engine;
    let at = html
        .find("class=\"detlayer")
        .expect("the detectability layer");
    let from = at + html[at..].find("base64,").unwrap() + "base64,".len();
    let to = from + html[from..].find('"').unwrap();
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(&html[from..to])
        .unwrap();
    let decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info.width as usize, info.height as usize, buf)
}

#[test]
fn the_map_is_coloured_with_the_detectability_the_table_uses() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    sample_report(&out, &[]);
    let summary = json(&out.join("summary.json"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let (w, h, rgba) = map_png(&html);
    let gt: Vec<f64> = summary["raster"]["geotransform"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(
        (w as u64, h as u64),
        (
            summary["raster"]["width"].as_u64().unwrap(),
            summary["raster"]["height"].as_u64().unwrap()
        )
    );
    // Each colour back to its value: the nearest of the ramp's colours on a fine scale.
    let ramp: Vec<(f64, [u8; 4])> = (0..=1000)
        .map(|i| {
            let v = i as f64 / 1000.0;
            (v, clearsight::report::image::detectability_rgba(v as f32))
        })
        .collect();
    let value = |px: &[u8]| {
        let d = |c: &[u8; 4]| {
            (0..3)
                .map(|k| (c[k] as i32 - px[k] as i32).pow(2))
                .sum::<i32>()
        };
        ramp.iter().min_by_key(|(_, c)| d(c)).unwrap().0
    };
    // Zones in the raster's CRS, as the GeoPackage holds them.
    let ds = Dataset::open(out.join("report.gpkg")).unwrap();
    let mut layer = ds.layer_by_name("zones").unwrap();
    let mut checked = 0;
    for f in layer.features() {
        let id = f
            .field_as_string(f.field_index("id").unwrap())
            .unwrap()
            .unwrap();
        let g = f.geometry().unwrap();
        let poly = g.get_geometry(0);
        let ring_geom = poly.get_geometry(0);
        let mut pts = Vec::new();
        ring_geom.get_points(&mut pts);
        let ring: Vec<(f64, f64)> = pts.iter().map(|p| (p.0, p.1)).collect();
        let (mut sum, mut n) = (0.0, 0usize);
        for r in 0..h {
            for c in 0..w {
                let (x, y) = (
                    gt[0] + (c as f64 + 0.5) * gt[1],
                    gt[3] + (r as f64 + 0.5) * gt[5],
                );
                let px = &rgba[4 * (r * w + c)..4 * (r * w + c) + 4];
                if px[3] > 0 && common::inside(&ring, x, y) {
                    sum += value(px);
                    n += 1;
                }
            }
        }
        let z = summary["zones"]
            .as_array()
            .unwrap()
            .iter()
            .find(|z| z["id"] == id.as_str())
            .unwrap();
        let table = z["estimate"]["calibrated"]["mean_detectability"]
            .as_f64()
            .unwrap();
        let map = z["estimate"]["mean_detectability"].as_f64().unwrap();
        let drawn = sum / n as f64;
        // The map is the calibrated detectability the table shows, not the map's own.
        assert!(
            (drawn - table).abs() < 0.03,
            "zone {id}: drawn {drawn:.3}, table {table:.3}"
        );
        if (map - table).abs() > 0.1 {
            assert!(
                (drawn - map).abs() > 0.05,
                "zone {id}: drawn as the uncalibrated map"
            );
        }
        checked += 1;
    }
    assert!(checked >= 5);
}
