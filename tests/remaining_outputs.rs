//! One quantity, one value everywhere: each zone's figures of what remains are the same
//! in summary.json, zones.geojson, report.gpkg and the page a browser shows, and the
//! site's are the sum of its zones' and of the ground outside them.

mod common;

use std::collections::HashMap;
use std::path::Path;

use gdal::vector::LayerAccess;
use gdal::Dataset;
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
            format!(">{per_ha:.1}<"),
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
