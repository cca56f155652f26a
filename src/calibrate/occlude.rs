//! Synthetic grass grown over images of an object (paper §2.2), written out: the
//! occluded images, grass masks, YOLO labels and `occlusion.csv` in a new folder,
//! committed together. What `clearsight occlude` runs; the grass itself is
//! [`crate::calibrate::occlusion`]'s.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use ndarray::{Array2, Array3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::calibrate::occlusion::{
    expand_box, greenest_colours, grow_grass, object_box, occlusion_pct, paint, PixelBox,
};
use crate::calibrate::params::{GrassParams, GrassSpace, ParamRange};
use crate::error::{refuse, Context, Result};
use crate::io::atomic::PendingDir;
use crate::io::images::{list_pairs, png_mask, png_rgb, read_mask, read_rgb};
use crate::progress::Progress;

/// Grass colours used when none is given and the image has no green pixel.
pub const DEFAULT_GRASS: [[u8; 3]; 3] =
    [[0x4a, 0x7a, 0x2a], [0x5b, 0x8c, 0x32], [0x3d, 0x6b, 0x22]];
/// How many colours are taken from an image's greenest pixels.
const PALETTE_SIZE: usize = 32;

/// What an occlusion run is asked for.
#[derive(Debug, Clone)]
pub struct OccludeRequest {
    /// One base image (with `mask`).
    pub image: Option<PathBuf>,
    /// Its object mask.
    pub mask: Option<PathBuf>,
    /// Or several image/mask pairs: a folder or a list file.
    pub pairs: Option<PathBuf>,
    /// Number of occluded images to write.
    pub count: usize,
    /// Roots per pixel of the expanded box.
    pub density: ParamRange,
    /// Blade length, pixels.
    pub length: ParamRange,
    /// Blade width, pixels.
    pub width: ParamRange,
    /// Grass colours (empty: the base image's greenest pixels).
    pub colours: Vec<[u8; 3]>,
    /// Parameters on a grid instead of at random.
    pub grid: bool,
    /// Levels per ranged parameter with `grid`.
    pub steps: usize,
    /// Class index in the YOLO labels.
    pub class_id: u32,
    /// Random seed.
    pub seed: u64,
    /// Output folder (new or empty).
    pub output: PathBuf,
    /// Replace an earlier run's output folder (one that holds only what occlude writes,
    /// [`WRITES`], and no input).
    pub force: bool,
}

/// What occlude writes in its output folder: all that `force` may replace there.
pub const WRITES: [&str; 4] = ["images", "grass", "labels", "occlusion.csv"];

/// What an occlusion run wrote.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Occluded {
    /// Images written.
    pub count: usize,
    /// Base images used.
    pub bases: usize,
    /// Least occlusion, percent.
    pub min_pct: f64,
    /// Most occlusion, percent.
    pub max_pct: f64,
    /// Mean occlusion, percent.
    pub mean_pct: f64,
}

/// A colour given as `#RRGGBB`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Colour(pub [u8; 3]);

impl FromStr for Colour {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let hex = s.trim().trim_start_matches('#');
        let ok = hex.len() == 6 && hex.chars().all(|c| c.is_ascii_hexdigit());
        let byte = |i: usize| u8::from_str_radix(&hex[i..i + 2], 16).unwrap_or(0);
        if ok {
            Ok(Colour([byte(0), byte(2), byte(4)]))
        } else {
            Err(format!(
                "'{s}' is not a colour: write #RRGGBB, e.g. #4a7a2a"
            ))
        }
    }
}

/// A checked base image: where it is and what is needed to grow grass on it.
struct Base {
    image: PathBuf,
    mask: PathBuf,
    stem: String,
    palette: Vec<[u8; 3]>,
    object: PixelBox,
    rows: usize,
    cols: usize,
}

struct Loaded {
    rgb: Array3<u8>,
    object: Array2<bool>,
}

struct Row {
    file: String,
    base: usize,
    params: GrassParams,
    occlusion_pct: f64,
    roots: usize,
}

/// Writes the occluded images of `a` into a new folder, committed at the end (with
/// `a.force`, in place of an earlier run's output folder).
///
/// # Errors
/// Bad inputs or parameters, an output folder that is not empty (without `a.force`) or
/// holds more than an earlier run's output (nothing is written then), I/O failures (the
/// output folder is then not created, or left as it was).
pub fn occlude(a: &OccludeRequest, progress: &mut dyn Progress) -> Result<Occluded> {
    let space = GrassSpace::new(a.density, a.length, a.width)?;
    if a.count == 0 {
        refuse!("--count 0: give the number of images to write, e.g. 500");
    }
    if a.grid && a.steps == 0 {
        refuse!("--steps 0: give at least 1 level per parameter");
    }
    let pairs = match (&a.image, &a.mask, &a.pairs) {
        (Some(i), Some(m), None) => vec![(i.clone(), m.clone())],
        (None, None, Some(p)) => list_pairs(p)?,
        _ => refuse!("give --image with --mask, or --pairs FOLDER_OR_LIST"),
    };
    let bases = pairs
        .iter()
        .map(|(i, m)| check_base(i, m, &a.colours, progress))
        .collect::<Result<Vec<_>>>()?;
    warn_unused(a, &space, bases.len(), progress);
    let pending = if replaces(a, &pairs)? {
        PendingDir::replacing(&a.output)?
    } else {
        PendingDir::new(&a.output)?
    };
    for sub in ["images", "grass", "labels"] {
        std::fs::create_dir(pending.path().join(sub))
            .with_context(|| format!("cannot create {}", pending.path().join(sub).display()))?;
    }
    progress.start("images", a.count as u64);
    let occ = write_images(a, &space, &bases, pending.path(), progress)?;
    progress.finish();
    pending.commit()?;
    Ok(Occluded {
        count: a.count,
        bases: bases.len(),
        min_pct: occ.0,
        max_pct: occ.1,
        mean_pct: occ.2 / a.count as f64,
    })
}

/// Whether the run replaces an earlier output folder: with `force`, when `a.output` holds
/// only what occlude writes ([`WRITES`]) and none of the run's inputs (`pairs`, the list
/// or folder naming them) lies in it; false when it is new or empty.
///
/// # Errors
/// A folder holding anything else, a file in its place, an input inside it, or (without
/// `force`) a folder that is not empty: each refused, nothing written.
fn replaces(a: &OccludeRequest, pairs: &[(PathBuf, PathBuf)]) -> Result<bool> {
    let out = &a.output;
    if !out.exists() {
        return Ok(false);
    }
    let shown = out.display();
    if !out.is_dir() {
        refuse!("-o {shown}: is a file; give a folder for the images, grass masks, labels and occlusion.csv");
    }
    let mut names: Vec<String> = std::fs::read_dir(out)
        .with_context(|| format!("cannot list {shown}"))?
        .map(|e| e.map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect::<std::io::Result<_>>()
        .with_context(|| format!("cannot list {shown}"))?;
    if names.is_empty() {
        return Ok(false);
    }
    if !a.force {
        refuse!("-o {shown}: already exists and is not an empty folder; choose a new output folder, or give --force to replace an earlier occlude run's output there");
    }
    names.sort();
    let strays: Vec<&String> = names
        .iter()
        .filter(|n| !WRITES.contains(&n.as_str()))
        .collect();
    if !strays.is_empty() {
        let list: Vec<&str> = strays.iter().take(5).map(|n| n.as_str()).collect();
        refuse!(
            "-o {shown}: holds {} that occlude does not write ({}{}); --force replaces only an earlier run's images/, grass/, labels/ and occlusion.csv: choose a new output folder or move them away",
            if strays.len() == 1 { "a file" } else { "files" },
            list.join(", "),
            if strays.len() > 5 { ", …" } else { "" }
        );
    }
    let root = out
        .canonicalize()
        .with_context(|| format!("cannot resolve {shown}"))?;
    let inputs = pairs
        .iter()
        .flat_map(|(i, m)| [i, m])
        .chain(a.pairs.as_ref());
    for input in inputs {
        if input.canonicalize().is_ok_and(|p| p.starts_with(&root)) {
            refuse!(
                "{}: an input inside the output folder {shown}, which --force would replace; copy it elsewhere or choose a new output folder",
                input.display()
            );
        }
    }
    Ok(true)
}

/// Says when --count is too small for every grid cell or every base image to be used.
fn warn_unused(a: &OccludeRequest, space: &GrassSpace, bases: usize, progress: &mut dyn Progress) {
    let cells = if a.grid { space.grid(a.steps).len() } else { 0 };
    if cells > a.count {
        progress.note(&format!("the grid has {cells} parameter cells but --count is {}: only the first {} are used; raise --count or lower --steps", a.count, a.count));
    }
    if bases > a.count {
        progress.note(&format!(
            "{bases} base images but --count is {}: only {} of them are used; raise --count",
            a.count, a.count
        ));
    }
}

/// Writes the images, grass masks and labels into `out` with `occlusion.csv`, a few
/// images at a time in parallel (memory flat in `--count`); image i uses base
/// `i × bases / count`, so each base is loaded once. Returns occlusion (min, max, sum).
fn write_images(
    a: &OccludeRequest,
    space: &GrassSpace,
    bases: &[Base],
    out: &Path,
    progress: &mut dyn Progress,
) -> Result<(f64, f64, f64)> {
    let grid = a.grid.then(|| space.grid(a.steps));
    let mut csv =
        csv::Writer::from_path(out.join("occlusion.csv")).context("cannot create occlusion.csv")?;
    csv.write_record(CSV_COLUMNS)?;
    let chunk = 2 * rayon::current_num_threads().max(1);
    let mut loaded: HashMap<usize, Loaded> = HashMap::new();
    let mut occ = (f64::MAX, f64::MIN, 0.0);
    for start in (0..a.count).step_by(chunk) {
        let idx: Vec<usize> = (start..(start + chunk).min(a.count)).collect();
        let need: Vec<usize> = idx.iter().map(|&i| i * bases.len() / a.count).collect();
        loaded.retain(|k, _| need.contains(k));
        for &b in &need {
            if let std::collections::hash_map::Entry::Vacant(e) = loaded.entry(b) {
                e.insert(load(&bases[b])?);
            }
        }
        let rows = idx
            .par_iter()
            .zip(&need)
            .map(|(&i, &b)| {
                let params = match &grid {
                    Some(g) => g[i % g.len()],
                    None => space.sample(&mut image_rng(a.seed, i, 0)),
                };
                one_image(i, b, &bases[b], &loaded[&b], params, a, out)
            })
            .collect::<Result<Vec<Row>>>()?;
        for r in rows {
            let o = r.occlusion_pct;
            occ = (occ.0.min(o), occ.1.max(o), occ.2 + o);
            let base = &bases[r.base];
            csv.write_record(csv_row(r, base))?;
        }
        progress.set((start + idx.len()) as u64);
    }
    csv.flush().context("cannot write occlusion.csv")?;
    Ok(occ)
}

/// Columns of `occlusion.csv`.
pub const CSV_COLUMNS: [&str; 8] = [
    "file",
    "base_image",
    "mask",
    "density",
    "length_px",
    "width_px",
    "occlusion_pct",
    "roots",
];

fn csv_row(r: Row, base: &Base) -> [String; 8] {
    [
        r.file,
        base.image.display().to_string(),
        base.mask.display().to_string(),
        r.params.density.to_string(),
        r.params.length_px.to_string(),
        r.params.width_px.to_string(),
        format!("{:.4}", r.occlusion_pct),
        r.roots.to_string(),
    ]
}

/// The random stream of image `i`: the run's seed, stream `i`, so an image does not
/// depend on which thread made it or on the other images. `part` separates draws.
fn image_rng(seed: u64, i: usize, part: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ part.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    rng.set_stream(i as u64);
    rng
}

/// Reads and checks one image/mask pair: an object with room for roots, a palette.
fn check_base(
    image: &Path,
    mask: &Path,
    colours: &[[u8; 3]],
    progress: &mut dyn Progress,
) -> Result<Base> {
    let l = load_pair(image, mask)?;
    let (rows, cols) = l.object.dim();
    let object = object_box(l.object.view()).context("mask has no object pixel")?;
    let root_box = expand_box(object, rows, cols);
    let free = (root_box.row0..root_box.row1)
        .flat_map(|r| (root_box.col0..root_box.col1).map(move |c| (r, c)))
        .any(|rc| !l.object[rc]);
    if !free {
        refuse!(
            "mask {}: the object fills its whole expanded box, leaving no pixel for grass roots; give an image with background around the object",
            mask.display()
        );
    }
    let palette = if !colours.is_empty() {
        colours.to_vec()
    } else {
        greenest_colours(l.rgb.view(), l.object.view(), PALETTE_SIZE).unwrap_or_else(|| {
            progress.note(&format!("{}: no green pixel to take grass colours from; using the default greens (give --color to choose)", image.display()));
            DEFAULT_GRASS.to_vec()
        })
    };
    let stem = image
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "image".into());
    Ok(Base {
        image: image.to_path_buf(),
        mask: mask.to_path_buf(),
        stem,
        palette,
        object,
        rows,
        cols,
    })
}

fn load_pair(image: &Path, mask: &Path) -> Result<Loaded> {
    let rgb = read_rgb(image)?;
    let (rows, cols, _) = rgb.dim();
    let object = read_mask(mask, image, rows, cols)?;
    Ok(Loaded { rgb, object })
}

fn load(b: &Base) -> Result<Loaded> {
    let l = load_pair(&b.image, &b.mask)?;
    if l.object.dim() != (b.rows, b.cols) {
        refuse!("{} changed during the run", b.image.display());
    }
    Ok(l)
}

/// YOLO label of the object's tight box: `class cx cy w h`, normalised to 0–1.
fn yolo_label(class_id: u32, b: &PixelBox, rows: usize, cols: usize) -> String {
    let (w, h) = (cols as f64, rows as f64);
    format!(
        "{class_id} {:.6} {:.6} {:.6} {:.6}\n",
        (b.col0 + b.col1) as f64 / 2.0 / w,
        (b.row0 + b.row1) as f64 / 2.0 / h,
        b.cols() as f64 / w,
        b.rows() as f64 / h
    )
}

fn one_image(
    i: usize,
    b: usize,
    base: &Base,
    l: &Loaded,
    params: GrassParams,
    a: &OccludeRequest,
    out: &Path,
) -> Result<Row> {
    let mut rng = image_rng(a.seed, i, 1);
    let grass = grow_grass(l.object.view(), &params, &base.palette, &mut rng)
        .with_context(|| format!("mask {}", base.mask.display()))?;
    let mut rgb = l.rgb.clone();
    paint(&grass, rgb.view_mut())?;
    let occ = occlusion_pct(l.object.view(), grass.mask.view()).unwrap_or(0.0);
    let name = format!("{}_{i:05}", base.stem);
    let write = |p: PathBuf, bytes: Vec<u8>| {
        std::fs::write(&p, bytes).with_context(|| format!("cannot write {}", p.display()))
    };
    write(
        out.join("images").join(format!("{name}.png")),
        png_rgb(rgb.view())?,
    )?;
    write(
        out.join("grass").join(format!("{name}.png")),
        png_mask(grass.mask.view())?,
    )?;
    write(
        out.join("labels").join(format!("{name}.txt")),
        yolo_label(a.class_id, &base.object, base.rows, base.cols).into_bytes(),
    )?;
    Ok(Row {
        file: format!("{name}.png"),
        base: b,
        params,
        occlusion_pct: occ,
        roots: grass.roots.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colours_and_labels() {
        assert_eq!(
            "#4a7a2a".parse::<Colour>().unwrap(),
            Colour([0x4a, 0x7a, 0x2a])
        );
        assert_eq!(
            "4A7A2A".parse::<Colour>().unwrap(),
            Colour([0x4a, 0x7a, 0x2a])
        );
        assert!("#4a7a2".parse::<Colour>().is_err());
        assert!("#4a7a2g".parse::<Colour>().is_err());
        let b = PixelBox {
            row0: 10,
            row1: 20,
            col0: 40,
            col1: 60,
        };
        assert_eq!(
            yolo_label(0, &b, 100, 200),
            "0 0.250000 0.150000 0.100000 0.100000\n"
        );
    }
}
