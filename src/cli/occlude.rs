//! `clearsight occlude`: grow synthetic grass over images of an object (paper §2.2) and
//! write the occluded images, grass masks, YOLO labels and `occlusion.csv`. The work is
//! [`clearsight::calibrate::occlude`]'s; this file asks for it.

use std::path::PathBuf;

use clearsight::calibrate::occlude::{occlude, Colour, OccludeRequest};
use clearsight::calibrate::params::ParamRange;

use super::how::How;
use super::progress::Shown;

/// Arguments of `clearsight occlude`.
#[derive(Debug, clap::Args)]
#[command(
    override_usage = "clearsight occlude (--image <IMAGE> --mask <MASK> | --pairs <PAIRS>) --output <OUTPUT> [OPTIONS]"
)]
pub struct Args {
    /// Base image showing the object (PNG, JPEG or TIFF); give --mask with it.
    #[arg(
        help_heading = "Inputs",
        long,
        requires = "mask",
        conflicts_with = "pairs"
    )]
    pub image: Option<PathBuf>,
    /// Object mask for --image: same size, 0 = background, one other value (1 or 255) =
    /// object. Masks with more grey levels are refused (threshold them first).
    #[arg(help_heading = "Inputs", long, requires = "image")]
    pub mask: Option<PathBuf>,
    /// Several image/mask pairs: a folder with name.png + name_mask.png files, or a list
    /// file with one `image,mask` line per pair (paths relative to the list file).
    #[arg(help_heading = "Inputs", long, conflicts_with = "image")]
    pub pairs: Option<PathBuf>,
    /// Roots per pixel of the expanded box: min:max, or one value to hold it fixed.
    #[arg(
        help_heading = "Method",
        long,
        default_value = "0.001:0.03",
        value_name = "MIN:MAX"
    )]
    pub density: ParamRange,
    /// Blade length in pixels: min:max or one value.
    #[arg(
        help_heading = "Method",
        long,
        default_value = "5:60",
        value_name = "MIN:MAX"
    )]
    pub length: ParamRange,
    /// Blade width in pixels (w paints w−1 extra pixels below each blade pixel): min:max
    /// or one value.
    #[arg(
        help_heading = "Method",
        long,
        default_value = "1:6",
        value_name = "MIN:MAX"
    )]
    pub width: ParamRange,
    /// Grass colour (#RRGGBB); repeat for several. Default: the base image's greenest pixels.
    #[arg(help_heading = "Method", long = "color", value_name = "#RRGGBB")]
    pub colors: Vec<Colour>,
    /// Lay the parameters on a grid (--steps levels per ranged parameter, cycled over the
    /// images) instead of drawing them at random.
    #[arg(help_heading = "Method", long)]
    pub grid: bool,
    /// Levels per ranged parameter with --grid.
    #[arg(
        help_heading = "Method",
        long,
        default_value = "5",
        value_name = "LEVELS"
    )]
    pub steps: usize,
    /// Random seed: the same seed and inputs give the same files, whatever the thread count.
    #[arg(help_heading = "Method", long, default_value_t = 1)]
    pub seed: u64,
    /// Number of occluded images to write (spread evenly over the pairs).
    #[arg(
        help_heading = "Outputs",
        long,
        default_value = "500",
        value_name = "IMAGES"
    )]
    pub count: usize,
    /// Class index written in the YOLO label files.
    #[arg(help_heading = "Outputs", long = "class-id", default_value_t = 0)]
    pub class_id: u32,
    /// Output folder (new or empty; with --force, an earlier occlude run's, replaced
    /// whole): images/, grass/, labels/ and occlusion.csv.
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
}

/// Runs `clearsight occlude`.
///
/// # Errors
/// Bad inputs or parameters (nothing is written then), an output folder that is not
/// empty (without `--force`) or holds more than an earlier run's output, I/O failures
/// (the output folder is then not created, or left as it was).
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let quiet = how.quiet;
    let request = OccludeRequest {
        image: a.image,
        mask: a.mask,
        pairs: a.pairs,
        count: a.count,
        density: a.density,
        length: a.length,
        width: a.width,
        colours: a.colors.iter().map(|c| c.0).collect(),
        grid: a.grid,
        steps: a.steps,
        class_id: a.class_id,
        seed: a.seed,
        output: a.output,
        force: how.force,
    };
    let done = occlude(&request, &mut Shown::new(quiet))?;
    if !quiet {
        eprintln!(
            "wrote {} images from {} base image(s) to {}: occlusion {:.1}–{:.1} %, mean {:.1} %",
            done.count,
            done.bases,
            request.output.display(),
            done.min_pct,
            done.max_pct,
            done.mean_pct
        );
    }
    Ok(())
}
