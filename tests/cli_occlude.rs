//! `clearsight occlude` on real PNG files in a fresh temp folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use image::{GrayImage, Luma, Rgb, RgbImage};

const BIN: &str = env!("CARGO_BIN_EXE_clearsight");

/// Object rows/cols (half-open) in a `rows × cols` image.
struct Rect(u32, u32, u32, u32);

fn inside(r: &Rect, x: u32, y: u32) -> bool {
    (r.0..r.1).contains(&y) && (r.2..r.3).contains(&x)
}

/// Writes `name.png` (green noise, grey object) and `name_mask.png` (0/255).
fn make_pair(dir: &Path, name: &str, w: u32, h: u32, obj: &Rect) -> (PathBuf, PathBuf) {
    let img = RgbImage::from_fn(w, h, |x, y| {
        if inside(obj, x, y) {
            Rgb([110, 100, 90])
        } else {
            let g = (90 + (x * 7 + y * 13) % 60) as u8;
            Rgb([g / 2, g, g / 3])
        }
    });
    let mask = GrayImage::from_fn(w, h, |x, y| Luma([if inside(obj, x, y) { 255 } else { 0 }]));
    let (ip, mp) = (
        dir.join(format!("{name}.png")),
        dir.join(format!("{name}_mask.png")),
    );
    img.save(&ip).unwrap();
    mask.save(&mp).unwrap();
    (ip, mp)
}

fn run(args: &[&str], cwd: &Path) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap()
}

fn csv_rows(p: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(p).unwrap();
    r.records()
        .map(|rec| rec.unwrap().iter().map(str::to_string).collect())
        .collect()
}

#[test]
fn occlude_writes_a_consistent_deterministic_dataset() {
    let d = tempfile::tempdir().unwrap();
    let obj = Rect(30, 50, 20, 60);
    make_pair(d.path(), "base", 96, 80, &obj);
    let args = |out: &'static str| {
        vec![
            "occlude",
            "--image",
            "base.png",
            "--mask",
            "base_mask.png",
            "--count",
            "24",
            "--density",
            "0.005:0.05",
            "--length",
            "5:40",
            "--width",
            "1:4",
            "--seed",
            "7",
            "-o",
            out,
        ]
    };
    let o = run(&args("a"), d.path());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(run(&args("b"), d.path()).status.success());
    let rows = csv_rows(&d.path().join("a/occlusion.csv"));
    assert_eq!(rows.len(), 24);
    assert_eq!(
        std::fs::read(d.path().join("a/occlusion.csv")).unwrap(),
        std::fs::read(d.path().join("b/occlusion.csv")).unwrap()
    );
    let base = image::open(d.path().join("base.png")).unwrap().to_rgb8();
    let mut occlusions = Vec::new();
    for row in &rows {
        let file = &row[0];
        let a = std::fs::read(d.path().join("a/images").join(file)).unwrap();
        assert_eq!(
            a,
            std::fs::read(d.path().join("b/images").join(file)).unwrap(),
            "{file} differs between runs"
        );
        let img = image::load_from_memory(&a).unwrap().to_rgb8();
        let grass = image::open(d.path().join("a/grass").join(file))
            .unwrap()
            .to_luma8();
        // Independent count: object pixels under grass, from the files.
        let (mut total, mut covered) = (0, 0);
        for (x, y, g) in grass.enumerate_pixels() {
            assert!(g[0] == 0 || g[0] == 255);
            if g[0] == 0 {
                assert_eq!(
                    img.get_pixel(x, y),
                    base.get_pixel(x, y),
                    "{file}: ({x},{y}) changed without grass"
                );
            }
            if inside(&obj, x, y) {
                total += 1;
                covered += (g[0] == 255) as usize;
            }
        }
        let want = 100.0 * covered as f64 / total as f64;
        let got: f64 = row[6].parse().unwrap();
        assert!(
            (got - want).abs() < 1e-4,
            "{file}: csv {got}, counted {want}"
        );
        occlusions.push(got);
        let density: f64 = row[3].parse().unwrap();
        let (len, width): (u32, u32) = (row[4].parse().unwrap(), row[5].parse().unwrap());
        assert!(
            (0.005..=0.05).contains(&density)
                && (5..=40).contains(&len)
                && (1..=4).contains(&width)
        );
        // Expanded box: 20 × 40 object → 30 × 60 box = 1800 pixels, 1000 of them free.
        let roots: usize = row[7].parse().unwrap();
        assert_eq!(roots, (density * 1800.0).round() as usize);
        let label =
            std::fs::read_to_string(d.path().join("a/labels").join(file.replace(".png", ".txt")))
                .unwrap();
        assert_eq!(
            label,
            format!(
                "0 {:.6} {:.6} {:.6} {:.6}\n",
                40.0 / 96.0,
                40.0 / 80.0,
                40.0 / 96.0,
                20.0 / 80.0
            )
        );
    }
    assert!(occlusions.iter().any(|&o| o > 10.0), "{occlusions:?}");
    let other = run(
        &[
            "occlude",
            "--image",
            "base.png",
            "--mask",
            "base_mask.png",
            "--count",
            "24",
            "--density",
            "0.005:0.05",
            "--length",
            "5:40",
            "--width",
            "1:4",
            "--seed",
            "8",
            "-o",
            "c",
        ],
        d.path(),
    );
    assert!(other.status.success());
    assert_ne!(
        std::fs::read(d.path().join("a/occlusion.csv")).unwrap(),
        std::fs::read(d.path().join("c/occlusion.csv")).unwrap()
    );
}

#[test]
fn occlude_pairs_from_a_folder_or_a_list_and_on_a_grid() {
    let d = tempfile::tempdir().unwrap();
    let pairs = d.path().join("pairs");
    std::fs::create_dir(&pairs).unwrap();
    make_pair(&pairs, "one", 40, 40, &Rect(10, 20, 10, 30));
    make_pair(&pairs, "two", 50, 30, &Rect(0, 10, 0, 10));
    let o = run(
        &[
            "occlude",
            "--pairs",
            "pairs",
            "--count",
            "8",
            "--density",
            "0.01:0.02",
            "--length",
            "5:10",
            "--width",
            "2",
            "--grid",
            "--steps",
            "2",
            "--color",
            "#4a7a2a",
            "-o",
            "g",
        ],
        d.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rows = csv_rows(&d.path().join("g/occlusion.csv"));
    let bases: Vec<&str> = rows
        .iter()
        .map(|r| r[1].rsplit('/').next().unwrap())
        .collect();
    assert_eq!(
        bases,
        ["one.png"; 4]
            .iter()
            .chain(&["two.png"; 4])
            .copied()
            .collect::<Vec<_>>()
    );
    let cells: Vec<(String, String, String)> = rows
        .iter()
        .map(|r| (r[3].clone(), r[4].clone(), r[5].clone()))
        .collect();
    assert_eq!(cells[0], ("0.01".into(), "5".into(), "2".into()));
    assert_eq!(cells[1], ("0.01".into(), "10".into(), "2".into()));
    assert_eq!(cells[3], ("0.02".into(), "10".into(), "2".into()));
    assert_eq!(cells[4], cells[0]);
    std::fs::write(
        d.path().join("list.txt"),
        "# image,mask\npairs/two.png,pairs/two_mask.png\n",
    )
    .unwrap();
    let o = run(
        &["occlude", "--pairs", "list.txt", "--count", "3", "-o", "l"],
        d.path(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        std::fs::read_dir(d.path().join("l/images"))
            .unwrap()
            .count(),
        3
    );
}

/// Runs a failing command and checks: non-zero exit, every `needle` in stderr, and no
/// output folder (nor a hidden partial one) left behind.
fn fails(d: &Path, args: &[&str], needles: &[&str]) -> String {
    let o = run(args, d);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "{args:?} succeeded");
    for n in needles {
        assert!(err.contains(n), "{args:?}: '{n}' not in: {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
    assert!(!d.join("out").exists(), "{args:?} left out/");
    let hidden = std::fs::read_dir(d)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .file_name()
                .to_string_lossy()
                .starts_with('.')
        })
        .count();
    assert_eq!(hidden, 0, "{args:?} left a partial folder");
    err.into_owned()
}

#[test]
fn occlude_refuses_bad_inputs_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    make_pair(p, "ok", 40, 30, &Rect(10, 20, 10, 30));
    make_pair(p, "small", 20, 30, &Rect(5, 10, 5, 10));
    GrayImage::from_pixel(40, 30, Luma([0]))
        .save(p.join("empty_mask.png"))
        .unwrap();
    GrayImage::from_fn(40, 30, |x, _| {
        Luma([if x < 10 {
            0
        } else if x < 20 {
            128
        } else {
            255
        }])
    })
    .save(p.join("grey_mask.png"))
    .unwrap();
    std::fs::write(p.join("broken.png"), b"not a png").unwrap();
    make_pair(p, "full", 40, 30, &Rect(0, 30, 0, 40));
    let base = ["occlude", "--image", "ok.png", "--count", "5", "-o", "out"];
    let with = |mask: &'static str, extra: &[&'static str]| {
        let mut v: Vec<&str> = base.to_vec();
        v.extend(["--mask", mask]);
        v.extend(extra);
        v
    };
    fails(
        p,
        &with("small_mask.png", &[]),
        &["small_mask.png", "20×30", "40×30", "same size"],
    );
    fails(
        p,
        &with("empty_mask.png", &[]),
        &["empty_mask.png", "no object pixel"],
    );
    let err = fails(
        p,
        &with("grey_mask.png", &[]),
        &["grey_mask.png", "not binary", "3 grey values", "threshold"],
    );
    assert_eq!(err.matches("not binary").count(), 1, "{err}");
    fails(
        p,
        &with("broken.png", &[]),
        &["broken.png", "cannot read as an image"],
    );
    fails(p, &with("missing.png", &[]), &["missing.png"]);
    fails(
        p,
        &with("full_mask.png", &[]),
        &["full_mask.png", "no pixel for grass roots"],
    );
    fails(
        p,
        &with("ok_mask.png", &["--length", "60:5"]),
        &["--length", "60:5", "5:60"],
    );
    fails(
        p,
        &with("ok_mask.png", &["--density", "0:0.2"]),
        &["--density", "(0, 1]"],
    );
    fails(
        p,
        &with("ok_mask.png", &["--width", "1.5"]),
        &["--width", "whole pixels"],
    );
    fails(
        p,
        &with("ok_mask.png", &["--color", "green"]),
        &["green", "#RRGGBB"],
    );
    fails(p, &with("ok_mask.png", &["--count", "0"]), &["--count"]);
    std::fs::create_dir(p.join("pairs")).unwrap();
    std::fs::copy(p.join("ok.png"), p.join("pairs/lonely.png")).unwrap();
    fails(
        p,
        &["occlude", "--pairs", "pairs", "-o", "out"],
        &["lonely.png", "lonely_mask.png"],
    );
    std::fs::create_dir(p.join("out")).unwrap();
    std::fs::write(p.join("out/keep.txt"), "x").unwrap();
    let o = run(&with("ok_mask.png", &[]), p);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("not an empty folder"));
    assert_eq!(std::fs::read_dir(p.join("out")).unwrap().count(), 1);
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `--force` replaces an earlier run's output folder whole, as the other commands
/// replace their outputs; it never replaces a folder holding anything else or an input.
#[test]
fn force_replaces_an_earlier_run_and_nothing_else() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path();
    make_pair(p, "base", 40, 30, &Rect(10, 20, 10, 30));
    let args = |count: &'static str, force: bool| {
        let mut v = vec![
            "occlude",
            "--image",
            "base.png",
            "--mask",
            "base_mask.png",
            "--count",
            count,
            "-o",
            "out",
        ];
        if force {
            v.push("--force");
        }
        v
    };
    let o = run(&args("5", false), p);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(names(&p.join("out/images")).len(), 5);
    // Without --force, the earlier run is kept and the message says how to replace it.
    let o = run(&args("3", false), p);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("not an empty folder") && err.contains("--force"),
        "{err}"
    );
    assert_eq!(names(&p.join("out/images")).len(), 5);
    // With it, the folder holds the new run only: 3 images, none of the old 5 beside them.
    let o = run(&args("3", true), p);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(names(&p.join("out/images")).len(), 3);
    assert_eq!(names(&p.join("out/labels")).len(), 3);
    assert_eq!(csv_rows(&p.join("out/occlusion.csv")).len(), 3);
    assert_eq!(
        names(&p.join("out")),
        ["grass", "images", "labels", "occlusion.csv"]
    );
    let hidden: Vec<String> = names(p)
        .into_iter()
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "left aside: {hidden:?}");
    // A folder holding what occlude does not write is not replaced, even with --force.
    std::fs::write(p.join("out/notes.txt"), "mine").unwrap();
    let o = run(&args("2", true), p);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains("notes.txt") && err.contains("does not write"),
        "{err}"
    );
    assert_eq!(
        std::fs::read_to_string(p.join("out/notes.txt")).unwrap(),
        "mine"
    );
    assert_eq!(names(&p.join("out/images")).len(), 3);
    std::fs::remove_file(p.join("out/notes.txt")).unwrap();
    // Nor one that holds an input of the run.
    let first = names(&p.join("out/images")).remove(0);
    std::fs::copy(p.join("base_mask.png"), p.join("out/images/mask.png")).unwrap();
    let image = format!("out/images/{first}");
    let o = run(
        &[
            "occlude",
            "--image",
            &image,
            "--mask",
            "out/images/mask.png",
            "--count",
            "2",
            "-o",
            "out",
            "--force",
        ],
        p,
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains(&image) && err.contains("inside the output folder"),
        "{err}"
    );
    assert!(p.join(&image).is_file());
    assert_eq!(names(&p.join("out/images")).len(), 4);
}
