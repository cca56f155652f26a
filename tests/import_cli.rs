//! `clearsight import` and `report --yolo/--coco` on the image tiles `simulate
//! --imagery` writes: the boxes go through each tile's world file, the duplicates at the
//! overlapping seams merge back into the detector's detections (a count computed here
//! independently, by mapping every label by hand and merging every pair), COCO results
//! give the same detections, and bad inputs are refused by name.

mod common;

use std::path::{Path, PathBuf};

use common::{clearsight, fails, ok};
use serde_json::{json, Value};

fn site(dir: &Path) -> PathBuf {
    let s = dir.join("site");
    ok(&[
        "simulate",
        "--seed",
        "5",
        "--size-m",
        "14",
        "--gsd",
        "0.0125",
        "--imagery",
        "-q",
        "-o",
        s.to_str().unwrap(),
    ]);
    s
}

fn read_json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Every label of every tile as a world box `(class, xmin, ymin, xmax, ymax)`, mapped
/// here from the world file's six numbers (not through clearsight or GDAL).
fn labels_in_world(tiles: &Path) -> Vec<(usize, [f64; 4], String)> {
    let mut out = Vec::new();
    let mut names: Vec<PathBuf> = std::fs::read_dir(tiles.join("labels"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    names.sort();
    for lab in names {
        let stem = lab.file_stem().unwrap().to_string_lossy().to_string();
        let wf: Vec<f64> = std::fs::read_to_string(tiles.join(format!("images/{stem}.jgw")))
            .unwrap()
            .lines()
            .map(|l| l.trim().parse().unwrap())
            .collect();
        let (px, py) = (wf[0], wf[3]);
        let (x0, y0) = (wf[4] - 0.5 * px, wf[5] - 0.5 * py); // outer corner
        let (w, h) = (640.0_f64.min(14.0 / 0.0125), 640.0_f64.min(14.0 / 0.0125));
        for line in std::fs::read_to_string(&lab).unwrap().lines() {
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            let (cx, cy, bw, bh) = (v[1] * w, v[2] * h, v[3] * w, v[4] * h);
            let xa = x0 + (cx - 0.5 * bw) * px;
            let xb = x0 + (cx + 0.5 * bw) * px;
            let ya = y0 + (cy - 0.5 * bh) * py;
            let yb = y0 + (cy + 0.5 * bh) * py;
            out.push((
                v[0] as usize,
                [xa.min(xb), ya.min(yb), xa.max(xb), ya.max(yb)],
                format!("{:.3}", v[5]),
            ));
        }
    }
    out
}

/// Greedy merging by score over every pair (no index), IoS ≥ 0.5, same class.
fn merged_count_by_hand(boxes: &[(usize, [f64; 4], String)]) -> usize {
    let ios = |a: &[f64; 4], b: &[f64; 4]| {
        let w = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
        let h = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
        let area = |r: &[f64; 4]| (r[2] - r[0]) * (r[3] - r[1]);
        w * h / area(a).min(area(b))
    };
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by(|&i, &j| boxes[j].2.cmp(&boxes[i].2));
    let mut taken = vec![false; boxes.len()];
    let mut kept = 0;
    for &i in &order {
        if taken[i] {
            continue;
        }
        taken[i] = true;
        kept += 1;
        for j in 0..boxes.len() {
            if !taken[j] && boxes[j].0 == boxes[i].0 && ios(&boxes[i].1, &boxes[j].1) >= 0.5 {
                taken[j] = true;
            }
        }
    }
    kept
}

fn centres(p: &Path) -> Vec<(String, f64, f64)> {
    let fc = read_json(p);
    let mut v: Vec<(String, f64, f64)> = fc["features"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let ring = f["geometry"]["coordinates"][0].as_array().unwrap();
            let xs: Vec<f64> = ring.iter().map(|p| p[0].as_f64().unwrap()).collect();
            let ys: Vec<f64> = ring.iter().map(|p| p[1].as_f64().unwrap()).collect();
            let mid = |v: &[f64]| {
                0.5 * (v.iter().cloned().fold(f64::INFINITY, f64::min)
                    + v.iter().cloned().fold(f64::NEG_INFINITY, f64::max))
            };
            (
                f["properties"]["class"].as_str().unwrap().to_string(),
                mid(&xs),
                mid(&ys),
            )
        })
        .collect();
    v.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)));
    v
}

#[test]
fn seam_duplicates_merge_back_into_the_detectors_detections() {
    let tmp = tempfile::tempdir().unwrap();
    let s = site(tmp.path());
    let tiles = s.join("tiles");
    let labels = labels_in_world(&tiles);
    let expected = merged_count_by_hand(&labels);
    let original = centres(&s.join("detections.geojson"));
    assert!(
        labels.len() > original.len(),
        "the tiles overlap, so some detections are labelled twice: {} labels, {} detections",
        labels.len(),
        original.len()
    );
    assert_eq!(
        expected,
        original.len(),
        "by hand, merging restores the detections"
    );

    let out = tmp.path().join("imported.geojson");
    let run = ok(&[
        "import",
        "--yolo",
        tiles.join("labels").to_str().unwrap(),
        "--images",
        tiles.join("images").to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    let merged = labels.len() - expected;
    assert!(
        err.contains(&format!("{} YOLO boxes", labels.len()))
            && err.contains(&format!("{merged} duplicates")),
        "{err}"
    );
    let got = centres(&out);
    assert_eq!(got.len(), original.len());
    // Each imported box is the detector's box: same class, centre within a millimetre
    // (degrees to metres at the site's latitude, ~50.5° N).
    for (g, o) in got.iter().zip(&original) {
        assert_eq!(g.0, o.0);
        let dx = (g.1 - o.1) * 111_320.0 * o.2.to_radians().cos();
        let dy = (g.2 - o.2) * 110_900.0;
        assert!(dx.hypot(dy) < 1e-3, "{g:?} vs {o:?}: {} m", dx.hypot(dy));
    }

    // --no-merge keeps every label.
    let raw = tmp.path().join("raw.geojson");
    ok(&[
        "import",
        "--no-merge",
        "--yolo",
        tiles.join("labels").to_str().unwrap(),
        "--images",
        tiles.join("images").to_str().unwrap(),
        "-o",
        raw.to_str().unwrap(),
        "-q",
    ]);
    assert_eq!(centres(&raw).len(), labels.len());

    // The same through COCO results: one result per label, pixel boxes.
    let (mut images, mut results) = (vec![], vec![]);
    let mut stems: Vec<PathBuf> = std::fs::read_dir(tiles.join("labels"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    stems.sort();
    for (id, lab) in stems.iter().enumerate() {
        let stem = lab.file_stem().unwrap().to_string_lossy().to_string();
        images.push(
            json!({"id": id, "file_name": format!("sub/{stem}.jpg"), "width": 640, "height": 640}),
        );
        for line in std::fs::read_to_string(lab).unwrap().lines() {
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|t| t.parse().unwrap())
                .collect();
            let (w, h) = (v[3] * 640.0, v[4] * 640.0);
            results.push(json!({"image_id": id, "category_id": v[0] as i64 + 1,
                "bbox": [v[1] * 640.0 - 0.5 * w, v[2] * 640.0 - 0.5 * h, w, h], "score": v[5]}));
        }
    }
    let cats: Vec<Value> = ["PFM-1", "PMA-3", "PMN-2", "PMA-2"]
        .iter()
        .enumerate()
        .map(|(i, n)| json!({"id": i + 1, "name": n}))
        .collect();
    let (res, inst) = (
        tmp.path().join("results.json"),
        tmp.path().join("instances.json"),
    );
    std::fs::write(&res, serde_json::to_string(&results).unwrap()).unwrap();
    std::fs::write(
        &inst,
        json!({"images": images, "categories": cats}).to_string(),
    )
    .unwrap();
    let coco = tmp.path().join("coco.geojson");
    ok(&[
        "import",
        "--coco",
        res.to_str().unwrap(),
        "--coco-images",
        inst.to_str().unwrap(),
        "--images",
        tiles.join("images").to_str().unwrap(),
        "-o",
        coco.to_str().unwrap(),
        "-q",
    ]);
    let from_coco = centres(&coco);
    assert_eq!(from_coco.len(), got.len());
    for (a, b) in from_coco.iter().zip(&got) {
        assert_eq!(a.0, b.0);
        assert!((a.1 - b.1).abs() < 1e-8 && (a.2 - b.2).abs() < 1e-8);
    }
}

#[test]
fn the_reporter_imports_tiles_itself_with_the_same_figures() {
    let tmp = tempfile::tempdir().unwrap();
    let s = site(tmp.path());
    let tiles = s.join("tiles");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    ok(&[
        "report",
        "-q",
        "--dsm",
        s.join("dsm.tif").to_str().unwrap(),
        "--zones",
        s.join("zones.geojson").to_str().unwrap(),
        "--detections",
        s.join("detections.geojson").to_str().unwrap(),
        "-o",
        a.to_str().unwrap(),
    ]);
    ok(&[
        "report",
        "-q",
        "--detectability",
        a.join("detectability.tif").to_str().unwrap(),
        "--zones",
        s.join("zones.geojson").to_str().unwrap(),
        "--yolo",
        tiles.join("labels").to_str().unwrap(),
        "--images",
        tiles.join("images").to_str().unwrap(),
        "-o",
        b.to_str().unwrap(),
    ]);
    let (sa, sb) = (
        read_json(&a.join("summary.json")),
        read_json(&b.join("summary.json")),
    );
    let imp = &sb["detections_import"];
    assert_eq!(
        imp["boxes"].as_u64().unwrap() - imp["merged"].as_u64().unwrap(),
        imp["detections"].as_u64().unwrap()
    );
    assert!(imp["merged"].as_u64().unwrap() > 0);
    assert_eq!(sa["counts"]["used"], sb["counts"]["used"]);
    for (za, zb) in sa["zones"]
        .as_array()
        .unwrap()
        .iter()
        .zip(sb["zones"].as_array().unwrap())
    {
        assert_eq!(za["name"], zb["name"]);
        assert_eq!(za["estimate"]["n_found"], zb["estimate"]["n_found"]);
        let (pa, pb) = (
            za["estimate"]["per_area_expected_total"].as_f64().unwrap(),
            zb["estimate"]["per_area_expected_total"].as_f64().unwrap(),
        );
        assert!((pa - pb).abs() < 1e-9 * pa.max(1.0), "{pa} vs {pb}");
    }
    // The label files and images are the report's recorded inputs.
    let roles: Vec<String> = sb["inputs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["role"].as_str().unwrap().to_string())
        .collect();
    assert!(roles.iter().any(|r| r == "YOLO labels") && roles.iter().any(|r| r == "image"));
}

#[test]
fn bad_tiles_and_labels_are_refused_by_name() {
    let tmp = tempfile::tempdir().unwrap();
    let s = site(tmp.path());
    let tiles = s.join("tiles");
    let out = tmp.path().join("out.geojson");
    let run = |extra: &[&str]| {
        let mut args = vec!["import"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["-o", out.to_str().unwrap()]);
        let e = fails(&args);
        assert!(!out.exists(), "nothing written on failure");
        e
    };
    let (labels, images) = (tiles.join("labels"), tiles.join("images"));
    let (l, i) = (labels.to_str().unwrap(), images.to_str().unwrap());

    // A malformed line names the file and the line.
    let bad = tmp.path().join("bad_labels");
    std::fs::create_dir(&bad).unwrap();
    std::fs::copy(tiles.join("data.yaml"), bad.join("data.yaml")).unwrap();
    std::fs::write(
        bad.join("tile_r00_c00.txt"),
        "0 0.5 0.5 0.1 0.1 0.9\n1 0.5 0.5 0.1\n",
    )
    .unwrap();
    let e = run(&["--yolo", bad.to_str().unwrap(), "--images", i]);
    assert!(
        e.contains("tile_r00_c00.txt") && e.contains("line 2"),
        "{e}"
    );

    // A class beyond the names.
    std::fs::write(bad.join("tile_r00_c00.txt"), "7 0.5 0.5 0.1 0.1 0.9\n").unwrap();
    let e = run(&["--yolo", bad.to_str().unwrap(), "--images", i]);
    assert!(e.contains("class 7") && e.contains("--names"), "{e}");

    // A label without its image.
    std::fs::write(bad.join("tile_r00_c00.txt"), "").unwrap();
    std::fs::write(bad.join("nowhere.txt"), "0 0.5 0.5 0.1 0.1 0.9\n").unwrap();
    let e = run(&["--yolo", bad.to_str().unwrap(), "--images", i]);
    assert!(e.contains("nowhere.txt") && e.contains("--images"), "{e}");

    // No names anywhere.
    let nameless = tmp.path().join("nameless");
    std::fs::create_dir(&nameless).unwrap();
    std::fs::copy(
        labels.join("tile_r00_c00.txt"),
        nameless.join("tile_r00_c00.txt"),
    )
    .unwrap();
    let e = run(&["--yolo", nameless.to_str().unwrap(), "--images", i]);
    assert!(e.contains("--names"), "{e}");

    // An empty survey (every label file empty) is a result: zero detections.
    let empty = tmp.path().join("empty_labels");
    std::fs::create_dir(&empty).unwrap();
    std::fs::copy(tiles.join("data.yaml"), empty.join("data.yaml")).unwrap();
    std::fs::write(empty.join("tile_r00_c00.txt"), "").unwrap();
    let zero = tmp.path().join("zero.geojson");
    ok(&[
        "import",
        "-q",
        "--yolo",
        empty.to_str().unwrap(),
        "--images",
        i,
        "-o",
        zero.to_str().unwrap(),
    ]);
    assert_eq!(centres(&zero).len(), 0);

    // One tile without its CRS beside others with one: refused, not guessed.
    let one = std::fs::read_dir(&images)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.to_string_lossy().ends_with(".aux.xml"))
        .unwrap();
    let kept = std::fs::read(&one).unwrap();
    std::fs::remove_file(&one).unwrap();
    let e = run(&["--yolo", l, "--images", i]);
    assert!(
        e.contains("declares no CRS") && e.contains("--images-crs"),
        "{e}"
    );
    std::fs::write(&one, kept).unwrap();

    // Tiles that lost their CRS (the .aux.xml): the world file holds none.
    for e in std::fs::read_dir(&images).unwrap() {
        let p = e.unwrap().path();
        if p.to_string_lossy().ends_with(".aux.xml") {
            std::fs::remove_file(p).unwrap();
        }
    }
    let e = run(&["--yolo", l, "--images", i]);
    assert!(e.contains("--images-crs"), "{e}");
    ok(&[
        "import",
        "-q",
        "--yolo",
        l,
        "--images",
        i,
        "--images-crs",
        "EPSG:32636",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(out.exists());
    std::fs::remove_file(&out).unwrap();

    // COCO sizes that disagree with the image.
    let res = tmp.path().join("r.json");
    let inst = tmp.path().join("i.json");
    std::fs::write(
        &res,
        r#"[{"image_id": 1, "category_id": 1, "bbox": [1, 1, 5, 5], "score": 0.9}]"#,
    )
    .unwrap();
    std::fs::write(&inst, r#"{"images": [{"id": 1, "file_name": "tile_r00_c00.jpg", "width": 1280, "height": 1280}], "categories": [{"id": 1, "name": "PFM-1"}]}"#).unwrap();
    let e = run(&[
        "--coco",
        res.to_str().unwrap(),
        "--coco-images",
        inst.to_str().unwrap(),
        "--images",
        i,
        "--images-crs",
        "EPSG:32636",
    ]);
    assert!(e.contains("1280") && e.contains("mis-scaled"), "{e}");

    // An out-of-range threshold.
    let e = run(&["--yolo", l, "--images", i, "--merge-ios", "1.5"]);
    assert!(e.contains("--merge-ios"), "{e}");
    let o = clearsight(&["import", "--yolo", l, "-o", out.to_str().unwrap()]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "--yolo without --images is a usage error"
    );
}
