//! `clearsight simulate`: write a deterministic synthetic survey site. The work is
//! [`clearsight::sim::site_files::write_site`]'s; this file asks for it and records the
//! files in the manifest.

use std::path::PathBuf;

use clearsight::sim::site_files::{write_site, SimulateRequest};
use clearsight::units::Length;

use super::bundle::Bundle;
use super::how::How;
use super::progress::Shown;

/// Arguments of `clearsight simulate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Random seed: the same seed gives the same site, byte for byte.
    #[arg(help_heading = "Method", long, default_value_t = 1)]
    pub seed: u64,
    /// Side of the square site (metres, or a length with its unit).
    #[arg(
        help_heading = "Method",
        long = "size-m",
        default_value = "40m",
        value_name = "LENGTH"
    )]
    pub size_m: Length,
    /// Ground sampling distance (pixel size).
    #[arg(
        help_heading = "Method",
        long,
        default_value = "0.01m",
        value_name = "LENGTH"
    )]
    pub gsd: Length,
    /// EPSG code of the projected (metric) CRS to place the site in.
    #[arg(help_heading = "Outputs", long, default_value_t = 32636)]
    pub epsg: u32,
    /// Simulate a field detector that departs from its curve as real ones do: logit p =
    /// offset + 0.8 · logit(Recall), the offset drawn per site (seed) from [−1.4, 0.2].
    #[arg(help_heading = "Method", long = "field-departure")]
    pub field_departure: bool,
    /// Also write the orthomosaic (ortho.tif) and the overlapping image tiles a detector
    /// ran on, with the detections as YOLO labels per tile (tiles/).
    #[arg(help_heading = "Outputs", long)]
    pub imagery: bool,
    /// Output folder.
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
}

/// Runs `clearsight simulate`.
///
/// # Errors
/// Bad parameters, I/O failures.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let request = SimulateRequest {
        seed: a.seed,
        size_m: a.size_m.metres(),
        gsd_m: a.gsd.metres(),
        epsg: a.epsg,
        field_departure: a.field_departure,
        imagery: a.imagery,
        output: a.output.clone(),
        force: how.force,
    };
    let made = write_site(&request, &mut Shown::new(how.quiet))?;
    let mut bundle = Bundle::new(
        a.output.join("manifest.json"),
        serde_json::to_value(&made.parameters)?,
    );
    for (role, file) in made.files {
        bundle.output(&role, file)?;
    }
    bundle.commit()?;
    made.folders.keep();
    if !how.quiet {
        eprintln!("wrote {}: {}", a.output.display(), made.said);
    }
    Ok(())
}
