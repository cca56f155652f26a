//! The outputs as QGIS opens them, and the QGIS plugin as QGIS runs it: real QGIS,
//! headless (Debian's `qgis` and `python3-qgis`, installed by `.ci/setup`).
//!
//! - report.qgz loads with every layer valid, in order, in the site's CRS, each with its
//!   style (zones graduated and labelled, items categorised, the raster pseudocolour), the
//!   GeoPackage's layers load their default styles from `layer_styles`, detectability.tif
//!   its `.qml`; QGIS renders the detectability of known cells in the ramp's colours.
//! - Every GeoTIFF a command writes has its `.qml`, showing the band that matters.
//! - The plugin zip, installed as the plugin manager installs it, runs
//!   `qgis_process run clearsight:report` on the shipped sample.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use clearsight::style::ramp;
use clearsight::style::vector::ZONE_PER_HA_FIELD;
use common::qgis::{python, run_qgis_process};
use common::{ok, root};
use gdal::Metadata;
use serde_json::Value;

/// The sample site's file `name`.
fn sample(name: &str) -> String {
    root()
        .join("samples/demo-site")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

/// Runs tests/qgis/check_project.py on a report folder: what QGIS made of it.
fn qgis_view(folder: &Path, points: &[[f64; 3]], png: &Path) -> Value {
    let script = root().join("tests/qgis/check_project.py");
    let out = Command::new(python())
        .arg(&script)
        .arg(folder)
        .arg(serde_json::to_string(points).unwrap())
        .arg(png)
        .env("QT_QPA_PLATFORM", "offscreen")
        .env("GDAL_PAM_ENABLED", "NO")
        .output()
        .expect("run python3 with qgis");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "check_project.py failed:\n{}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

/// The detectability raster's cells: centre (x, y), half a cell, and value, for the
/// valid ones.
fn cells(raster: &str) -> Vec<([f64; 3], f64)> {
    let ds = gdal::Dataset::open(raster).unwrap();
    let g = ds.geo_transform().unwrap();
    let band = ds.rasterband(1).unwrap();
    let (w, h) = ds.raster_size();
    let nodata = band.no_data_value();
    let values = band
        .read_as::<f32>((0, 0), (w, h), (w, h), None)
        .unwrap()
        .data()
        .to_vec();
    let mut out = Vec::new();
    for r in 0..h {
        for c in 0..w {
            let v = values[r * w + c];
            if v.is_nan() || Some(f64::from(v)) == nodata {
                continue;
            }
            let x = g[0] + (c as f64 + 0.5) * g[1];
            let y = g[3] + (r as f64 + 0.5) * g[5];
            out.push(([x, y, g[1].abs() / 4.0], f64::from(v)));
        }
    }
    out
}

/// The layer of `view["layers"]` named `name`.
fn layer<'a>(view: &'a Value, name: &str) -> &'a Value {
    view["layers"]
        .as_array()
        .unwrap()
        .iter()
        .find(|l| l["name"] == name)
        .unwrap_or_else(|| panic!("no layer {name}: {view}"))
}

/// Whether two colours differ by at most 2 in every channel (QGIS's and the ramp's
/// rounding).
fn close(got: &Value, want: [u8; 3]) -> bool {
    (0..3).all(|i| (got[i].as_i64().unwrap() - i64::from(want[i])).abs() <= 2)
        && got[3].as_i64() == Some(255)
}

/// The manifest's output entry for `path`.
fn manifest_output(folder: &Path, path: &str) -> Value {
    let m: Value =
        serde_json::from_slice(&std::fs::read(folder.join("manifest.json")).unwrap()).unwrap();
    m["outputs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o["path"] == path)
        .cloned()
        .unwrap_or_else(|| panic!("{path} not in the manifest: {m}"))
}

#[test]
fn report_qgz_opens_styled_in_qgis_and_draws_the_ramp() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let model = root().join("samples/recall-model.toml");
    ok(&[
        "report",
        "-q",
        "--dsm",
        &sample("dsm.tif"),
        "--detections",
        &sample("detections.geojson"),
        "--zones",
        &sample("zones.geojson"),
        "--truth",
        &sample("truth.geojson"),
        "--model",
        model.to_str().unwrap(),
        "--site",
        "Demo site",
        "-o",
        out.to_str().unwrap(),
    ]);
    // Three cells of the map QGIS draws (the GeoPackage's raster): the least, the median
    // and the most detectable.
    let gpkg_raster = format!("GPKG:{}:detectability", out.join("report.gpkg").display());
    let mut all = cells(&gpkg_raster);
    all.sort_by(|a, b| a.1.total_cmp(&b.1));
    let picked = [all[0], all[all.len() / 2], all[all.len() - 1]];
    assert!(
        picked[2].1 - picked[0].1 > 0.5,
        "the sample spans the ramp: {picked:?}"
    );
    let points: Vec<[f64; 3]> = picked.iter().map(|p| p.0).collect();
    let png = dir.path().join("project.png");
    let view = qgis_view(&out, &points, &png);

    assert_eq!(view["read"], true, "{view}");
    assert_eq!(view["crs"], "EPSG:32636", "the site's CRS");
    assert_eq!(view["title"], "Demo site");
    let names: Vec<&str> = view["layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    // The layer list shows the top first: truth over detections over zones over the map.
    assert_eq!(names, ["truth", "detections", "zones", "detectability"]);
    for l in view["layers"].as_array().unwrap() {
        assert_eq!(l["valid"], true, "{l}");
        let source = l["source"].as_str().unwrap();
        assert!(
            source.contains(out.join("report.gpkg").to_str().unwrap()),
            "the relative path resolves beside the project: {source}"
        );
    }
    let zones = layer(&view, "zones");
    assert_eq!(zones["renderer"], "graduatedSymbol");
    assert!(
        zones["attribute"]
            .as_str()
            .unwrap()
            .contains(ZONE_PER_HA_FIELD),
        "{zones}"
    );
    assert_eq!(zones["classes"], 5);
    assert_eq!(zones["labels"], true);
    assert_eq!(zones["features"], 5);
    for items in ["detections", "truth"] {
        let l = layer(&view, items);
        assert_eq!(l["renderer"], "categorizedSymbol", "{l}");
        assert!(l["attribute"].as_str().unwrap().contains("status"), "{l}");
        assert!(l["classes"].as_i64().unwrap() >= 3, "{l}");
    }
    let map = layer(&view, "detectability");
    assert_eq!(map["renderer"], "singlebandpseudocolor");
    assert_eq!(map["band"], 1);
    assert_eq!(map["opacity"], 1.0, "no orthomosaic under it");

    // The GeoPackage's own layers load their default style from layer_styles.
    assert_eq!(view["gpkg"]["zones"]["renderer"], "graduatedSymbol");
    assert_eq!(view["gpkg"]["zones"]["labels"], true);
    assert_eq!(view["gpkg"]["detections"]["renderer"], "categorizedSymbol");
    assert_eq!(view["gpkg"]["truth"]["renderer"], "categorizedSymbol");
    // detectability.tif loads its .qml: the reference class (PFM-1, the first) is band 3
    // (after Hv and its Fcover).
    assert_eq!(view["tif"]["renderer"], "singlebandpseudocolor");
    assert_eq!(view["tif"]["band"], 3);

    // Each cell is drawn in the ramp's colour of its value, by the project and by the
    // GeoTIFF with its sidecar.
    for (i, (_, v)) in picked.iter().enumerate() {
        let want = ramp::colour(*v);
        let got = &view["colours"][i];
        assert!(
            close(got, want),
            "cell {i} = {v}: QGIS drew {got}, the ramp {want:?}"
        );
        let got = &view["tif_colours"][i];
        assert!(close(got, want), "tif cell {i} = {v}: {got} vs {want:?}");
    }
    assert_ne!(view["colours"][0], view["colours"][2]);
    assert_eq!(view["full_png"], true);
    let png_bytes = std::fs::read(&png).unwrap();
    assert!(png_bytes.starts_with(b"\x89PNG"), "a PNG");

    // The project and the sidecar are outputs of the bundle, hashed like the others.
    for path in ["report.qgz", "detectability.qml"] {
        let o = manifest_output(&out, path);
        let bytes = std::fs::read(out.join(path)).unwrap();
        use sha2::Digest;
        let sha = format!("{:x}", sha2::Sha256::digest(&bytes));
        assert_eq!(o["sha256"], sha.as_str(), "{o}");
    }
    ok(&["verify", out.to_str().unwrap()]);
}

/// A QGIS Python one-liner's answer: each raster's renderer type and band.
fn raster_styles(paths: &[&Path]) -> Vec<(String, i64)> {
    let script = "import os, sys, json\n\
        from qgis.core import QgsApplication, QgsRasterLayer\n\
        app = QgsApplication([], False); app.initQgis()\n\
        out = []\n\
        for p in sys.argv[1:]:\n\
        \x20   layer = QgsRasterLayer(p, 'x')\n\
        \x20   r = layer.renderer()\n\
        \x20   out.append([r.type(), r.band() if hasattr(r, 'band') else -1])\n\
        print(json.dumps(out), flush=True)\n\
        os._exit(0)\n";
    let o = Command::new(python())
        .arg("-c")
        .arg(script)
        .args(paths)
        .env("QT_QPA_PLATFORM", "offscreen")
        .env("GDAL_PAM_ENABLED", "NO")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Vec<(String, i64)> = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    v
}

#[test]
fn every_geotiff_gets_the_style_of_its_band() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let model = root().join("samples/recall-model.toml");
    let (map, veg) = (d.join("site.v2.tif"), d.join("veg.tif"));
    ok(&[
        "detectability",
        "-q",
        &sample("dsm.tif"),
        "--model",
        model.to_str().unwrap(),
        "--vegetation-height",
        veg.to_str().unwrap(),
        "-o",
        map.to_str().unwrap(),
    ]);
    let forecast = d.join("forecast");
    ok(&[
        "forecast",
        "-q",
        &sample("dsm.tif"),
        "--growth",
        "1cm/day",
        "--days",
        "7,14",
        "--zones",
        &sample("zones.geojson"),
        "-o",
        forecast.to_str().unwrap(),
    ]);
    let simulated = common::small_site(d, 3, 6, "0.02");
    for qml in [
        "site.v2.qml",
        "veg.qml",
        "forecast/forecast.qml",
        "site/dsm.qml",
    ] {
        assert!(d.join(qml).exists(), "{qml}");
    }
    let tif = forecast.join("forecast.tif");
    let dsm = simulated.join("dsm.tif");
    let styles = raster_styles(&[&map, &veg, &tif, &dsm]);
    assert_eq!(styles[3], ("singlebandpseudocolor".to_string(), 1));
    let pseudo = "singlebandpseudocolor".to_string();
    // The model's reference class is PFM-1, its first: band 3.
    assert_eq!(styles[0], (pseudo.clone(), 3));
    assert_eq!(styles[1], (pseudo.clone(), 1));
    // The forecast's today: the band of day 0 of the reference class.
    let ds = gdal::Dataset::open(&tif).unwrap();
    let band = styles[2].1;
    assert_eq!(styles[2].0, pseudo);
    let desc = ds.rasterband(band as usize).unwrap().description().unwrap();
    assert!(desc.ends_with("_d0"), "band {band} is {desc}");
    // Each sidecar is in its command's manifest.
    let m = std::fs::read_to_string(d.join("site.v2.tif.manifest.json")).unwrap();
    assert!(m.contains("site.v2.qml") && m.contains("veg.qml"), "{m}");
    let o = manifest_output(&forecast, "forecast.qml");
    assert!(o["sha256"].as_str().is_some_and(|s| s.len() == 64), "{o}");
}

/// Builds the plugin zip with qgis/package.py and unpacks it into `plugins`, as the
/// plugin manager installs a zip.
fn install_plugin(dist: &Path, plugins: &Path) -> PathBuf {
    let o = Command::new(python())
        .arg(root().join("qgis/package.py"))
        .arg(dist)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let zip_path = PathBuf::from(String::from_utf8_lossy(&o.stdout).trim());
    assert_eq!(
        zip_path.file_name().unwrap().to_string_lossy(),
        format!("clearsight-qgis-{}.zip", env!("CARGO_PKG_VERSION"))
    );
    let mut z = zip::ZipArchive::new(std::fs::File::open(&zip_path).unwrap()).unwrap();
    let names: Vec<String> = (0..z.len())
        .map(|i| z.by_index(i).unwrap().name().to_string())
        .collect();
    for n in ["clearsight/metadata.txt", "clearsight/__init__.py"] {
        assert!(names.iter().any(|m| m == n), "{n} in {names:?}");
    }
    assert!(
        names.iter().all(|n| n.starts_with("clearsight/")),
        "{names:?}"
    );
    z.extract(plugins).unwrap();
    zip_path
}

#[test]
fn qgis_process_runs_the_report_on_the_shipped_sample() {
    let dir = tempfile::tempdir().unwrap();
    // A copy: QGIS keeps the statistics of what it draws beside each raster.
    let site = dir.path().join("demo-site");
    common::copy_tree(&root().join("samples/demo-site"), &site);
    let sample = |name: &str| site.join(name).to_string_lossy().into_owned();
    let (config, plugins) = (dir.path().join("profile"), dir.path().join("plugins"));
    std::fs::create_dir_all(&config).unwrap();
    install_plugin(&dir.path().join("dist"), &plugins);
    let enable = run_qgis_process(&config, &plugins, &["plugins", "enable", "clearsight"]);
    assert!(
        enable.status.success(),
        "{}{}",
        String::from_utf8_lossy(&enable.stdout),
        String::from_utf8_lossy(&enable.stderr)
    );
    let list = run_qgis_process(&config, &plugins, &["list"]);
    let listed = String::from_utf8_lossy(&list.stdout);
    for alg in ["report", "detectability", "forecast", "calibrate", "import"] {
        assert!(listed.contains(&format!("clearsight:{alg}")), "{listed}");
    }

    let out = dir.path().join("out");
    let model = root().join("samples/recall-model.toml");
    // The zones as a filtered layer, which is not a whole file: the plugin exports it.
    let zones = format!(
        "ZONES={}|subset=\"name\" != 'Gravel pad'",
        sample("zones.geojson")
    );
    let args = [
        "--json".to_string(),
        "run".into(),
        "clearsight:report".into(),
        "--".into(),
        format!("YOLO={}", sample("tiles/labels")),
        format!("IMAGES={}", sample("tiles/images")),
        format!("DSM={}", sample("dsm.tif")),
        format!("ORTHO={}", sample("ortho.tif")),
        zones,
        format!("TRUTH={}", sample("truth.geojson")),
        format!("MODEL={}", model.display()),
        "SITE=Demo site".into(),
        format!("OUTPUT={}", out.display()),
    ];
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let run = run_qgis_process(&config, &plugins, &args);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "qgis_process failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let json_start = stdout.find('{').expect("a JSON answer");
    let answer: Value =
        serde_json::from_str(&stdout[json_start..]).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    let results = &answer["results"];
    assert_eq!(
        results["REPORT"].as_str().map(PathBuf::from),
        Some(out.join("report.html")),
        "{answer}"
    );
    assert_eq!(
        results["PROJECT"].as_str().map(PathBuf::from),
        Some(out.join("report.qgz"))
    );
    for f in [
        "report.html",
        "report.gpkg",
        "report.qgz",
        "detectability.qml",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The filtered zones were the ones reported: four of the sample's five.
    let z: Value =
        serde_json::from_slice(&std::fs::read(out.join("zones.geojson")).unwrap()).unwrap();
    let zone_names: Vec<&str> = z["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["properties"]["name"].as_str().unwrap())
        .collect();
    assert_eq!(zone_names.len(), 4, "{zone_names:?}");
    assert!(!zone_names.contains(&"Gravel pad"), "{zone_names:?}");
    ok(&["verify", out.to_str().unwrap()]);

    // Its project: the orthomosaic at the bottom, the map over it at the page's opacity.
    let view = qgis_view(&out, &[], &dir.path().join("p.png"));
    let names: Vec<&str> = view["layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "truth",
            "detections",
            "zones",
            "detectability",
            "orthomosaic"
        ]
    );
    assert!(view["layers"]
        .as_array()
        .unwrap()
        .iter()
        .all(|l| l["valid"] == true));
    assert_eq!(layer(&view, "detectability")["opacity"], 0.55);
    assert_eq!(layer(&view, "orthomosaic")["renderer"], "multibandcolor");
}

#[test]
fn a_missing_binary_is_named_with_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let (config, plugins) = (dir.path().join("profile"), dir.path().join("plugins"));
    std::fs::create_dir_all(&config).unwrap();
    install_plugin(&dir.path().join("dist"), &plugins);
    run_qgis_process(&config, &plugins, &["plugins", "enable", "clearsight"]);
    let out = dir.path().join("out");
    let bogus = dir.path().join("no-such-clearsight");
    let o = Command::new(common::qgis::qgis_process())
        .args([
            "run",
            "clearsight:detectability",
            "--",
            &format!("DSM={}", sample("dsm.tif")),
            &format!("OUTPUT={}", out.join("d.tif").display()),
        ])
        .env("QT_QPA_PLATFORM", "offscreen")
        .env("GDAL_PAM_ENABLED", "NO")
        .env("QGIS_CUSTOM_CONFIG_PATH", &config)
        .env("QGIS_PLUGINPATH", &plugins)
        .env("XDG_RUNTIME_DIR", &config)
        .env("CLEARSIGHT_BINARY", &bogus)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!o.status.success(), "{text}");
    assert!(
        text.contains(&format!("the clearsight binary {}", bogus.display()))
            && text.contains("install clearsight"),
        "{text}"
    );
    assert!(!out.join("d.tif").exists());
}

/// A vector layer's renderer as QGIS loads it with its default style: type, attribute,
/// labels.
fn vector_style(source: &str) -> Value {
    let script = "import os, sys, json\n\
        from qgis.core import QgsApplication, QgsVectorLayer\n\
        app = QgsApplication([], False); app.initQgis()\n\
        layer = QgsVectorLayer(sys.argv[1], 'x', 'ogr')\n\
        r = layer.renderer()\n\
        print(json.dumps({'valid': layer.isValid(), 'type': r.type(), \
        'attribute': r.classAttribute(), 'labels': layer.labelsEnabled()}), flush=True)\n\
        os._exit(0)\n";
    let o = Command::new(python())
        .arg("-c")
        .arg(script)
        .arg(source)
        .env("QT_QPA_PLATFORM", "offscreen")
        .env("GDAL_PAM_ENABLED", "NO")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
}

#[test]
fn the_programme_zones_open_graduated_by_what_remains() {
    let dir = tempfile::tempdir().unwrap();
    let mut folders = Vec::new();
    for (name, site) in [("a", "Site A"), ("b", "Site B")] {
        let out = dir.path().join(name);
        ok(&[
            "report",
            "-q",
            "--dsm",
            &sample("dsm.tif"),
            "--detections",
            &sample("detections.geojson"),
            "--zones",
            &sample("zones.geojson"),
            "--site",
            site,
            "-o",
            out.to_str().unwrap(),
        ]);
        folders.push(out.to_string_lossy().into_owned());
    }
    let p = dir.path().join("programme");
    let mut args = vec!["programme", "-q", "-o", p.to_str().unwrap()];
    args.extend(folders.iter().map(String::as_str));
    ok(&args);
    let style = vector_style(&format!(
        "{}|layername=zones",
        p.join("zones.gpkg").display()
    ));
    assert_eq!(style["valid"], true, "{style}");
    assert_eq!(style["type"], "graduatedSymbol", "{style}");
    assert!(
        style["attribute"]
            .as_str()
            .unwrap()
            .contains("remaining_expected_per_ha"),
        "{style}"
    );
    assert_eq!(style["labels"], true);
}

#[test]
fn progress_comes_as_lines_for_the_plugin() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("d.tif");
    let o = Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args([
            "detectability",
            &sample("dsm.tif"),
            "-o",
            out.to_str().unwrap(),
        ])
        .env("CLEARSIGHT_PROGRESS", "lines")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err
        .lines()
        .filter(|l| l.starts_with("progress: "))
        .collect();
    assert!(!lines.is_empty(), "{err}");
    // Each says how many tiles of how many, in the form the plugin reads.
    for line in &lines {
        let counts = line.trim_start_matches("progress: DSM tiles ");
        let (done, total) = counts.split_once('/').unwrap_or_else(|| panic!("{line}"));
        let (done, total) = (done.parse::<u64>().unwrap(), total.parse::<u64>().unwrap());
        assert!(done <= total && total > 0, "{line}");
    }
    // Without it, through a pipe, no progress at all.
    let quiet = Command::new(env!("CARGO_BIN_EXE_clearsight"))
        .args([
            "--force",
            "detectability",
            &sample("dsm.tif"),
            "-o",
            out.to_str().unwrap(),
        ])
        .env_remove("CLEARSIGHT_PROGRESS")
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("progress: "));
}

#[test]
fn a_memory_layer_of_zones_is_exported_and_the_outputs_are_loaded() {
    let dir = tempfile::tempdir().unwrap();
    let plugins = dir.path().join("plugins");
    install_plugin(&dir.path().join("dist"), &plugins);
    let site = dir.path().join("demo-site");
    common::copy_tree(&root().join("samples/demo-site"), &site);
    let out = dir.path().join("out");
    let o = Command::new(python())
        .arg(root().join("tests/qgis/memory_layer_report.py"))
        .args([&plugins, &site, &out])
        .env("QT_QPA_PLATFORM", "offscreen")
        .env("QGIS_CUSTOM_CONFIG_PATH", dir.path().join("profile"))
        .env("PATH", {
            let bin = Path::new(env!("CARGO_BIN_EXE_clearsight"))
                .parent()
                .unwrap();
            let rest = std::env::var_os("PATH").unwrap_or_default();
            std::env::join_paths(
                std::iter::once(bin.to_path_buf()).chain(std::env::split_paths(&rest)),
            )
            .unwrap()
        })
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: Value = serde_json::from_str(stdout.lines().last().unwrap()).unwrap();
    assert_eq!(
        v["results"]["PROJECT"].as_str().map(PathBuf::from),
        Some(out.join("report.qgz")),
        "{v}"
    );
    // The four zones drawn, not the file's five.
    let z: Value =
        serde_json::from_slice(&std::fs::read(out.join("zones.geojson")).unwrap()).unwrap();
    assert_eq!(z["features"].as_array().unwrap().len(), 4);
    // The outputs are in the project, in report.qgz's order, beside the drawn zones.
    let layers: Vec<&str> = v["project_layers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert_eq!(
        layers,
        ["detections", "zones", "detectability", "drawn zones"]
    );
}

#[test]
fn nodata_is_clear_in_qgis() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The sample's map of the reference class, its top ten rows made nodata.
    let made = d.join("made.tif");
    ok(&[
        "detectability",
        "-q",
        &sample("dsm.tif"),
        "-o",
        made.to_str().unwrap(),
    ]);
    let ds = gdal::Dataset::open(&made).unwrap();
    let (w, h) = ds.raster_size();
    let g = ds.geo_transform().unwrap();
    let mut values = ds
        .rasterband(3)
        .unwrap()
        .read_as::<f32>((0, 0), (w, h), (w, h), None)
        .unwrap()
        .data()
        .to_vec();
    for v in &mut values[..10 * w] {
        *v = -9999.0;
    }
    let holed = d.join("holed.tif");
    common::write_f32(
        &holed,
        w,
        h,
        values.clone(),
        Some(g),
        Some(&ds.projection()),
        Some(-9999.0),
    );
    let out = d.join("out");
    ok(&[
        "report",
        "-q",
        "--detectability",
        holed.to_str().unwrap(),
        "--band",
        "1",
        "--detections",
        &sample("detections.geojson"),
        "--zones",
        &sample("zones.geojson"),
        "-o",
        out.to_str().unwrap(),
    ]);
    let at = |row: usize| {
        let (c, r) = (w / 2, row);
        [
            g[0] + (c as f64 + 0.5) * g[1],
            g[3] + (r as f64 + 0.5) * g[5],
            g[1].abs() / 4.0,
        ]
    };
    let view = qgis_view(&out, &[at(2), at(30)], &d.join("p.png"));
    assert_eq!(
        view["colours"][0][3], 0,
        "nodata is clear: {}",
        view["colours"]
    );
    let v = f64::from(values[30 * w + w / 2]);
    assert!(
        close(&view["colours"][1], ramp::colour(v)),
        "{} vs {:?}",
        view["colours"][1],
        ramp::colour(v)
    );
}
