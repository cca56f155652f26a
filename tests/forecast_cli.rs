//! `clearsight forecast` against what actually happens when vegetation grows: DSMs of a
//! simulated site whose known vegetation is scaled or grown, mapped with
//! `detectability`, compared per zone with the forecast made from the first DSM.

mod common;

use std::path::{Path, PathBuf};

use clearsight::geometry::items::grid_zones;
use clearsight::io::raster::read_all_bands;
use clearsight::sim::Site;
use clearsight::survey::coverage::{pixel_coverage, raster_stats};
use clearsight::survey::site::polygons;
use common::{fails, ok, utm36, write_f32};
use rayon::prelude::*;
use serde_json::Value;

/// Metres of site side and pixel size of the test DSMs.
const SIDE_M: f64 = 12.0;
const GSD_M: f64 = 0.01;
/// The DSMs' origin (UTM 36N).
const X0: f64 = 500_000.0;
const Y0: f64 = 3_500_000.0;

/// A DSM of the simulated site: ground plus `grow(vegetation)` plus ±1 mm noise,
/// `shift_px` pixels east of the site's frame.
fn write_dsm(path: &Path, grow: impl Fn(f64) -> f64 + Sync, shift_px: usize) {
    let site = Site {
        seed: 21,
        size_m: SIDE_M,
        gsd_m: GSD_M,
    };
    let n = site.pixels();
    let data: Vec<f32> = (0..n * n)
        .into_par_iter()
        .map(|i| {
            let (r, c) = (i / n, i % n);
            let x = (c + shift_px) as f64 * GSD_M + 0.5 * GSD_M;
            let y = r as f64 * GSD_M + 0.5 * GSD_M;
            let jitter = 0.002 * (clearsight::sim::noise::lattice(9, c as i64, r as i64) - 0.5);
            (site.ground(x, y) + grow(site.reconstructed_vegetation(x, y)) + jitter) as f32
        })
        .collect();
    let gt = [X0, GSD_M, 0.0, Y0 + SIDE_M, 0.0, -GSD_M];
    write_f32(path, n, n, data, Some(gt), Some(&utm36()), None);
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn summary(dir: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Per 4 m grid zone, the mean over its imaged ground of every detectability band of a
/// detectability raster: name → class height label → mean.
fn zone_means(tif: &Path) -> Vec<(String, Vec<(String, f64)>)> {
    let bands = read_all_bands(tif).unwrap();
    let grid = &bands[0].grid;
    grid_zones(grid.bounds(), 4.0)
        .iter()
        .map(|z| {
            let cov = pixel_coverage(grid, &polygons(z)).unwrap();
            let per_band = bands
                .iter()
                .filter(|b| b.description.starts_with("detectability_"))
                .map(|b| {
                    let m = raster_stats(b.values.view(), &cov).summary.unwrap().mean;
                    (b.description.clone(), m)
                })
                .collect();
            (z.name.clone(), per_band)
        })
        .collect()
}

/// The forecast's mean for zone `name`, class `class` (e.g. "2cm"), on `day`.
fn forecast_mean(sum: &Value, name: &str, class: &str, day: u64) -> f64 {
    let zone = sum["zones"]
        .as_array()
        .unwrap()
        .iter()
        .find(|z| z["name"] == name)
        .unwrap_or_else(|| panic!("zone {name} in the forecast"));
    let point = zone["series"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["day"] == day)
        .unwrap();
    let key = format!("Ho={class}");
    point["by_class"][key.as_str()]
        .as_f64()
        .unwrap_or_else(|| panic!("class {key} in {point}"))
}

/// The classes `detectability` and `forecast` both use, by height.
const HEIGHTS: [&str; 3] = ["2cm", "4cm", "6cm"];

fn height_args() -> Vec<String> {
    HEIGHTS
        .iter()
        .flat_map(|h| ["--object-height".to_string(), h.to_string()])
        .collect()
}

/// Issue 16, item 4: the forecast at the day relative growth reaches `s` matches the
/// detectability map of a DSM whose vegetation really is `s` times taller, within 3
/// points of D̄ per zone, for every class; and its day 0 is the map of today bit for bit.
#[test]
fn relative_forecast_matches_a_dsm_with_scaled_vegetation() {
    let dir = tempfile::tempdir().unwrap();
    let (today, scaled) = (dir.path().join("today.tif"), dir.path().join("scaled.tif"));
    let s_factor = 1.5;
    write_dsm(&today, |v| v, 0);
    write_dsm(&scaled, |v| s_factor * v, 0);
    // 1.5 reached on day 10: (1 + p)^10 = 1.5.
    let p = s_factor.powf(0.1) - 1.0;
    let rate = format!("{:.12}%/day", p * 100.0);
    let out = dir.path().join("fc");
    let heights = height_args();
    let mut args = vec![
        "forecast",
        s(&today),
        "--growth",
        &rate,
        "--days",
        "5,10,20",
    ];
    args.extend(["--grid", "4m", "-q", "-o", s(&out)]);
    args.extend(heights.iter().map(String::as_str));
    ok(&args);
    let map = |dsm: &Path, name: &str| -> PathBuf {
        let tif = dir.path().join(name);
        let mut a = vec!["detectability", s(dsm), "-q", "-o", s(&tif)];
        a.extend(heights.iter().map(String::as_str));
        ok(&a);
        tif
    };
    let sum = summary(&out);
    let grown = zone_means(&map(&scaled, "scaled_det.tif"));
    let mut worst: f64 = 0.0;
    let mut compared = 0;
    for (zone, bands) in &grown {
        for (band, truth) in bands {
            let h = band.trim_start_matches("detectability_");
            let got = forecast_mean(&sum, zone, h, 10);
            worst = worst.max((got - truth).abs());
            assert!(
                (got - truth).abs() <= 0.03,
                "zone {zone} class {h}: forecast {got:.4}, scaled DSM {truth:.4}"
            );
            compared += 1;
        }
    }
    assert_eq!(compared, 9 * HEIGHTS.len());
    // The comparison has teeth: growth moved the zones by far more than the tolerance.
    let today_means = zone_means(&map(&today, "today_det.tif"));
    let moved = today_means
        .iter()
        .zip(&grown)
        .flat_map(|(a, b)| a.1.iter().zip(&b.1).map(|(x, y)| (x.1 - y.1).abs()))
        .fold(0.0, f64::max);
    assert!(moved > 0.1, "growth moved D̄ by at most {moved}");
    eprintln!("worst |forecast − scaled| {worst:.4}, largest change {moved:.3}");
    // Day 0 is today's map, bit for bit.
    let fc = read_all_bands(&out.join("forecast.tif")).unwrap();
    let det = read_all_bands(&dir.path().join("today_det.tif")).unwrap();
    for h in HEIGHTS {
        let a = fc
            .iter()
            .find(|b| b.description == format!("detectability_{h}_d0"))
            .unwrap();
        let b = det
            .iter()
            .find(|b| b.description == format!("detectability_{h}"))
            .unwrap();
        assert_eq!(a.values.dim(), b.values.dim());
        assert!(
            a.values
                .iter()
                .zip(&b.values)
                .all(|(x, y)| x.to_bits() == y.to_bits()),
            "{h}: day 0 differs from the detectability map"
        );
    }
}

/// Two surveys ten days apart measure the growth; the forecast from the second at day
/// 10 matches a third survey ten days later. Growth is applied to the DSM's vegetation
/// (not to the high-pass the model grows), so the rate is truly measured, not assumed.
#[test]
fn two_surveys_measure_growth_that_a_third_confirms() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    let grow = |t: f64| move |v: f64| if v > 0.01 { v + 0.002 * t } else { v };
    write_dsm(&p("d0.tif"), grow(0.0), 0);
    write_dsm(&p("d10.tif"), grow(10.0), 0);
    write_dsm(&p("d20.tif"), grow(20.0), 0);
    let heights = height_args();
    let out = p("fc");
    let (d0, d10, d20) = (p("d0.tif"), p("d10.tif"), p("d20.tif"));
    let mut args = vec!["forecast", s(&d10), "--earlier", s(&d0)];
    args.extend(["--earlier-date", "2026-05-01", "--date", "2026-05-11"]);
    args.extend(["--days", "10", "--grid", "4m", "-q", "-o", s(&out)]);
    args.extend(heights.iter().map(String::as_str));
    ok(&args);
    let sum = summary(&out);
    let m = &sum["measured_growth"];
    assert_eq!(m["between_days"], 10.0);
    let (dx, dy) = (
        m["shift_m"][0].as_f64().unwrap(),
        m["shift_m"][1].as_f64().unwrap(),
    );
    assert!(dx.hypot(dy) < 0.1, "same grid, shift {dx} {dy} m");
    let site_rate = m["site_m_per_day"].as_f64().unwrap();
    assert!(
        site_rate > 0.0005 && site_rate <= 0.002 + 1e-4,
        "site Hv rate {site_rate} m/day for 2 mm/day of growth"
    );
    let third = p("d20_det.tif");
    let mut a = vec!["detectability", s(&d20), "-q", "-o", s(&third)];
    a.extend(heights.iter().map(String::as_str));
    ok(&a);
    let mut worst: f64 = 0.0;
    for (zone, bands) in zone_means(&third) {
        for (band, truth) in bands {
            let h = band.trim_start_matches("detectability_");
            let got = forecast_mean(&sum, &zone, h, 10);
            worst = worst.max((got - truth).abs());
        }
    }
    eprintln!("worst |forecast − third survey| {worst:.4}");
    assert!(worst <= 0.03, "worst zone differs by {worst:.4}");
    assert_eq!(sum["date"], "2026-05-11");

    // A zone's figures are its own whatever zones surround it: a small zone inside a
    // large one, off the cell grid, forecast with and without the large one.
    let ring = |x0: f64, y0: f64, x1: f64, y1: f64| {
        serde_json::json!([[
            [X0 + x0, Y0 + y0],
            [X0 + x1, Y0 + y0],
            [X0 + x1, Y0 + y1],
            [X0 + x0, Y0 + y1],
            [X0 + x0, Y0 + y0]
        ]])
    };
    let zone = |name: &str, r: Value| serde_json::json!({"type": "Feature", "properties": {"name": name}, "geometry": {"type": "Polygon", "coordinates": r}});
    let small = zone("small", ring(7.13, 7.07, 9.61, 9.38));
    let large = zone("large", ring(0.0, 0.0, 12.0, 12.0));
    let small_series = |zones: Vec<Value>, tag: &str| {
        let file = p(&format!("{tag}.geojson"));
        let fc = serde_json::json!({"type": "FeatureCollection", "features": zones});
        std::fs::write(&file, fc.to_string()).unwrap();
        let out = p(tag);
        let mut args = vec!["forecast", s(&d10), "--earlier", s(&d0)];
        args.extend(["--earlier-date", "2026-05-01", "--date", "2026-05-11"]);
        args.extend([
            "--days",
            "10",
            "--zones",
            s(&file),
            "--zones-crs",
            "EPSG:32636",
        ]);
        args.extend(["-q", "-o", s(&out)]);
        args.extend(heights.iter().map(String::as_str));
        ok(&args);
        let sum = summary(&out);
        let z = sum["zones"]
            .as_array()
            .unwrap()
            .iter()
            .find(|z| z["name"] == "small")
            .unwrap()
            .clone();
        (z["series"].clone(), z["growth"].clone(), sum)
    };
    let (alone, rate_alone, _) = small_series(vec![small.clone()], "alone");
    let (inside, rate_inside, both) = small_series(vec![large, small], "inside");
    assert_eq!(rate_alone, rate_inside);
    let large_rate = &both["zones"]
        .as_array()
        .unwrap()
        .iter()
        .find(|z| z["name"] == "large")
        .unwrap()["growth"];
    assert_ne!(
        large_rate, &rate_inside,
        "the test needs two different rates"
    );
    assert_eq!(
        alone, inside,
        "the small zone's series changed with its neighbour"
    );
}

/// A later survey shifted by more than a cell is refused, naming the shift; nothing is
/// written.
#[test]
fn misregistered_surveys_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n);
    write_dsm(&p("d0.tif"), |v| v, 0);
    // 1.5 m: three 0.5 m cells.
    write_dsm(&p("d10.tif"), |v| v, 150);
    let out = p("fc");
    let err = fails(&[
        "forecast",
        s(&p("d10.tif")),
        "--earlier",
        s(&p("d0.tif")),
        "--earlier-date",
        "2026-05-01",
        "--date",
        "2026-05-11",
        "--days",
        "7",
        "--object-height",
        "2cm",
        "-q",
        "-o",
        s(&out),
    ]);
    assert!(err.contains("misregistered"), "{err}");
    assert!(err.contains("1.5") || err.contains("1.4"), "{err}");
    assert!(!out.join("summary.json").exists() && !out.join("forecast.tif").exists());
}

#[test]
fn bad_inputs_are_refused_with_the_fix_and_nothing_written() {
    let dir = tempfile::tempdir().unwrap();
    let dsm = common::root().join("samples/demo-site/dsm.tif");
    let out = dir.path().join("fc");
    let run = |extra: &[&str]| {
        let mut a = vec!["forecast", dsm.to_str().unwrap(), "-q", "-o", s(&out)];
        a.extend(extra);
        let out_run = common::clearsight(&a);
        let err = String::from_utf8_lossy(&out_run.stderr).into_owned();
        // 1: refused by clearsight; 2: by the argument parser.
        assert!(
            matches!(out_run.status.code(), Some(1 | 2)),
            "{extra:?}: {:?} {err}",
            out_run.status
        );
        assert!(!err.contains("panicked"), "{err}");
        assert!(
            !out.exists() || common::listing(&out).is_empty(),
            "{extra:?} left {:?}",
            common::listing(&out)
        );
        err
    };
    let e = run(&["--growth", "-1cm/day", "--days", "7"]);
    assert!(
        e.contains("zero or positive") && e.contains("-1cm/day"),
        "{e}"
    );
    let e = run(&["--growth", "40cm/day", "--days", "7"]);
    assert!(e.contains("did you mean mm"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "14,7"]);
    assert!(e.contains("increasing order"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "7,-3"]);
    assert!(e.contains("forward from today"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "400"]);
    assert!(e.contains("at most 366"), "{e}");
    let e = run(&["--days", "7"]);
    assert!(e.contains("--growth") && e.contains("--earlier"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "7", "--threshold", "80"]);
    assert!(e.contains("between 0 and 1"), "{e}");
    let two = |earlier: &str, from: &str, to: &str| {
        run(&[
            "--earlier",
            earlier,
            "--earlier-date",
            from,
            "--date",
            to,
            "--days",
            "7",
        ])
    };
    let e = two(dsm.to_str().unwrap(), "2026-06-01", "2026-05-01");
    assert!(e.contains("not before --date"), "{e}");
    let e = two(dsm.to_str().unwrap(), "2026-05-01", "2026-05-11");
    assert!(e.contains("same file as the DSM"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "7", "--date", "14/05/2026"]);
    assert!(e.contains("YYYY-MM-DD"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "3", "--date", "9999-12-31"]);
    assert!(e.contains("between 1900 and 2999"), "{e}");
    let e = run(&["--growth", "1cm/day", "--days", "3", "--grid", "5cm"]);
    assert!(e.contains("at least one cell"), "{e}");
    // The same site at another pixel size: its vegetation height is not comparable.
    let coarse = dir.path().join("coarse.tif");
    let status = std::process::Command::new("gdalwarp")
        .args(["-q", "-tr", "0.1", "0.1", "-r", "average"])
        .arg(&dsm)
        .arg(&coarse)
        .status()
        .unwrap();
    assert!(status.success());
    let e = two(s(&coarse), "2026-05-01", "2026-05-11");
    assert!(e.contains("its pixels") && e.contains("gdalwarp"), "{e}");
    // An earlier survey in another CRS: another site, or a reprojection to do first.
    let other = dir.path().join("other.tif");
    let wkt = gdal::spatial_ref::SpatialRef::from_epsg(32635)
        .unwrap()
        .to_wkt()
        .unwrap();
    let gt = [500_000.0, 0.01, 0.0, 3_500_100.0, 0.0, -0.01];
    write_f32(
        &other,
        300,
        300,
        vec![100.0; 90_000],
        Some(gt),
        Some(&wkt),
        None,
    );
    let e = two(s(&other), "2026-05-01", "2026-05-11");
    assert!(e.contains("not in the CRS"), "{e}");
    // The same grid with no valid height: nothing to measure growth on.
    let empty = dir.path().join("empty.tif");
    let src = gdal::Dataset::open(&dsm).unwrap();
    let (w, h) = src.raster_size();
    let wkt = src.spatial_ref().unwrap().to_wkt().unwrap();
    let gt = src.geo_transform().unwrap();
    write_f32(
        &empty,
        w,
        h,
        vec![-9999.0; w * h],
        Some(gt),
        Some(&wkt),
        Some(-9999.0),
    );
    let e = two(s(&empty), "2026-05-01", "2026-05-11");
    assert!(e.contains("no valid cell in common"), "{e}");
}

/// The forecast chart's legend entry for `label`: its text's height on the canvas, and
/// how many strokes draw its mark (one: solid; several: dashed).
fn legend_entry(svg: &str, label: &str) -> (f64, usize) {
    let attr = |tag: &str, name: &str| -> String {
        let at = tag.find(&format!(" {name}=\"")).unwrap() + name.len() + 3;
        tag[at..at + tag[at..].find('"').unwrap()].to_string()
    };
    let tag_start = svg
        .match_indices("<text")
        .map(|(i, _)| i)
        .find(|&i| {
            let body = &svg[i..];
            let text = &body[body.find('>').unwrap() + 1..body.find("</text>").unwrap()];
            text.trim() == label
        })
        .unwrap_or_else(|| panic!("no legend entry {label}"));
    let tag = &svg[tag_start..tag_start + svg[tag_start..].find('>').unwrap()];
    let (x, y): (f64, f64) = (
        attr(tag, "x").parse().unwrap(),
        attr(tag, "y").parse().unwrap(),
    );
    let strokes = svg
        .split("<polyline")
        .skip(1)
        .filter(|p| {
            let pts = attr(p, "points");
            let pts: Vec<(f64, f64)> = pts
                .split_whitespace()
                .map(|xy| {
                    let (a, b) = xy.split_once(',').unwrap();
                    (a.parse().unwrap(), b.parse().unwrap())
                })
                .collect();
            pts.iter()
                .all(|&(px, py)| py == y + 8.0 && px < x && px > x - 40.0)
        })
        .count();
    (y, strokes)
}

/// The page renders in a real browser, with no request leaving it, and shows the
/// zones' flying days and a map for each day.
#[test]
fn forecast_page_renders_in_chromium() {
    let Some(chromium) = common::chromium::find() else {
        eprintln!("chromium not installed: skipping");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let root = common::root();
    let out = dir.path().join("fc");
    let run = ok(&[
        "forecast",
        root.join("samples/demo-site/dsm.tif").to_str().unwrap(),
        "--zones",
        root.join("samples/demo-site/zones.geojson")
            .to_str()
            .unwrap(),
        "--model",
        root.join("samples/recall-model.toml").to_str().unwrap(),
        "--growth",
        "0.2cm/day",
        "--days",
        "3,7,14",
        "--cut-to",
        "1.5cm",
        "--date",
        "2026-05-14",
        "--site",
        "Demo <site>",
        "-q",
        "-o",
        s(&out),
    ]);
    let dom = common::chromium::dump_dom(
        chromium,
        &out.join("forecast.html"),
        dir.path(),
        "forecast",
        "1300,3000",
    );
    assert!(dom.contains("Demo &lt;site&gt;: when to fly"), "title");
    let (png, urls) = common::chromium::render(
        chromium,
        &out.join("forecast.html"),
        dir.path(),
        "shot",
        "1300,3000",
    );
    assert!(png.starts_with(b"\x89PNG"));
    let page = format!("file://{}", out.join("forecast.html").display());
    let external: Vec<&String> = urls.iter().filter(|u| **u != page).collect();
    assert!(external.is_empty(), "the page asked for {external:?}");
    let sum = summary(&out);
    // The console answers the question too: one "fly before" line per zone and the site.
    let stdout = String::from_utf8_lossy(&run.stdout);
    let lines: Vec<&str> = stdout
        .lines()
        .filter(|l| l.starts_with("fly before"))
        .collect();
    assert_eq!(
        lines.len(),
        sum["zones"].as_array().unwrap().len() + 1,
        "{stdout}"
    );
    for z in sum["zones"].as_array().unwrap() {
        let name = z["name"].as_str().unwrap();
        let line = lines.iter().find(|l| l.contains(name)).expect(name);
        match z["fly_before_day"].as_u64() {
            Some(0) => assert!(line.ends_with("now: already below"), "{line}"),
            Some(d) => assert!(line.contains(&format!("day {d} (2026-")), "{line}"),
            None => assert!(line.ends_with("not within 14 days"), "{line}"),
        }
    }
    for z in sum["zones"].as_array().unwrap() {
        assert!(dom.contains(z["name"].as_str().unwrap()));
        if let Some(d) = z["fly_before_day"].as_u64().filter(|&d| d > 0) {
            assert!(dom.contains(&format!("day {d} (")), "fly-before day {d}");
        }
    }
    // One map per day (today and the three asked for), today's shown.
    assert_eq!(dom.matches("class=\"daymap\"").count(), 4);
    assert!(dom.contains("id=\"pick0\" checked") || dom.contains("id=\"pick0\" checked=\"\""));
    assert!(!dom.contains("id=\"pick14\" checked"));
    assert!(dom.contains("after a cut to 1.5 cm"));
    // At 0.2 cm/day every vegetated pixel is above the 2 cm PFM-1 from day 5: the page
    // says why the curves go flat there.
    assert!(
        dom.contains("Every curve goes flat from day 5: at 0.2 cm/day"),
        "no note on the flat curves"
    );
    // The legend sits in a strip under the chart, the site solid and after the cut dashed.
    let html = std::fs::read_to_string(out.join("forecast.html")).unwrap();
    let chart = &html[html.find("id=\"series\"").unwrap()..];
    let chart = &chart[..chart.find("</svg>").unwrap()];
    let plot_bottom = 380.0;
    let site = legend_entry(chart, "Demo &lt;site&gt;");
    let cut = legend_entry(chart, "Demo &lt;site&gt; after a cut to 1.5cm");
    assert!(
        site.0 >= plot_bottom && cut.0 >= plot_bottom,
        "{site:?} {cut:?}"
    );
    assert_eq!((site.1, cut.1), (1, 3), "site solid, after the cut dashed");
    // On a phone and a tablet the zone table is one card per zone, nothing wider than
    // the screen; each card names its zone and labels its figures.
    let first_zone = sum["zones"][0]["name"].as_str().unwrap();
    let first_fly = match sum["zones"][0]["fly_before_day"].as_u64() {
        Some(0) => "now: already below".to_string(),
        Some(d) => format!("day {d} ("),
        None => "not within 14 days".to_string(),
    };
    let first_fly = first_fly.as_str();
    for width in [390, 800] {
        let card = common::chromium::assert_fits_at_width(
            chromium,
            &out.join("forecast.html"),
            dir.path(),
            width,
        );
        for text in [first_zone, "0.2 cm/day", first_fly] {
            assert!(
                card.contains(text),
                "{text} not in the card at {width} px: {card}"
            );
        }
    }
    for label in [
        "imaged",
        "growth",
        "fly before",
        "after a cut to 1.5 cm: fly before",
    ] {
        assert!(dom.contains(&format!("data-label=\"{label}\"")), "{label}");
    }
    // A touch screen shows no hover text: tapping a zone on today's map (the one the
    // page opens on) shows that day's card of the zone.
    let (id, text) = common::chromium::tap_shows_card(
        chromium,
        &out.join("forecast.html"),
        dir.path(),
        390,
        "#map0 svg.map a.zone",
    );
    assert!(id.starts_with("day0-zone"), "{id}");
    let zone = sum["zones"]
        .as_array()
        .unwrap()
        .iter()
        .find(|z| text.starts_with(&format!("{}: ", z["name"].as_str().unwrap())))
        .unwrap_or_else(|| panic!("no zone's card: {text}"));
    assert!(
        text.contains("mean detectability")
            && text.contains("on today (2026-05-14)")
            && text.contains("fly before: "),
        "{text} ({zone})"
    );
    // The zones file is WGS84 with the flying day.
    let z: Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("zones.geojson")).unwrap()).unwrap();
    let first = &z["features"][0];
    let lon = first["geometry"]["coordinates"][0][0][0][0]
        .as_f64()
        .unwrap();
    assert!(
        (-180.0..180.0).contains(&lon) && lon.abs() > 1.0,
        "lon {lon}"
    );
    assert!(first["properties"].get("fly_before_day").is_some());
    ok(&["verify", s(&out)]);
}
