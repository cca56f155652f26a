//! Reading a detector's pixel-space outputs with the images they refer to, for
//! [`crate::import`]: YOLO label files (one per image tile) or COCO results, each
//! image's geotransform and CRS through GDAL (a GeoTIFF, or a JPEG/PNG with a world file
//! and an `.aux.xml`/`.prj`), and the boxes taken to world coordinates and merged at the
//! tiles' seams.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use gdal::spatial_ref::SpatialRef;
use gdal::Dataset;
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::import::coco::{parse_instances, parse_results};
use crate::import::merge::{merge_seams, GeoBox, MergedBox};
use crate::import::yolo::{names_from_lines, names_from_yaml, parse_labels};
use crate::import::{pixel_box_to_world, ImportStats};
use crate::io::vector::features::read_text;
use crate::io::vector::spatial_ref;

/// Which detector output to read.
#[derive(Debug, Clone)]
pub enum DetectorFiles {
    /// A folder of YOLO label files, and the class names (else `data.yaml` in or above
    /// the folder, or its `classes.txt`).
    Yolo {
        /// The label folder.
        labels: PathBuf,
        /// A `data.yaml` or one-name-per-line file.
        names: Option<PathBuf>,
    },
    /// COCO results and the instances file naming their images and categories.
    Coco {
        /// The results (a JSON array).
        results: PathBuf,
        /// The instances file (`images`, `categories`).
        instances: PathBuf,
    },
}

/// An import to run.
#[derive(Debug, Clone)]
pub struct ImportRequest {
    /// The detector's files.
    pub files: DetectorFiles,
    /// The folder of the images the boxes were drawn on.
    pub images: PathBuf,
    /// The CRS of images that declare none (`--images-crs`).
    pub images_crs: Option<String>,
    /// Merge seam duplicates at this IoS; `None`: keep every box.
    pub min_ios: Option<f64>,
}

impl ImportRequest {
    /// The files and folders the import reads, with the options that name them (for
    /// the never-write-over-an-input check).
    pub fn paths(&self) -> Vec<(&'static str, &Path)> {
        let mut v: Vec<(&'static str, &Path)> = match &self.files {
            DetectorFiles::Yolo { labels, names } => {
                let mut v = vec![("--yolo", labels.as_path())];
                v.extend(names.as_deref().map(|n| ("--names", n)));
                v
            }
            DetectorFiles::Coco { results, instances } => {
                vec![("--coco", results.as_path()), ("--coco-images", instances)]
            }
        };
        v.push(("--images", &self.images));
        v
    }
}

/// Georeferenced detections.
#[derive(Debug)]
pub struct Imported {
    /// The detections, in the images' CRS, in a canonical order.
    pub boxes: Vec<MergedBox>,
    /// The images' CRS.
    pub crs: SpatialRef,
    /// Where the CRS came from.
    pub crs_note: String,
    /// What was read and merged.
    pub stats: ImportStats,
    /// Every file read, with its role (for manifests).
    pub inputs: Vec<(String, PathBuf)>,
    /// What did not stop the import, in the detector's words: labels matched to
    /// their image only when case is ignored, boxes without a confidence.
    pub warnings: Vec<String>,
}

fn err(path: &Path, message: impl Into<String>) -> Error {
    Error::Vector {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

const IMAGE_EXTENSIONS: &[&str] = &["tif", "tiff", "jpg", "jpeg", "png", "jp2", "webp"];
const SIDECARS: &[&str] = &[
    "tfw", "tifw", "jgw", "jpgw", "pgw", "pngw", "wld", "j2w", "prj",
];

/// An image's placement.
struct Tile {
    width: usize,
    height: usize,
    geotransform: [f64; 6],
    srs: Option<SpatialRef>,
}

fn open_tile(path: &Path) -> Result<Tile> {
    let ds = Dataset::open(path).map_err(|e| Error::NotARaster {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    let (width, height) = ds.raster_size();
    let gt = ds.geo_transform().map_err(|_| Error::NoGeoreference {
        path: path.to_path_buf(),
        what: "no georeferencing (give the tile as a GeoTIFF, or a world file such as .jgw/.pgw/.wld beside it)".into(),
    })?;
    if gt == [0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
        return Err(Error::NoGeoreference {
            path: path.to_path_buf(),
            what: "no georeferencing (give the tile as a GeoTIFF, or a world file such as .jgw/.pgw/.wld beside it)".into(),
        });
    }
    if gt[2] != 0.0 || gt[4] != 0.0 {
        return Err(Error::Rotated {
            path: path.to_path_buf(),
            geotransform: gt,
        });
    }
    Ok(Tile {
        width,
        height,
        geotransform: gt,
        srs: ds.spatial_ref().ok(),
    })
}

/// The images of a folder by file stem.
fn images_by_stem(dir: &Path) -> Result<BTreeMap<String, PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        err(
            dir,
            format!("cannot list the images folder ({e}); give --images DIR"),
        )
    })?;
    let mut out: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for p in paths {
        let ext = p
            .extension()
            .map(|e| e.to_string_lossy().to_lowercase())
            .unwrap_or_default();
        if !IMAGE_EXTENSIONS.contains(&ext.as_str()) || !p.is_file() {
            continue;
        }
        let stem = p
            .file_stem()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        if let Some(other) = out.insert(stem.clone(), p.clone()) {
            return Err(err(
                &p,
                format!(
                    "two images share the name `{stem}` ({} and {}): keep one per tile",
                    other.display(),
                    p.display()
                ),
            ));
        }
    }
    Ok(out)
}

/// An image and its georeferencing sidecars, as recorded inputs.
fn image_inputs(image: &Path) -> Vec<(String, PathBuf)> {
    std::iter::once(("image".to_string(), image.to_path_buf()))
        .chain(
            sidecars(image)
                .into_iter()
                .map(|p| ("image georeferencing".to_string(), p)),
        )
        .collect()
}

/// The image's georeferencing sidecars that exist (world file, .prj, .aux.xml).
fn sidecars(image: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = SIDECARS
        .iter()
        .map(|e| image.with_extension(e))
        .filter(|p| p.is_file())
        .collect();
    let aux = PathBuf::from(format!("{}.aux.xml", image.display()));
    if aux.is_file() {
        v.push(aux);
    }
    v
}

/// The images' common CRS: every tile's own must agree; tiles without one take
/// `--images-crs`; a tile whose own differs from `--images-crs` is refused.
struct CrsChooser {
    given: Option<(SpatialRef, String)>,
    found: Option<(SpatialRef, PathBuf)>,
    without: Option<PathBuf>,
}

impl CrsChooser {
    fn new(given: Option<&str>) -> Result<Self> {
        let given = match given {
            Some(d) => Some((spatial_ref(d, "--images-crs")?, d.to_string())),
            None => None,
        };
        Ok(CrsChooser {
            given,
            found: None,
            without: None,
        })
    }

    fn see(&mut self, path: &Path, srs: Option<SpatialRef>) -> Result<()> {
        let Some(s) = srs else {
            self.without.get_or_insert_with(|| path.to_path_buf());
            return Ok(());
        };
        if let Some((g, d)) = &self.given {
            if *g != s {
                return Err(err(path, format!("declares its own CRS ({}), which differs from --images-crs {d}: fix the tile's georeferencing or drop --images-crs", s.name().unwrap_or_default())));
            }
        }
        match &self.found {
            Some((f, first)) if *f != s => Err(err(
                path,
                format!(
                    "is in CRS {}, but {} is in {}: all tiles of one import must share a CRS",
                    s.name().unwrap_or_default(),
                    first.display(),
                    f.name().unwrap_or_default()
                ),
            )),
            Some(_) => Ok(()),
            None => {
                self.found = Some((s, path.to_path_buf()));
                Ok(())
            }
        }
    }

    fn finish(self, images: &Path) -> Result<(SpatialRef, String)> {
        match (self.found, self.given, self.without) {
            (Some((s, first)), None, Some(p)) => Err(err(&p, format!("declares no CRS, while {} is in {}: give --images-crs EPSG:<code> for the tiles without one (or add their .aux.xml / .prj), so that no tile takes another's CRS by chance", first.display(), s.name().unwrap_or_default()))),
            (Some((s, first)), _, _) => {
                let note = format!(
                    "{} (the tiles' own CRS, e.g. {})",
                    s.name().unwrap_or_default(),
                    first.display()
                );
                Ok((s, note))
            }
            (None, Some((g, d)), _) => Ok((g, format!("{d} (--images-crs)"))),
            (None, None, Some(p)) => Err(err(&p, "declares no CRS (a world file holds no CRS): give it with --images-crs EPSG:<code>, or add a .prj / .aux.xml beside the image")),
            (None, None, None) => Err(err(images, "no images found: give the folder of the tiles the detector ran on (GeoTIFF, or JPEG/PNG with world files)")),
        }
    }
}

/// YOLO class names: `--names`, else `data.yaml` in the label folder or its parent,
/// else the folder's `classes.txt`.
fn yolo_names(labels: &Path, names: Option<&Path>) -> Result<(Vec<String>, PathBuf)> {
    let candidates: Vec<PathBuf> = match names {
        Some(n) => vec![n.to_path_buf()],
        None => {
            let mut v = vec![labels.join("data.yaml"), labels.join("data.yml")];
            if let Some(parent) = labels.parent() {
                v.push(parent.join("data.yaml"));
                v.push(parent.join("data.yml"));
            }
            v.push(labels.join("classes.txt"));
            v
        }
    };
    let Some(file) = candidates
        .into_iter()
        .find(|p| names.is_some() || p.is_file())
    else {
        return Err(err(labels, "no class names: give --names FILE (a YOLO data.yaml, or one class name per line), or put data.yaml in the label folder"));
    };
    let text = read_text(&file)?;
    let is_yaml = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("yaml") || e.eq_ignore_ascii_case("yml"));
    let list = if is_yaml {
        names_from_yaml(&text).map_err(|m| err(&file, m))?
    } else {
        names_from_lines(&text)
    };
    if list.is_empty() {
        return Err(err(&file, "no class names in it"));
    }
    Ok((list, file))
}

/// The note of YOLO label files that match their image only when case is ignored.
fn folded_case_note(files: &[PathBuf], matched: &[Option<(PathBuf, bool)>]) -> Option<String> {
    let folded: Vec<String> = files
        .iter()
        .zip(matched)
        .filter_map(|(f, m)| {
            let (image, exact) = m.as_ref()?;
            (!exact).then(|| {
                format!(
                    "{} → {}",
                    f.file_name().unwrap_or_default().to_string_lossy(),
                    image.file_name().unwrap_or_default().to_string_lossy()
                )
            })
        })
        .collect();
    (!folded.is_empty()).then(|| {
        format!(
            "{} YOLO label files match their image only when case is ignored, and were read so ({}); rename them to their images' names so that tools that match case find them too",
            folded.len(),
            short_list(&folded, 5)
        )
    })
}

/// Reads YOLO labels into world boxes.
fn read_yolo(
    labels: &Path,
    names: Option<&Path>,
    images: &BTreeMap<String, PathBuf>,
    crs: &mut CrsChooser,
    stats: &mut ImportStats,
    inputs: &mut Vec<(String, PathBuf)>,
    warnings: &mut Vec<String>,
) -> Result<Vec<GeoBox>> {
    let (names, names_file) = yolo_names(labels, names)?;
    inputs.push(("class names".into(), names_file));
    let entries = std::fs::read_dir(labels).map_err(|e| {
        err(
            labels,
            format!("cannot list the label folder ({e}); give --yolo DIR"),
        )
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.is_file()
                && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("txt"))
                && p.file_name().is_some_and(|n| n != "classes.txt")
        })
        .collect();
    files.sort();
    let matched = match_labels(&files, images);
    let unmatched: Vec<&PathBuf> = files
        .iter()
        .zip(&matched)
        .filter(|(_, m)| m.is_none())
        .map(|(f, _)| f)
        .collect();
    if !unmatched.is_empty() {
        return Err(unmatched_labels(labels, &unmatched, images));
    }
    warnings.extend(folded_case_note(&files, &matched));
    let mut out = Vec::new();
    for (f, m) in files.into_iter().zip(matched) {
        let Some((image, _)) = m else { continue };
        let image = &image;
        let boxes = parse_labels(&read_text(&f)?)
            .map_err(|(line, m)| err(&f, format!("line {line}: {m}")))?;
        inputs.push(("YOLO labels".into(), f.clone()));
        if boxes.is_empty() {
            continue;
        }
        stats.images_with_boxes += 1;
        let tile = open_tile(image)?;
        crs.see(image, tile.srs)?;
        let name = image
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        for b in boxes {
            stats.boxes_without_score += usize::from(b.conf.is_none());
            let class = names.get(b.class).ok_or_else(|| {
                err(&f, format!("line {}: class {} has no name ({} names known): give the detector's --names", b.line, b.class, names.len()))
            })?;
            out.push(GeoBox {
                bbox: pixel_box_to_world(&tile.geotransform, b.pixels(tile.width, tile.height)),
                class: class.clone(),
                score: b.conf,
                image: name.clone(),
            });
        }
    }
    Ok(out)
}

/// Each label file's image: the one of the same stem, else the one whose stem differs
/// only in case when there is exactly one (`true`: matched exactly).
fn match_labels(
    files: &[PathBuf],
    images: &BTreeMap<String, PathBuf>,
) -> Vec<Option<(PathBuf, bool)>> {
    let mut folded: BTreeMap<String, Vec<&PathBuf>> = BTreeMap::new();
    for (stem, p) in images {
        folded.entry(stem.to_lowercase()).or_default().push(p);
    }
    files
        .iter()
        .map(|f| {
            let stem = f.file_stem().unwrap_or_default().to_string_lossy();
            if let Some(p) = images.get(stem.as_ref()) {
                return Some((p.clone(), true));
            }
            match folded.get(&stem.to_lowercase()).map(Vec::as_slice) {
                Some([one]) => Some(((*one).clone(), false)),
                _ => None,
            }
        })
        .collect()
}

/// The refusal for label files without an image: every one of them, at once, with
/// the images there are and the fix.
fn unmatched_labels(
    labels: &Path,
    unmatched: &[&PathBuf],
    images: &BTreeMap<String, PathBuf>,
) -> Error {
    let names: Vec<String> = unmatched
        .iter()
        .map(|f| {
            f.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let seen: Vec<String> = images
        .values()
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let there = match seen.len() {
        0 => "the images folder holds no image (.tif, .jpg, .png, …)".to_string(),
        n => format!("the images folder holds {n}: {}", short_list(&seen, 5)),
    };
    err(
        labels,
        format!(
            "{} of the label files have no image of the same name (any extension, any case): {}; {there}. Give --images the folder of the tiles these labels were made on, or remove the labels of tiles that are gone",
            names.len(),
            short_list(&names, 20)
        ),
    )
}

/// `a, b, c and 7 more`, each shown, not obeyed ([`crate::text::short`]).
fn short_list(items: &[String], at_most: usize) -> String {
    let shown = items
        .iter()
        .take(at_most)
        .map(|s| crate::text::short(s, 80))
        .collect::<Vec<_>>()
        .join(", ");
    match items.len() {
        n if n > at_most => format!("{shown} and {} more", n - at_most),
        _ => shown,
    }
}

/// The image file `file_name` (of image `id` in `instances`) in the images folder
/// `dir`: as named, else by its base name.
///
/// # Errors
/// The image is not in the folder.
fn coco_image(
    dir: &Path,
    instances: &Path,
    id: impl std::fmt::Display,
    file_name: &str,
) -> Result<PathBuf> {
    let direct = dir.join(file_name);
    let path = if direct.is_file() {
        direct
    } else {
        let base = Path::new(file_name).file_name().unwrap_or_default();
        dir.join(base)
    };
    if !path.is_file() {
        return Err(err(
            instances,
            format!(
                "image {id}: `{file_name}` is not in the images folder {}",
                dir.display()
            ),
        ));
    }
    Ok(path)
}

/// Reads COCO results into world boxes.
fn read_coco(
    results: &Path,
    instances: &Path,
    dir: &Path,
    crs: &mut CrsChooser,
    stats: &mut ImportStats,
    inputs: &mut Vec<(String, PathBuf)>,
) -> Result<Vec<GeoBox>> {
    let res = parse_results(&read_text(results)?).map_err(|m| err(results, m))?;
    let inst = parse_instances(&read_text(instances)?).map_err(|m| err(instances, m))?;
    inputs.push(("COCO results".into(), results.to_path_buf()));
    inputs.push(("COCO instances".into(), instances.to_path_buf()));
    let (by_id, cats) = inst.index().map_err(|m| err(instances, m))?;
    stats.images = by_id.len();
    let mut grouped: BTreeMap<_, Vec<_>> = BTreeMap::new();
    for (k, r) in res.iter().enumerate() {
        grouped.entry(&r.image_id).or_default().push((k, r));
    }
    let mut out = Vec::new();
    for (id, rs) in grouped {
        let Some(im) = by_id.get(id) else {
            return Err(err(
                results,
                format!(
                    "result {}: image_id {id} is not in {}'s images",
                    rs[0].0 + 1,
                    instances.display()
                ),
            ));
        };
        let path = coco_image(dir, instances, id, &im.file_name)?;
        let tile = open_tile(&path)?;
        if let (Some(w), Some(h)) = (im.width, im.height) {
            if (w, h) != (tile.width, tile.height) {
                return Err(err(&path, format!("is {} × {} px but {} says {w} × {h}: the boxes would be mis-scaled; give the images the detector ran on", tile.width, tile.height, instances.display())));
            }
        }
        crs.see(&path, tile.srs)?;
        inputs.extend(image_inputs(&path));
        stats.images_with_boxes += 1;
        let name = path
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        for (k, r) in rs {
            let class = cats.get(&r.category_id).ok_or_else(|| {
                err(
                    results,
                    format!(
                        "result {}: category_id {} is not in {}'s categories",
                        k + 1,
                        r.category_id,
                        instances.display()
                    ),
                )
            })?;
            stats.boxes_without_score += usize::from(r.score.is_none());
            let [x, y, w, h] = r.bbox;
            let (tw, th) = (tile.width as f64, tile.height as f64);
            if x < -1.0 || y < -1.0 || x + w > tw + 1.0 || y + h > th + 1.0 {
                return Err(err(results, format!("result {}: bbox {:?} reaches outside image {id} ({} × {} px): COCO boxes are [x, y, width, height] in the image's pixels", k + 1, r.bbox, tile.width, tile.height)));
            }
            out.push(GeoBox {
                bbox: pixel_box_to_world(&tile.geotransform, (x, y, x + w, y + h)),
                class: class.to_string(),
                score: r.score,
                image: name.clone(),
            });
        }
    }
    Ok(out)
}

/// Runs an import: reads the detector's files and images, maps every box to world
/// coordinates, merges seam duplicates.
///
/// # Errors
/// Every problem names its file (and line or result), what is wrong and the fix.
pub fn import_detections(req: &ImportRequest) -> Result<Imported> {
    if !req.images.is_dir() {
        return Err(err(
            &req.images,
            "is not a folder: give --images the folder of the image tiles the detector ran on",
        ));
    }
    let images = images_by_stem(&req.images)?;
    let mut crs = CrsChooser::new(req.images_crs.as_deref())?;
    let mut inputs = Vec::new();
    let mut warnings = Vec::new();
    let mut stats = ImportStats {
        min_ios: req.min_ios,
        ..Default::default()
    };
    let boxes = match &req.files {
        DetectorFiles::Yolo { labels, names } => {
            if !labels.is_dir() {
                return Err(err(labels, "is not a folder: give --yolo the folder of YOLO label files (one .txt per image)"));
            }
            stats.format = "yolo".into();
            stats.images = images.len();
            let b = read_yolo(
                labels,
                names.as_deref(),
                &images,
                &mut crs,
                &mut stats,
                &mut inputs,
                &mut warnings,
            )?;
            // The images themselves (and their georeferencing) are inputs too.
            for p in images.values() {
                inputs.extend(image_inputs(p));
            }
            b
        }
        DetectorFiles::Coco { results, instances } => {
            stats.format = "coco".into();
            read_coco(
                results,
                instances,
                &req.images,
                &mut crs,
                &mut stats,
                &mut inputs,
            )?
        }
    };
    if boxes.is_empty() {
        // No box: the CRS still comes from the images (an empty survey is a result).
        if let Some(p) = images.values().next() {
            crs.see(p, open_tile(p)?.srs)?;
        }
    }
    let (srs, crs_note) = crs.finish(&req.images)?;
    stats.boxes = boxes.len();
    let merged = merged_in_order(&boxes, req.min_ios);
    stats.merged = merged.iter().map(|m| m.merged).sum();
    stats.detections = merged.len();
    for m in &merged {
        *stats.per_class.entry(m.class.clone()).or_default() += 1;
    }
    warnings.extend(stats.score_warning());
    Ok(Imported {
        boxes: merged,
        crs: srs,
        crs_note,
        stats,
        inputs,
        warnings,
    })
}

/// The properties of an imported detection.
#[derive(serde::Serialize)]
struct ImportedFields<'a> {
    /// `D0001`, … in the canonical order.
    id: String,
    /// The detector's class name.
    class: &'a str,
    /// The detector's confidence.
    score: Option<f64>,
    /// The tiles it was seen on, `;`-separated.
    images: String,
    /// How many boxes were merged into it.
    merged: usize,
}

/// The boxes with seam duplicates merged at `min_ios` (none merged without), in a
/// canonical order: by box, then class, then score.
fn merged_in_order(boxes: &[GeoBox], min_ios: Option<f64>) -> Vec<MergedBox> {
    let mut merged = merge_seams(boxes, min_ios.unwrap_or(f64::INFINITY));
    merged.sort_by(|a, b| {
        let k = |m: &MergedBox| [m.bbox.0, m.bbox.1, m.bbox.2, m.bbox.3];
        k(a).iter()
            .zip(k(b).iter())
            .map(|(x, y)| x.total_cmp(y))
            .find(|o| o.is_ne())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then_with(|| a.class.cmp(&b.class))
            .then_with(|| a.score.unwrap_or(-1.0).total_cmp(&b.score.unwrap_or(-1.0)))
    });
    merged
}

/// The detections as GeoJSON features (Polygon boxes in the images' CRS) with `id`,
/// `class`, `score`, `images` and `merged` properties.
pub fn detection_features(imported: &Imported) -> Vec<geojson::Feature> {
    imported
        .boxes
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let (a, b, c, d) = m.bbox;
            let ring = vec![vec![a, b], vec![c, b], vec![c, d], vec![a, d], vec![a, b]];
            let props = ImportedFields {
                id: format!("D{:04}", i + 1),
                class: &m.class,
                score: m.score,
                images: m.images.join(";"),
                merged: m.merged,
            };
            let props = match serde_json::to_value(props) {
                Ok(Value::Object(map)) => map,
                _ => Map::new(),
            };
            geojson::Feature {
                bbox: None,
                geometry: Some(geojson::Geometry::new(geojson::Value::Polygon(vec![ring]))),
                id: None,
                properties: Some(props),
                foreign_members: None,
            }
        })
        .collect()
}
