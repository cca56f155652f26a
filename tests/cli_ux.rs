//! Issue 32, items 4–7, through the real binary: inputs as ODM and Metashape leave them
//! and the GSD they come at; messages that lead to the fix (where missing inputs lie,
//! swapped axes, the UTM zone, YOLO labels by name); warnings where the user looks;
//! reruns that leave nothing stale, and batch defaults.

mod common;

use std::path::{Path, PathBuf};

use common::*;
use gdal::spatial_ref::SpatialRef;
use serde_json::Value;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn json(p: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())))
        .unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Heights around 100 m with centimetre texture: a plausible bare DSM.
fn texture(w: usize, h: usize) -> Vec<f32> {
    (0..w * h)
        .map(|i| 100.0 + ((i * 7919) % 13) as f32 * 0.002)
        .collect()
}

/// A GeoJSON file's every position with x and y traded (latitude first), or shifted
/// by `dx` degrees of longitude.
fn rewrite(from: &Path, to: &Path, swap: bool, dx: f64) {
    fn walk(v: &mut Value, swap: bool, dx: f64) {
        if let Some(a) = v.as_array_mut() {
            if a.len() >= 2 && a[0].is_number() && a[1].is_number() {
                let (x, y) = (a[0].as_f64().unwrap(), a[1].as_f64().unwrap());
                let (x, y) = if swap { (y, x) } else { (x + dx, y) };
                a[0] = x.into();
                a[1] = y.into();
            } else {
                a.iter_mut().for_each(|c| walk(c, swap, dx));
            }
        }
    }
    let mut doc = json(from);
    for f in doc["features"].as_array_mut().unwrap() {
        walk(&mut f["geometry"]["coordinates"], swap, dx);
    }
    std::fs::write(to, doc.to_string()).unwrap();
}

fn site_with_imagery(dir: &Path) -> PathBuf {
    let site = dir.join("site");
    ok(&[
        "simulate",
        "-q",
        "--seed",
        "5",
        "--size-m",
        "12",
        "--gsd",
        "0.02",
        "--imagery",
        "-o",
        s(&site),
    ]);
    site
}

/// Item 4: `--odm DIR` reads an ODM / WebODM project as ODM leaves it; the project
/// given to `--dsm` (or a folder to `detectability`) names the file inside to give.
#[test]
fn an_odm_project_is_read_as_odm_leaves_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let site = site_with_imagery(d);
    let odm = d.join("project");
    std::fs::create_dir_all(odm.join("odm_dem")).unwrap();
    std::fs::create_dir_all(odm.join("odm_orthophoto")).unwrap();
    std::fs::copy(site.join("dsm.tif"), odm.join("odm_dem/dsm.tif")).unwrap();
    std::fs::copy(
        site.join("ortho.tif"),
        odm.join("odm_orthophoto/odm_orthophoto.tif"),
    )
    .unwrap();
    let det = site.join("detections.geojson");
    let out = d.join("rep");
    let err = fails(&[
        "report",
        "--dsm",
        s(&odm),
        "--detections",
        s(&det),
        "-o",
        s(&out),
    ]);
    assert!(
        err.contains("is a folder")
            && err.contains(s(&odm.join("odm_dem/dsm.tif")))
            && err.contains("--odm"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run leaves no folder it made");
    let err = fails(&["detectability", s(&odm), "-o", s(&d.join("x.tif"))]);
    assert!(err.contains("odm_dem/dsm.tif"), "{err}");
    ok(&[
        "report",
        "-q",
        "--odm",
        s(&odm),
        "--detections",
        s(&det),
        "--zones",
        s(&site.join("zones.geojson")),
        "-o",
        s(&out),
    ]);
    let sum = json(&out.join("summary.json"));
    let role = |r: &str| -> String {
        sum["inputs"]
            .as_array()
            .unwrap()
            .iter()
            .find(|i| i["role"] == r)
            .map(|i| i["path"].as_str().unwrap().to_string())
            .unwrap_or_default()
    };
    assert!(role("dsm").ends_with("odm_dem/dsm.tif"), "{sum}");
    assert!(
        role("ortho").ends_with("odm_orthophoto/odm_orthophoto.tif"),
        "{sum}"
    );
    assert!(out.join("detectability.tif").is_file());
    // A folder of exports that is no ODM project: its DSM-named raster is proposed first.
    let export = d.join("export");
    std::fs::create_dir(&export).unwrap();
    std::fs::copy(site.join("ortho.tif"), export.join("ortho.tif")).unwrap();
    std::fs::copy(site.join("dsm.tif"), export.join("site_DEM.tif")).unwrap();
    let err = fails(&["detectability", s(&export), "-o", s(&d.join("x.tif"))]);
    let (dem, ortho) = (err.find("site_DEM.tif"), err.find("ortho.tif"));
    assert!(dem.is_some() && ortho.is_some() && dem < ortho, "{err}");
    // A project without its DSM says how ODM makes one.
    std::fs::remove_file(odm.join("odm_dem/dsm.tif")).unwrap();
    let err = fails(&[
        "report",
        "--odm",
        s(&odm),
        "--detections",
        s(&det),
        "-o",
        s(&d.join("r2")),
    ]);
    assert!(err.contains("no dsm.tif") && err.contains("--dsm"), "{err}");
}

/// Item 4: a GeoTIFF georeferenced only by its world file (.tfw) and .prj, as Metashape
/// and Pix4D can export it: GDAL reads the world file, clearsight the .prj.
#[test]
fn a_metashape_export_with_world_file_and_prj_is_read_as_is() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dsm = d.join("dem.tif");
    let (w, h) = (100usize, 100usize);
    {
        let driver = gdal::DriverManager::get_driver_by_name("GTiff").unwrap();
        let mut opts = gdal::cpl::CslStringList::new();
        opts.set_name_value("PROFILE", "BASELINE").unwrap();
        let ds = driver
            .create_with_band_type_with_options::<f32, _>(&dsm, w, h, 1, &opts)
            .unwrap();
        let mut buf = gdal::raster::Buffer::new((w, h), texture(w, h));
        ds.rasterband(1)
            .unwrap()
            .write((0, 0), (w, h), &mut buf)
            .unwrap();
    }
    // A world file names the centre of the top-left pixel.
    std::fs::write(
        d.join("dem.tfw"),
        "0.01\n0\n0\n-0.01\n500000.005\n5599999.995\n",
    )
    .unwrap();
    let ds = gdal::Dataset::open(&dsm).unwrap();
    assert!(
        ds.projection().is_empty(),
        "the test needs a GeoTIFF without its own CRS"
    );
    assert_eq!(
        ds.geo_transform().unwrap()[0],
        500_000.0,
        "GDAL reads the .tfw"
    );
    drop(ds);
    let out = d.join("det.tif");
    let err = fails(&["detectability", s(&dsm), "-o", s(&out)]);
    assert!(
        err.contains("no coordinate reference system") && err.contains(".prj"),
        "{err}"
    );
    let srs = SpatialRef::from_epsg(32636).unwrap();
    srs.morph_to_esri().unwrap();
    std::fs::write(d.join("dem.prj"), srs.to_wkt().unwrap()).unwrap();
    ok(&["detectability", "-q", s(&dsm), "-o", s(&out)]);
    let made = gdal::Dataset::open(&out).unwrap();
    let mut crs = made.spatial_ref().unwrap();
    crs.auto_identify_epsg().unwrap();
    assert_eq!(crs.auth_code().unwrap(), 32636);
    assert_eq!(made.geo_transform().unwrap()[0], 500_000.0);
    assert_eq!(made.geo_transform().unwrap()[3], 5_600_000.0);
    // The world file and the .prj are pinned in the manifest as inputs.
    let manifest = std::fs::read_to_string(d.join("det.tif.manifest.json")).unwrap();
    assert!(
        manifest.contains("dem.tfw") && manifest.contains("dem.prj"),
        "{manifest}"
    );
}

/// Item 4: a DSM pixel coarser than the object is tall is refused (naming the figure
/// and the fixes, leaving no folder it made); one of a few pixels is warned about.
#[test]
fn a_coarse_gsd_is_warned_about_and_refused_where_meaningless() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dsm = d.join("odm_default.tif");
    let gt = [500_000.0, 0.05, 0.0, 5_600_000.0, 0.0, -0.05];
    write_f32(
        &dsm,
        120,
        120,
        texture(120, 120),
        Some(gt),
        Some(&utm36()),
        None,
    );
    let out = d.join("new/folder/det.tif");
    let err = fails(&["detectability", s(&dsm), "-o", s(&out)]);
    for needle in [
        "odm_default.tif",
        "5 cm per pixel",
        "2 cm tall",
        "0.4 pixels",
        "--allow-coarse-gsd",
        "--object-height",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    assert!(
        !d.join("new").exists(),
        "a refused run leaves no folder it made"
    );
    // The forecast reads the DSM the same way.
    let fc = d.join("forecast/out");
    let err = fails(&[
        "forecast",
        s(&dsm),
        "--growth",
        "1cm/day",
        "--days",
        "7",
        "--grid",
        "2m",
        "-o",
        s(&fc),
    ]);
    assert!(
        err.contains("0.4 pixels") && err.contains("--allow-coarse-gsd"),
        "{err}"
    );
    assert!(
        !d.join("forecast").exists(),
        "a refused run leaves no folder it made"
    );
    // An 8 cm object spans 1.6 pixels: made, and warned about at the end of the run.
    let o = ok(&[
        "detectability",
        s(&dsm),
        "--object-height",
        "8cm",
        "-o",
        s(&out),
    ]);
    let e = stderr(&o);
    let last = e.lines().last().unwrap_or_default();
    assert!(
        last.starts_with("warning:") && last.contains("1.6 pixels"),
        "{e}"
    );
    // Insisting makes the map and says so.
    let o = ok(&[
        "--force",
        "detectability",
        s(&dsm),
        "--allow-coarse-gsd",
        "-o",
        s(&out),
    ]);
    assert!(stderr(&o).contains("made anyway"), "{}", stderr(&o));
    let q = ok(&[
        "-q",
        "--force",
        "detectability",
        s(&dsm),
        "--allow-coarse-gsd",
        "-o",
        s(&out),
    ]);
    assert!(!stderr(&q).contains("warning"), "{}", stderr(&q));
}

/// Item 5: zones or detections that miss the raster say where they lie, and whether
/// they would meet it with latitude and longitude swapped.
#[test]
fn inputs_that_miss_the_raster_say_where_and_whether_swapped() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let site = small_site(d, 3, 20, "0.02");
    let (dsm, det, zones) = (
        site.join("dsm.tif"),
        site.join("detections.geojson"),
        site.join("zones.geojson"),
    );
    let swapped = d.join("zones_latlon.geojson");
    rewrite(&zones, &swapped, true, 0.0);
    let out = d.join("out/site");
    let err = fails(&[
        "report",
        "--dsm",
        s(&dsm),
        "--detections",
        s(&det),
        "--zones",
        s(&swapped),
        "-o",
        s(&out),
    ]);
    for needle in [
        "none of the 5 zones",
        "km",
        "swapped",
        "latitude before longitude",
        "SwapCoordinates",
        "zones_latlon_xy.geojson",
    ] {
        assert!(err.contains(needle), "{needle}: {err}");
    }
    assert!(
        !d.join("out").exists(),
        "a failed run leaves no folder it made"
    );
    // Shifted 0.1° east (about 7 km at 50.5° N): where, and no word of swapping.
    let east = d.join("zones_east.geojson");
    rewrite(&zones, &east, false, 0.1);
    let err = fails(&[
        "report",
        "--dsm",
        s(&dsm),
        "--detections",
        s(&det),
        "--zones",
        s(&east),
        "-o",
        s(&out),
    ]);
    assert!(err.contains("km east of the raster"), "{err}");
    let km: f64 = err
        .split(" km east")
        .next()
        .and_then(|t| t.rsplit(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no distance in {err}"));
    assert!((6.5..7.5).contains(&km), "{km} km: {err}");
    assert!(
        !err.contains("swapped") && err.contains("--zones-crs"),
        "{err}"
    );
    // One zone and one detection of five off the raster: the warnings say where.
    let mut mixed = json(&zones);
    let mut far = json(&east)["features"][0].clone();
    far["properties"]["name"] = "Far".into();
    far["properties"]["id"] = "far".into();
    mixed["features"].as_array_mut().unwrap().push(far);
    let mixed_zones = d.join("zones_mixed.geojson");
    std::fs::write(&mixed_zones, mixed.to_string()).unwrap();
    let mut dets_far = json(&det);
    let moved = d.join("one_det.geojson");
    let mut one = dets_far.clone();
    one["features"] = Value::Array(vec![dets_far["features"][0].clone()]);
    std::fs::write(&moved, one.to_string()).unwrap();
    let moved_east = d.join("one_det_east.geojson");
    rewrite(&moved, &moved_east, false, 0.1);
    let far_det = json(&moved_east)["features"][0].clone();
    dets_far["features"].as_array_mut().unwrap().push(far_det);
    let mixed_dets = d.join("dets_mixed.geojson");
    std::fs::write(&mixed_dets, dets_far.to_string()).unwrap();
    let rep = d.join("mixed");
    ok(&[
        "report",
        "-q",
        "--dsm",
        s(&dsm),
        "--detections",
        s(&mixed_dets),
        "--zones",
        s(&mixed_zones),
        "-o",
        s(&rep),
    ]);
    let w = json(&rep.join("summary.json"))["warnings"].to_string();
    assert!(w.contains("left out: Far (they lie 7."), "{w}");
    assert!(w.contains("are not used (they lie 7."), "{w}");
    // The forecast says where, too.
    let err = fails(&[
        "forecast",
        s(&dsm),
        "--growth",
        "1cm/day",
        "--days",
        "7",
        "--zones",
        s(&east),
        "-o",
        s(&d.join("fc")),
    ]);
    assert!(err.contains("km east of the raster"), "{err}");
    // Detections given latitude first.
    let dets = d.join("detections_latlon.geojson");
    rewrite(&det, &dets, true, 0.0);
    let err = fails(&[
        "report",
        "--dsm",
        s(&dsm),
        "--detections",
        s(&dets),
        "--zones",
        s(&zones),
        "-o",
        s(&out),
    ]);
    assert!(
        err.contains("detections lie outside") && err.contains("swapped"),
        "{err}"
    );
    // The fix the message gives works: GDAL swaps the axes back.
    let fixed = d.join("zones_latlon_xy.geojson");
    let status = std::process::Command::new("ogr2ogr")
        .args(["-dialect", "SQLite", "-sql"])
        .arg("SELECT SwapCoordinates(geometry) AS geometry, * FROM \"zones_latlon\"")
        .args([s(&fixed), s(&swapped)])
        .status();
    if status.is_ok_and(|st| st.success()) {
        ok(&[
            "report",
            "-q",
            "--dsm",
            s(&dsm),
            "--detections",
            s(&det),
            "--zones",
            s(&fixed),
            "-o",
            s(&out),
        ]);
    }
}

/// Item 5: the refusal of a raster in degrees proposes the UTM zone of its centre and
/// the file's own name.
#[test]
fn the_geographic_crs_refusal_names_the_utm_zone_and_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let wkt = SpatialRef::from_epsg(4326).unwrap().to_wkt().unwrap();
    for (name, lon, lat, epsg, zone) in [
        ("hesse_dem.tif", 10.2, 50.1, "EPSG:32632", "32N"),
        ("lima_dem.tif", -77.0, -12.0, "EPSG:32718", "18S"),
    ] {
        let p = dir.path().join(name);
        let gt = [lon, 1e-7, 0.0, lat, 0.0, -1e-7];
        write_f32(&p, 20, 20, texture(20, 20), Some(gt), Some(&wkt), None);
        let err = fails(&["detectability", s(&p), "-o", s(&dir.path().join("o.tif"))]);
        let target =
            p.with_file_name(name.replace(".tif", &format!("_utm{}.tif", zone.to_lowercase())));
        for needle in [epsg, &format!("UTM zone {zone}"), s(&p), s(&target)] {
            assert!(err.contains(needle), "{needle}: {err}");
        }
        assert!(!err.contains("32636") && !err.contains("in.tif"), "{err}");
    }
}

/// The imagery site's tiles copied to `dir/tiles`, for changing.
fn copy_tiles(site: &Path, dir: &Path) -> PathBuf {
    let tiles = dir.join("tiles");
    for sub in ["images", "labels"] {
        std::fs::create_dir_all(tiles.join(sub)).unwrap();
        for e in std::fs::read_dir(site.join("tiles").join(sub)).unwrap() {
            let p = e.unwrap().path();
            std::fs::copy(&p, tiles.join(sub).join(p.file_name().unwrap())).unwrap();
        }
    }
    std::fs::copy(site.join("tiles/data.yaml"), tiles.join("data.yaml")).unwrap();
    tiles
}

fn labels(tiles: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(tiles.join("labels"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    v.sort();
    v
}

/// Item 5: YOLO labels find their image whatever the case (with a warning), every
/// label without an image is named at once, and labels without confidences are named
/// in YOLO's words.
#[test]
fn yolo_labels_by_name_and_confidences_in_the_imports_words() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let site = site_with_imagery(d);
    let tiles = copy_tiles(&site, d);
    let import = |out: &Path| {
        clearsight(&[
            "import",
            "--yolo",
            s(&tiles.join("labels")),
            "--images",
            s(&tiles.join("images")),
            "--images-crs",
            "EPSG:32636",
            "-o",
            s(out),
            "--force",
        ])
    };
    let first = import(&d.join("a.geojson"));
    assert!(first.status.success(), "{}", stderr(&first));
    let n = json(&d.join("a.geojson"))["features"]
        .as_array()
        .unwrap()
        .len();
    let label = labels(&tiles)[0].clone();
    let upper = label.with_file_name(
        label
            .file_name()
            .unwrap()
            .to_string_lossy()
            .to_uppercase()
            .replace(".TXT", ".txt"),
    );
    std::fs::rename(&label, &upper).unwrap();
    let o = import(&d.join("b.geojson"));
    assert!(o.status.success(), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("when case is ignored")
            && e.contains(&upper.file_name().unwrap().to_string_lossy().to_string()),
        "{e}"
    );
    assert_eq!(
        json(&d.join("b.geojson"))["features"]
            .as_array()
            .unwrap()
            .len(),
        n
    );
    // Two labels of tiles that are gone: both named in one refusal.
    for g in ["ghost_a.txt", "ghost_b.txt"] {
        std::fs::write(tiles.join("labels").join(g), "0 0.5 0.5 0.1 0.1 0.9\n").unwrap();
    }
    let o = import(&d.join("c.geojson"));
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("2 of the label files")
            && e.contains("ghost_a.txt")
            && e.contains("ghost_b.txt"),
        "{e}"
    );
    for g in ["ghost_a.txt", "ghost_b.txt"] {
        std::fs::remove_file(tiles.join("labels").join(g)).unwrap();
    }
    // Labels without their confidence (five fields).
    for l in labels(&tiles) {
        let text: String = std::fs::read_to_string(&l)
            .unwrap()
            .lines()
            .map(|line| {
                line.split_whitespace()
                    .take(5)
                    .collect::<Vec<_>>()
                    .join(" ")
                    + "\n"
            })
            .collect();
        std::fs::write(&l, text).unwrap();
    }
    let o = import(&d.join("d.geojson"));
    assert!(
        stderr(&o).contains("YOLO label lines have no confidence"),
        "{}",
        stderr(&o)
    );
    let out = d.join("rep");
    ok(&[
        "report",
        "-q",
        "--yolo",
        s(&tiles.join("labels")),
        "--images",
        s(&tiles.join("images")),
        "--images-crs",
        "EPSG:32636",
        "--dsm",
        s(&site.join("dsm.tif")),
        "-o",
        s(&out),
    ]);
    let w = json(&out.join("summary.json"))["warnings"].to_string();
    assert!(
        w.contains("YOLO label lines have no confidence") && w.contains("when case is ignored"),
        "{w}"
    );
    assert!(!w.contains("'score' or 'confidence' property"), "{w}");
}

/// Item 6: every warning summary.json records is printed at the end of the run, in
/// its order, unless -q.
#[test]
fn warnings_are_printed_at_the_end_unless_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let site = small_site(dir.path(), 4, 10, "0.02");
    let out = dir.path().join("rep");
    let (dsm, det) = (site.join("dsm.tif"), site.join("detections.geojson"));
    let args = [
        "report",
        "--dsm",
        s(&dsm),
        "--detections",
        s(&det),
        "--min-score",
        "0.6",
        "-o",
        s(&out),
    ];
    let o = ok(&args);
    let warnings: Vec<String> = json(&out.join("summary.json"))["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap().to_string())
        .collect();
    assert!(warnings.len() >= 2, "{warnings:?}");
    let e = stderr(&o);
    let printed: Vec<&str> = e
        .lines()
        .rev()
        .take(warnings.len())
        .collect::<Vec<_>>()
        .into_iter()
        .rev()
        .collect();
    let expected: Vec<String> = warnings.iter().map(|w| format!("warning: {w}")).collect();
    assert_eq!(printed, expected, "{e}");
    assert!(e.contains(&format!("{} warnings", warnings.len())), "{e}");
    let mut quiet = vec!["-q", "--force"];
    quiet.extend_from_slice(&args);
    let q = ok(&quiet);
    assert!(!stderr(&q).contains("warning"), "{}", stderr(&q));
}

/// Item 6 and 7: `batch --model M` (or `-- --model M`) gives every site without a
/// model of its own that model; each site's warnings are counted on stdout and listed
/// in the status file.
#[test]
fn batch_applies_a_default_model_and_reports_each_sites_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for seed in [1, 2] {
        ok(&[
            "simulate",
            "-q",
            "--seed",
            &seed.to_string(),
            "--size-m",
            "10",
            "--gsd",
            "0.02",
            "-o",
            s(&d.join(format!("sim{seed}"))),
        ]);
    }
    let model = d.join("team-model.toml");
    let text = std::fs::read_to_string(root().join("samples/recall-model.toml"))
        .unwrap()
        .replacen("detector = \"", "detector = \"team default: ", 1);
    std::fs::write(&model, text).unwrap();
    let csv = d.join("sites.csv");
    std::fs::write(
        &csv,
        "name,dsm,detections,zones\nnorth,sim1/dsm.tif,sim1/detections.geojson,sim1/zones.geojson\nsouth,sim2/dsm.tif,sim2/detections.geojson,sim2/zones.geojson\n",
    )
    .unwrap();
    for (out, extra) in [
        (d.join("out1"), vec!["--model", s(&model)]),
        (d.join("out2"), vec!["--", "--model", "team-model.toml"]),
    ] {
        let mut args = vec!["batch", s(&csv), "-o", s(&out)];
        args.extend(extra);
        let o = ok(&args);
        let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
        let status = json(&out.join(".batch/status-1-of-1.json"));
        for (i, site) in ["north", "south"].iter().enumerate() {
            let sum = json(&out.join(site).join("summary.json"));
            assert!(
                sum["model"]["detector"]
                    .as_str()
                    .unwrap()
                    .starts_with("team default"),
                "{site}: {}",
                sum["model"]
            );
            let n = sum["warnings"].as_array().unwrap().len();
            assert!(n > 0, "the sites' detections have classes of their own");
            let line = stdout.lines().find(|l| l.contains(site)).unwrap();
            assert!(line.contains(&format!("({n} warning")), "{line}");
            assert_eq!(status["sites"][i]["warnings"], sum["warnings"], "{status}");
        }
    }
    let err = fails(&[
        "batch",
        s(&csv),
        "-o",
        s(&d.join("o3")),
        "--model",
        s(&model),
        "--",
        "--model",
        "x.toml",
    ]);
    assert!(err.contains("twice"), "{err}");
}

/// Item 7: `report --force` over an earlier run removes what this run does not write
/// again (signature, truth, a bag's files), so the folder verifies.
#[test]
fn a_forced_rerun_leaves_nothing_stale() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let key = d.join("team.key");
    ok(&["keygen", "-q", "-o", s(&key)]);
    let site = small_site(d, 6, 10, "0.02");
    let out = d.join("rep");
    report_site(
        &site,
        &out,
        &["--sign", s(&key), "--truth", s(&site.join("truth.geojson"))],
    );
    assert!(out.join("manifest.json.minisig").is_file() && out.join("truth.geojson").is_file());
    report_site(&site, &out, &["--force"]);
    assert!(
        !out.join("manifest.json.minisig").exists(),
        "{:?}",
        listing(&out)
    );
    assert!(!out.join("truth.geojson").exists(), "{:?}", listing(&out));
    ok(&["verify", s(&out)]);
    // An earlier bag, rerun as a plain folder: its tag files and data/ go.
    let bag = d.join("bag");
    report_site(&site, &bag, &["--bagit"]);
    assert!(bag.join("bagit.txt").is_file());
    report_site(&site, &bag, &["--force"]);
    assert_eq!(
        listing(&bag),
        [
            "detectability.qml",
            "detectability.tif",
            "detections.geojson",
            "manifest.json",
            "report.gpkg",
            "report.html",
            "report.qgz",
            "summary.json",
            "zones.csv",
            "zones.geojson"
        ]
    );
    ok(&["verify", s(&bag)]);
    // And a plain folder rerun as a bag: the plain layout's files go from its root.
    report_site(&site, &bag, &["--force", "--bagit"]);
    assert!(!bag.join("report.html").exists() && bag.join("data/report.html").is_file());
    ok(&["verify", s(&bag)]);
}

/// Item 5: projected coordinates in a file read as longitude/latitude are told the
/// raster's own CRS to give, not a fixed example.
#[test]
fn projected_coordinates_without_a_crs_are_told_the_rasters() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let dsm = d.join("dsm.tif");
    let wkt = SpatialRef::from_epsg(32632).unwrap().to_wkt().unwrap();
    let gt = [600_000.0, 0.01, 0.0, 5_550_000.0, 0.0, -0.01];
    write_f32(
        &dsm,
        120,
        120,
        texture(120, 120),
        Some(gt),
        Some(&wkt),
        None,
    );
    let geojson = d.join("dets.geojson");
    std::fs::write(
        &geojson,
        r#"{"type":"FeatureCollection","features":[{"type":"Feature","properties":{"score":0.9},"geometry":{"type":"Point","coordinates":[600000.5,5549999.5]}}]}"#,
    )
    .unwrap();
    let csv = d.join("dets.csv");
    std::fs::write(&csv, "x,y,score\n600000.5,5549999.5,0.9\n").unwrap();
    for dets in [&geojson, &csv] {
        let err = fails(&[
            "report",
            "--dsm",
            s(&dsm),
            "--detections",
            s(dets),
            "-o",
            s(&d.join("rep")),
        ]);
        assert!(
            err.contains("--vector-crs (most likely the raster's, EPSG:32632)"),
            "{err}"
        );
    }
}

/// `report --help` groups its options the way a user looks for them, general options
/// last, and every length's default carries its unit.
#[test]
fn report_help_groups_options_and_gives_units() {
    let out = ok(&["report", "--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    let at = |heading: &str| {
        help.find(&format!("\n{heading}:\n"))
            .unwrap_or_else(|| panic!("no {heading} group in\n{help}"))
    };
    let (inputs, method, outputs, evidence, general) = (
        at("Inputs"),
        at("Method"),
        at("Outputs"),
        at("Evidence"),
        at("General"),
    );
    assert!(inputs < method && method < outputs && outputs < evidence && evidence < general);
    let group_of = |flag: &str| {
        // Past the usage line, which names the required ones too.
        let i = inputs
            + help[inputs..]
                .find(flag)
                .unwrap_or_else(|| panic!("no {flag}"));
        [
            ("Inputs", inputs),
            ("Method", method),
            ("Outputs", outputs),
            ("Evidence", evidence),
            ("General", general),
        ]
        .iter()
        .rfind(|(_, start)| *start < i)
        .map(|(name, _)| *name)
        .unwrap()
    };
    assert_eq!(group_of("--dsm <DSM>"), "Inputs");
    assert_eq!(group_of("--zones <ZONES>"), "Inputs");
    assert_eq!(group_of("--map-as-is"), "Method");
    assert_eq!(group_of("--sigma <LENGTH>"), "Method");
    assert_eq!(group_of("--output <OUTPUT>"), "Outputs");
    assert_eq!(group_of("--sign <KEY>"), "Evidence");
    assert_eq!(group_of("--quiet"), "General");
    for default in ["[default: 0.125m]", "[default: 0.5m]"] {
        assert!(help.contains(default), "{default} missing");
    }
    assert!(!help.contains("instead of Deriche"), "stale wording");
}

/// The heading of the group `flag` is listed under in `help` (past the usage line).
fn group_of<'h>(help: &'h str, flag: &str) -> &'h str {
    let usage = help.find("Usage:").unwrap();
    let body = usage + help[usage..].find("\n\n").unwrap();
    let at = body
        + help[body..]
            .find(&format!(" {flag}"))
            .unwrap_or_else(|| panic!("no {flag} in\n{help}"));
    let heading_end = help[..at].rfind(":\n").unwrap();
    let heading_start = help[..heading_end].rfind('\n').unwrap() + 1;
    &help[heading_start..heading_end]
}

/// Every command groups its options in the same order as `report` (inputs, method,
/// outputs, evidence, general), with units in the defaults that have one, and names
/// its required inputs in its usage line.
#[test]
fn every_command_groups_its_options_in_one_order() {
    // (command, its groups in order, (flag, the group it is in))
    type Groups<'a> = (&'a str, &'a [&'a str], &'a [(&'a str, &'a str)]);
    let commands: [Groups; 9] = [
        (
            "detectability",
            &["Inputs", "Method", "Outputs", "General"],
            &[("--sigma", "Method"), ("--output", "Outputs")],
        ),
        (
            "forecast",
            &["Inputs", "Method", "Outputs", "Evidence", "General"],
            &[("--growth", "Method"), ("--sign", "Evidence")],
        ),
        (
            "programme",
            &["Inputs", "Method", "Outputs", "Evidence", "General"],
            &[
                ("--exclude-failing", "Inputs"),
                ("--window", "Method"),
                ("--output", "Outputs"),
                ("--sign", "Evidence"),
                ("--force", "General"),
            ],
        ),
        (
            "batch",
            &["Inputs", "Outputs", "General"],
            &[
                ("--model", "Inputs"),
                ("--output", "Outputs"),
                ("--jobs", "General"),
                ("--shard", "General"),
            ],
        ),
        (
            "verify",
            &["Evidence", "General"],
            &[("--pubkey", "Evidence"), ("--inputs", "Evidence")],
        ),
        (
            "keygen",
            &["Outputs", "General"],
            &[("--output", "Outputs")],
        ),
        (
            "simulate",
            &["Method", "Outputs", "General"],
            &[("--gsd", "Method"), ("--imagery", "Outputs")],
        ),
        (
            "import",
            &["Inputs", "Method", "Outputs", "General"],
            &[
                ("--yolo", "Inputs"),
                ("--merge-ios", "Method"),
                ("--output", "Outputs"),
                ("--quiet", "General"),
            ],
        ),
        (
            "occlude",
            &["Inputs", "Method", "Outputs", "General"],
            &[
                ("--pairs", "Inputs"),
                ("--density", "Method"),
                ("--count", "Outputs"),
                ("--output", "Outputs"),
            ],
        ),
    ];
    for (command, groups, flags) in commands {
        let out = ok(&[command, "--help"]);
        let help = String::from_utf8_lossy(&out.stdout);
        let at: Vec<usize> = groups
            .iter()
            .map(|g| {
                help.find(&format!("\n{g}:\n"))
                    .unwrap_or_else(|| panic!("{command}: no {g} group in\n{help}"))
            })
            .collect();
        assert!(at.windows(2).all(|w| w[0] < w[1]), "{command}: {help}");
        for (flag, group) in flags {
            assert_eq!(group_of(&help, flag), *group, "{command} {flag}: {help}");
        }
        if ["detectability", "forecast"].contains(&command) {
            assert!(
                help.contains("[default: 0.125m]"),
                "{command}: σ without its unit"
            );
        }
    }
    let help =
        |command: &str| String::from_utf8_lossy(&ok(&[command, "--help"]).stdout).into_owned();
    let simulate = help("simulate");
    for default in ["[default: 0.01m]", "[default: 40m]"] {
        assert!(simulate.contains(default), "simulate: {default} missing");
    }
    // The usage line names what must be given.
    let usage = |command: &str| {
        let h = help(command);
        h.lines()
            .find(|l| l.starts_with("Usage:"))
            .unwrap()
            .to_string()
    };
    for (command, required) in [
        ("import", &["--yolo", "--coco", "--images", "--output"][..]),
        ("occlude", &["--image", "--mask", "--pairs", "--output"]),
        (
            "report",
            &[
                "--detections",
                "--yolo",
                "--dsm",
                "--detectability",
                "--output",
            ],
        ),
        ("programme", &["<DIR>", "--output"]),
        ("batch", &["<SITES.csv>", "--output"]),
        ("verify", &["<TARGET>"]),
        ("keygen", &["--output"]),
    ] {
        let u = usage(command);
        for r in required {
            assert!(u.contains(r), "{command}: {r} not in {u}");
        }
    }
    // A simulated site's side given with its unit is the same site.
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    ok(&[
        "simulate",
        "-q",
        "--size-m",
        "6",
        "--gsd",
        "0.02",
        "-o",
        s(&a),
    ]);
    ok(&[
        "simulate",
        "-q",
        "--size-m",
        "600cm",
        "--gsd",
        "2cm",
        "-o",
        s(&b),
    ]);
    assert_eq!(
        std::fs::read(a.join("dsm.tif")).unwrap(),
        std::fs::read(b.join("dsm.tif")).unwrap()
    );
}

/// `keygen` makes the folder its key goes in, and `-q` silences it.
#[test]
fn keygen_makes_its_folder_and_is_quiet_with_q() {
    let dir = tempfile::tempdir().unwrap();
    let key = dir.path().join("keys/team/a.key");
    let out = ok(&["keygen", "-o", s(&key)]);
    assert!(key.is_file() && key.with_extension("key.pub").is_file());
    assert!(String::from_utf8_lossy(&out.stderr).contains("wrote"));
    let quiet = dir.path().join("more/b.key");
    let out = ok(&["keygen", "-q", "-o", s(&quiet)]);
    assert!(quiet.is_file());
    assert!(
        out.stdout.is_empty() && out.stderr.is_empty(),
        "-q prints nothing: {}",
        stderr(&out)
    );
    // A folder that cannot be made is a clear error, and nothing is written.
    let file = dir.path().join("plain");
    std::fs::write(&file, "x").unwrap();
    let e = fails(&["keygen", "-q", "-o", s(&file.join("k.key"))]);
    assert!(e.contains("plain") && e.contains("folder"), "{e}");
    assert_eq!(std::fs::read(&file).unwrap(), b"x");
}

/// `verify` writes nothing: `--force` there is refused as a command-line error, not
/// silently ignored.
#[test]
fn verify_refuses_force_which_it_could_not_honour() {
    let dir = tempfile::tempdir().unwrap();
    let site = dir.path().join("site");
    ok(&[
        "simulate",
        "-q",
        "--size-m",
        "4",
        "--gsd",
        "0.02",
        "-o",
        s(&site),
    ]);
    ok(&["verify", "-q", s(&site)]);
    for args in [
        ["verify", "--force", s(&site)],
        ["--force", "verify", s(&site)],
    ] {
        let out = clearsight(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", stderr(&out));
        let e = stderr(&out);
        assert!(e.contains("--force does not apply to verify"), "{e}");
        assert!(out.stdout.is_empty(), "nothing verified: {e}");
    }
    let help = String::from_utf8_lossy(&ok(&["verify", "--help"]).stdout).into_owned();
    assert!(
        help.contains("--force") && help.contains("is refused here"),
        "{help}"
    );
}

/// `calibrate --help` groups its options as the other commands do, and its usage line
/// names the inputs of which one is required.
#[test]
fn calibrate_help_groups_options_and_names_its_inputs() {
    let out = ok(&["calibrate", "--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    let at: Vec<usize> = ["Inputs", "Method", "Outputs", "General"]
        .iter()
        .map(|g| {
            help.find(&format!("\n{g}:\n"))
                .unwrap_or_else(|| panic!("no {g} group in\n{help}"))
        })
        .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{help}");
    let usage = help.lines().find(|l| l.starts_with("Usage:")).unwrap();
    assert!(
        usage.contains("<--results <CSV>|--field <DIR>|--field-table <CSV>>"),
        "{usage}"
    );
    let method = &help[at[1]..at[2]];
    assert!(method.contains("--height <LENGTH>") && method.contains("Default 2cm"));
}
