//! `clearsight report --ortho`: an orthomosaic under the map, read at map size from a
//! window of a larger mosaic, embedded in the page, drawn under a semi-transparent
//! detectability layer that the reader can hide; refused in another CRS or off the map.

mod common;

use std::path::{Path, PathBuf};

use base64::Engine;
use common::*;
use gdal::raster::Buffer;
use gdal::spatial_ref::SpatialRef;
use gdal::{Dataset, DriverManager};

/// A simulated 30 m site: dsm.tif, detections, zones, truth.
fn site(dir: &Path) -> PathBuf {
    let site = dir.join("site");
    ok(&[
        "simulate",
        "--size-m",
        "30",
        "--gsd",
        "0.02",
        "-o",
        site.to_str().unwrap(),
        "-q",
    ]);
    site
}

/// World extent `(xmin, ymin, xmax, ymax)` of a raster.
fn extent(path: &Path) -> (f64, f64, f64, f64) {
    let ds = Dataset::open(path).unwrap();
    let gt = ds.geo_transform().unwrap();
    let (w, h) = ds.raster_size();
    (
        gt[0],
        gt[3] + gt[5] * h as f64,
        gt[0] + gt[1] * w as f64,
        gt[3],
    )
}

/// Writes a 3-band Byte RGB GeoTIFF of `px × px` pixels over `ext` in `epsg`, red west
/// of `split_x` and blue east of it; no overviews.
fn write_ortho(path: &Path, ext: (f64, f64, f64, f64), px: usize, split_x: f64, epsg: u32) {
    let driver = DriverManager::get_driver_by_name("GTiff").unwrap();
    let mut ds = driver
        .create_with_band_type::<u8, _>(path, px, px, 3)
        .unwrap();
    let (dx, dy) = ((ext.2 - ext.0) / px as f64, (ext.3 - ext.1) / px as f64);
    ds.set_geo_transform(&[ext.0, dx, 0.0, ext.3, 0.0, -dy])
        .unwrap();
    ds.set_projection(&SpatialRef::from_epsg(epsg).unwrap().to_wkt().unwrap())
        .unwrap();
    let split = ((split_x - ext.0) / dx).round() as usize;
    for (band, west, east) in [(1, 255u8, 0u8), (2, 0, 0), (3, 0, 255)] {
        let row: Vec<u8> = (0..px)
            .map(|c| if c < split { west } else { east })
            .collect();
        let data: Vec<u8> = row.iter().copied().cycle().take(px * px).collect();
        let mut b = ds.rasterband(band).unwrap();
        b.write((0, 0), (px, px), &mut Buffer::new((px, px), data))
            .unwrap();
    }
}

/// `report --dsm` on the site with extra arguments; the output folder.
fn report(site: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let s = |n: &str| site.join(n).to_string_lossy().into_owned();
    let mut args: Vec<String> = [
        "report",
        "--detections",
        &s("detections.geojson"),
        "--dsm",
        &s("dsm.tif"),
        "--zones",
        &s("zones.geojson"),
        "--truth",
        &s("truth.geojson"),
        "-o",
        out.to_str().unwrap(),
        "-q",
    ]
    .iter()
    .map(|a| a.to_string())
    .collect();
    args.extend(extra.iter().map(|a| a.to_string()));
    clearsight(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

/// The base64 payloads of `<image class="ortho" href="data:…">` in a page.
fn ortho_uris(html: &str) -> Vec<&str> {
    html.match_indices(r#"<image class="ortho" href=""#)
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            &rest[..rest.find('"').unwrap()]
        })
        .collect()
}

/// The map's drawing area in px: `viewBox` minus the tick margins (26 + 12, 8 + 26).
fn map_size(html: &str) -> (f64, f64) {
    let i = html.find(r#"<svg class="map" viewBox="0 0 "#).unwrap();
    let rest = &html[i + r#"<svg class="map" viewBox="0 0 "#.len()..];
    let mut it = rest[..rest.find('"').unwrap()]
        .split(' ')
        .map(|v| v.parse::<f64>().unwrap());
    (it.next().unwrap() - 38.0, it.next().unwrap() - 34.0)
}

fn is_red(p: [u8; 4]) -> bool {
    p[0] > 180 && p[1] < 80 && p[2] < 80
}

fn is_blue(p: [u8; 4]) -> bool {
    p[2] > 180 && p[0] < 80 && p[1] < 80
}

/// A site, an orthomosaic 1.4 × the site's extent at 4000 × 4000 px reaching further
/// west than east (so reading the whole mosaic would put the split off-centre), split
/// red | blue at the site's centre; the report made with it.
fn site_with_ortho(dir: &Path) -> (PathBuf, PathBuf, PathBuf) {
    let site = site(dir);
    let (x0, y0, x1, y1) = extent(&site.join("dsm.tif"));
    let (w, h) = (x1 - x0, y1 - y0);
    let ortho = dir.join("ortho.tif");
    write_ortho(
        &ortho,
        (x0 - 0.3 * w, y0 - 0.2 * h, x1 + 0.1 * w, y1 + 0.2 * h),
        4000,
        0.5 * (x0 + x1),
        32636,
    );
    let out = dir.join("rep");
    let t = std::time::Instant::now();
    let run = report(&site, &out, &["--ortho", ortho.to_str().unwrap()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    eprintln!(
        "report --ortho on a 4000 × 4000 px mosaic: {:?}",
        t.elapsed()
    );
    (site, ortho, out)
}

#[test]
fn ortho_is_read_at_map_size_from_its_window_and_embedded() {
    let dir = tempfile::tempdir().unwrap();
    let (_, _, out) = site_with_ortho(dir.path());
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let uris = ortho_uris(&html);
    assert_eq!(uris.len(), 1, "one orthomosaic image");
    assert!(
        uris[0].starts_with("data:image/jpeg;base64,"),
        "an opaque mosaic is a JPEG"
    );
    for bad in [
        r#"src="http"#,
        r#"href="http"#,
        r#"src='http"#,
        r#"href='http"#,
    ] {
        assert!(!html.to_ascii_lowercase().contains(bad), "external {bad}");
    }
    assert!(
        html.contains(r#"id="det-off""#),
        "the layer control is there"
    );
    assert!(html.contains(r#"class="detlayer over""#));
    assert!(html.contains("Under it, the orthomosaic ortho.tif"));

    let bytes = base64::engine::general_purpose::STANDARD
        .decode(uris[0].split_once(',').unwrap().1)
        .unwrap();
    let img = image::load_from_memory(&bytes).unwrap().to_rgba8();
    let (iw, ih) = img.dimensions();
    let (mw, mh) = map_size(&html);
    assert!(
        iw as f64 <= mw && ih as f64 <= mh && iw as f64 > 0.9 * mw,
        "ortho {iw} × {ih} px for a map of {mw} × {mh} px"
    );
    let (y, px) = (ih / 2, |x: u32, y: u32| img.get_pixel(x, y).0);
    assert!(is_red(px(iw / 4, y)), "west is red: {:?}", px(iw / 4, y));
    assert!(
        is_blue(px(3 * iw / 4, y)),
        "east is blue: {:?}",
        px(3 * iw / 4, y)
    );
    // The split at the site's centre is at the image's centre: the window is the map's.
    let split = (0..iw).find(|&x| px(x, y)[2] > px(x, y)[0]).unwrap();
    assert!(
        (split as f64 - iw as f64 / 2.0).abs() <= 0.01 * iw as f64,
        "red | blue split at column {split} of {iw}"
    );
}

#[test]
fn ortho_in_another_crs_or_off_the_map_is_refused_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let site = site(dir.path());
    let (x0, y0, x1, y1) = extent(&site.join("dsm.tif"));
    let other = dir.path().join("ortho_utm37.tif");
    write_ortho(&other, (x0, y0, x1, y1), 200, 0.5 * (x0 + x1), 32637);
    let away = dir.path().join("ortho_away.tif");
    let d = 10.0 * (x1 - x0);
    write_ortho(&away, (x0 + d, y0, x1 + d, y1), 200, x0 + d, 32636);
    for (ortho, needles) in [
        (
            &other,
            &[
                "ortho_utm37.tif",
                "UTM zone 37N",
                "gdalwarp -t_srs EPSG:32636",
            ][..],
        ),
        (&away, &["ortho_away.tif", "does not overlap the map"][..]),
    ] {
        let out = dir.path().join("refused");
        let run = report(&site, &out, &["--ortho", ortho.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        for n in needles {
            assert!(err.contains(n), "'{n}' missing from: {err}");
        }
        let left = if out.exists() { listing(&out) } else { vec![] };
        assert!(left.is_empty(), "output left behind: {left:?}");
    }

    // Over the eastern half only: drawn there, and said so.
    let east = dir.path().join("ortho_east.tif");
    let mid = 0.5 * (x0 + x1);
    write_ortho(&east, (mid, y0, x1 + 5.0, y1), 300, x1 + 1.0, 32636);
    let out = dir.path().join("partial");
    let run = report(&site, &out, &["--ortho", east.to_str().unwrap()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(
        html.contains("covers 50 % of the map"),
        "a warning says how much"
    );
    let at = html.find(r#"<image class="ortho""#).unwrap();
    let x: f64 = html[at..]
        .split(r#" x=""#)
        .nth(1)
        .and_then(|r| r.split('"').next())
        .and_then(|v| v.parse().ok())
        .unwrap();
    let (mw, _) = map_size(&html);
    assert!(
        (x - 0.5 * mw).abs() <= 1.0,
        "the image starts mid-map: x = {x}"
    );
}

/// Pixels of two same-sized screenshots that differ (the map's detectability layer).
fn differing(a: &image::RgbaImage, b: &image::RgbaImage) -> Vec<(u32, u32)> {
    a.enumerate_pixels()
        .filter(|(x, y, p)| {
            let q = b.get_pixel(*x, *y);
            (0..3)
                .map(|i| (p.0[i] as i32 - q.0[i] as i32).abs())
                .sum::<i32>()
                > 30
        })
        .map(|(x, y, _)| (x, y))
        .collect()
}

/// Mean x of the pixels `keep` selects among `at`, and how many.
fn mean_x(img: &image::RgbaImage, at: &[(u32, u32)], keep: fn([u8; 4]) -> bool) -> (f64, usize) {
    let xs: Vec<f64> = at
        .iter()
        .filter(|(x, y)| keep(img.get_pixel(*x, *y).0))
        .map(|(x, _)| *x as f64)
        .collect();
    (xs.iter().sum::<f64>() / xs.len().max(1) as f64, xs.len())
}

#[test]
fn chromium_shows_the_ortho_under_the_layer_and_fits_a_tablet() {
    let Some(chromium) = common::chromium::find() else {
        eprintln!("skipped: no chromium, chromium-browser or google-chrome on PATH to render the report (apt-get install chromium)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (_, _, out) = site_with_ortho(dir.path());
    let page = out.join("report.html");
    let html = std::fs::read_to_string(&page).unwrap();
    // The same page with the control set to "hidden", as a reader would click it.
    let hidden = out.join("report-hidden.html");
    let flipped = html
        .replace(r#"id="det-55" checked"#, r#"id="det-55""#)
        .replace(r#"id="det-off""#, r#"id="det-off" checked"#);
    assert_ne!(flipped, html);
    std::fs::write(&hidden, flipped).unwrap();

    let window = "800,2400";
    let (shown, urls) = common::chromium::render(chromium, &page, dir.path(), "shown", window);
    let external: Vec<&String> = urls
        .iter()
        .filter(|u| !u.starts_with("file://") && !u.starts_with("data:"))
        .collect();
    assert!(external.is_empty(), "requests left the page: {external:?}");
    let (bare, _) = common::chromium::render(chromium, &hidden, dir.path(), "hidden", window);
    let shown = image::load_from_memory(&shown).unwrap().to_rgba8();
    let bare = image::load_from_memory(&bare).unwrap().to_rgba8();
    assert_eq!(shown.dimensions(), bare.dimensions());
    std::fs::copy(
        dir.path().join("shown.png"),
        std::env::temp_dir().join("clearsight-report-ortho-screenshot.png"),
    )
    .ok();

    // Where the two renders differ is the detectability layer, on the map.
    let layer = differing(&shown, &bare);
    assert!(
        layer.len() > 50_000,
        "the control changes {} px: is the map on screen?",
        layer.len()
    );
    // Without the layer, the mosaic itself: red to the west, blue to the east.
    let (red_x, reds) = mean_x(&bare, &layer, is_red);
    let (blue_x, blues) = mean_x(&bare, &layer, is_blue);
    assert!(
        reds > 10_000 && blues > 10_000 && red_x < blue_x,
        "hidden layer: {reds} red px at x̄ {red_x:.0}, {blues} blue at {blue_x:.0}"
    );
    // With it, the mosaic shows through the detectability colours: west stays reddish,
    // east bluish, and hardly any pixel keeps the mosaic's pure colour.
    let reddish = |p: [u8; 4]| p[0] as i32 > p[2] as i32 + 20;
    let bluish = |p: [u8; 4]| p[2] as i32 > p[0] as i32 + 20;
    let (rx, rn) = mean_x(&shown, &layer, reddish);
    let (bx, bn) = mean_x(&shown, &layer, bluish);
    assert!(
        rn > 10_000 && bn > 10_000 && rx < bx,
        "layer at 55 %: {rn} reddish px at x̄ {rx:.0}, {bn} bluish at {bx:.0}"
    );
    // The mosaic's own blue (0, 0, 255) nowhere: viridis's blues, mixed in, leave a blue
    // that the loose test above still calls blue, but never the pure one.
    let pure_blue = |p: [u8; 4]| p[2] > 230 && p[0] < 30 && p[1] < 30;
    let (_, pure) = mean_x(&shown, &layer, pure_blue);
    assert!(pure < blues / 10, "{pure} pure blue px under the layer");

    // No horizontal scroll at tablet width: the page measured by a script in a copy
    // (the report's own policy forbids scripts).
    let probe = out.join("report-probe.html");
    let csp = html
        .find(r#"<meta http-equiv="Content-Security-Policy""#)
        .unwrap();
    let csp_end = csp + html[csp..].find('>').unwrap() + 1;
    let probed = format!("{}{}", &html[..csp], &html[csp_end..]).replace(
        "</body>",
        "<script>document.title = 'scrollWidth=' + document.documentElement.scrollWidth;</script></body>",
    );
    std::fs::write(&probe, probed).unwrap();
    let dom = common::chromium::dump_dom(chromium, &probe, dir.path(), "probe", "800,1400");
    let width: u32 = dom
        .split("scrollWidth=")
        .nth(1)
        .and_then(|r| r.split('<').next())
        .and_then(|v| v.trim().parse().ok())
        .unwrap_or_else(|| panic!("no width in the DOM"));
    assert!(width <= 800, "the page is {width} px wide at 800 px");
}
