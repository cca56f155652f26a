//! `clearsight import`: a detector's pixel boxes on image tiles (YOLO labels or COCO
//! results) to one georeferenced detections file, duplicates at tile seams merged.
//! `report` takes the same flags ([`DetectorArgs`]) instead of `--detections`. The work
//! is [`import_to_file`]'s.

use std::path::PathBuf;

use anyhow::bail;
use clearsight::import::DEFAULT_MIN_IOS;
use clearsight::io::vector::detector_output::{DetectorFiles, ImportRequest};
use clearsight::io::vector::import_file::import_to_file;

use super::how::How;

/// Where a detector's pixel-space outputs are.
#[derive(Debug, Clone, clap::Args)]
pub struct DetectorArgs {
    /// A folder of YOLO label files (`class cx cy w h [conf]` per line, one .txt per image).
    #[arg(
        help_heading = "Inputs",
        long,
        value_name = "LABELS_DIR",
        conflicts_with = "coco",
        requires = "images"
    )]
    pub yolo: Option<PathBuf>,
    /// YOLO class names: a data.yaml or one name per line (default: data.yaml in or
    /// above the label folder, or its classes.txt).
    #[arg(help_heading = "Inputs", long, value_name = "FILE", requires = "yolo")]
    pub names: Option<PathBuf>,
    /// COCO detection results (JSON array of {image_id, category_id, bbox, score}).
    #[arg(help_heading = "Inputs", long, value_name = "RESULTS.json", requires_all = ["coco_images", "images"])]
    pub coco: Option<PathBuf>,
    /// The COCO instances file naming the results' images and categories.
    #[arg(
        help_heading = "Inputs",
        long = "coco-images",
        value_name = "INSTANCES.json",
        requires = "coco"
    )]
    pub coco_images: Option<PathBuf>,
    /// The folder of the image tiles the detector ran on (GeoTIFF, or JPEG/PNG with a
    /// world file).
    #[arg(help_heading = "Inputs", long, value_name = "DIR")]
    pub images: Option<PathBuf>,
    /// CRS of tiles that declare none (a world file holds no CRS), e.g. EPSG:32636.
    #[arg(help_heading = "Inputs", long = "images-crs", value_name = "CRS")]
    pub images_crs: Option<String>,
    /// Merge same-class boxes whose intersection over the smaller box is at least this
    /// share of the smaller box (0–1).
    #[arg(help_heading = "Method", long = "merge-ios", default_value_t = DEFAULT_MIN_IOS, value_name = "SHARE")]
    pub merge_ios: f64,
    /// Keep every box (no merging at tile seams).
    #[arg(help_heading = "Method", long = "no-merge")]
    pub no_merge: bool,
}

impl DetectorArgs {
    /// The import these flags ask for, if any.
    ///
    /// # Errors
    /// A threshold outside (0, 1].
    pub fn request(&self) -> anyhow::Result<Option<ImportRequest>> {
        if !(self.merge_ios > 0.0 && self.merge_ios <= 1.0) {
            bail!(
                "--merge-ios {}: give an intersection-over-smaller threshold in (0, 1], e.g. 0.5",
                self.merge_ios
            );
        }
        let files = match (&self.yolo, &self.coco, &self.coco_images) {
            (Some(l), _, _) => DetectorFiles::Yolo {
                labels: l.clone(),
                names: self.names.clone(),
            },
            (None, Some(r), Some(i)) => DetectorFiles::Coco {
                results: r.clone(),
                instances: i.clone(),
            },
            (None, Some(_), None) => bail!("--coco needs --coco-images INSTANCES.json (the file naming its images and categories)"),
            (None, None, _) => return Ok(None),
        };
        let Some(images) = self.images.clone() else {
            bail!("give --images DIR, the folder of the image tiles the detector ran on");
        };
        Ok(Some(ImportRequest {
            files,
            images,
            images_crs: self.images_crs.clone(),
            min_ios: (!self.no_merge).then_some(self.merge_ios),
        }))
    }
}

/// Arguments of `clearsight import`.
#[derive(Debug, clap::Args)]
#[command(
    override_usage = "clearsight import (--yolo <LABELS_DIR> | --coco <RESULTS.json> --coco-images <INSTANCES.json>) --images <DIR> --output <OUTPUT> [OPTIONS]"
)]
pub struct Args {
    /// The detector's outputs and images.
    #[command(flatten)]
    pub detector: DetectorArgs,
    /// Output detections file (GeoJSON, WGS84 longitude/latitude as RFC 7946 asks).
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
}

/// Runs `clearsight import`.
///
/// # Errors
/// Bad input (named), I/O failures; nothing half-written.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let Some(req) = a.detector.request()? else {
        bail!("give --yolo LABELS_DIR --images DIR, or --coco RESULTS.json --coco-images INSTANCES.json --images DIR");
    };
    let imported = import_to_file(&req, &a.output, how.force)?;
    if !how.quiet {
        eprintln!("{}", imported.stats.sentence());
        eprintln!("wrote {}", a.output.display());
    }
    super::print_warnings(&imported.warnings, how.quiet, None);
    Ok(())
}
