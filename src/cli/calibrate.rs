//! `clearsight calibrate`: fit a detector's recall curve to its results on occluded
//! images and write a model file for `detectability --model`; or, with `--field` or
//! `--field-table`, calibrate the map against field truth ([`super::calibrate_field`]).
//! The work is [`clearsight::calibrate::run`]'s; this file asks for it and prints.

use std::path::PathBuf;

use clap::ArgGroup;
use clearsight::calibrate::run::{CalibrateOutputs, CalibrateRequest, FitMethod};
use clearsight::units::Length;

use super::how::How;

/// Which fit goes into the model file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Maximum-likelihood logistic fit on the raw 0/1 outcomes.
    Mle,
    /// The paper's least squares on 1 % bin means.
    Binned,
}

/// Arguments of `clearsight calibrate`.
#[derive(Debug, clap::Args)]
#[command(group(ArgGroup::new("truth").required(true).args(["results", "field", "field_table"])))]
pub struct Args {
    /// Detector results (CSV): one row per image with occlusion_pct (0–100) and detected
    /// (0/1); optional score, class, file.
    #[arg(help_heading = "Inputs", long, value_name = "CSV")]
    pub results: Option<PathBuf>,
    /// A report folder made with --truth: field truth to calibrate the map on (repeat for
    /// every QA site; the folders' manifests are verified first).
    #[arg(help_heading = "Inputs", long, value_name = "DIR")]
    pub field: Vec<PathBuf>,
    /// Aggregated field results (CSV, one row per site or environment:
    /// name,predicted,hv_m,found,present), e.g. the paper's Table 1.
    #[arg(help_heading = "Inputs", long = "field-table", value_name = "CSV")]
    pub field_table: Option<PathBuf>,
    /// The base model a field calibration belongs to (default: the folders' own model, or
    /// the paper's for a table).
    #[arg(help_heading = "Inputs", long, value_name = "TOML")]
    pub model: Option<PathBuf>,
    /// occlusion.csv from `clearsight occlude`: take each image's occlusion from it,
    /// joined on the results' file column by file name.
    #[arg(help_heading = "Inputs", long, value_name = "CSV")]
    pub occlusion: Option<PathBuf>,
    /// Object class: only rows of this class are fitted (with a class column); the class
    /// name in the model. Default: the one class in the results, else "object".
    #[arg(help_heading = "Inputs", long)]
    pub class: Option<String>,
    /// Object height Ho for the model (metres, or with a unit: 2cm). Default 2cm (PFM-1).
    #[arg(help_heading = "Method", long, value_name = "LENGTH")]
    pub height: Option<Length>,
    /// Which fit to write.
    #[arg(help_heading = "Method", long, value_enum, default_value_t = Method::Mle)]
    pub method: Method,
    /// Draws (seeded) behind the held-out check of a field calibration; at least 1000.
    #[arg(help_heading = "Method", long, value_name = "N", default_value_t = clearsight::survey::calibrated::DEFAULT_DRAWS)]
    pub draws: usize,
    /// Fit every held-out fold of a field calibration from scratch instead of by the
    /// checked one-step refits from the fit of all sites (slower by about the number of
    /// sites; for audits).
    #[arg(help_heading = "Method", long = "exact-refits")]
    pub exact_refits: bool,
    /// Model file to write (TOML).
    #[arg(help_heading = "Outputs", short, long, value_name = "TOML")]
    pub output: PathBuf,
    /// Also write a self-contained HTML plot of the fits here.
    #[arg(help_heading = "Outputs", long, value_name = "HTML")]
    pub plot: Option<PathBuf>,
    /// Detector description written into the model.
    #[arg(help_heading = "Outputs", long)]
    pub detector: Option<String>,
}

/// Runs `clearsight calibrate --results RESULTS` (`--field` and `--field-table` runs go
/// to [`super::calibrate_field::run`]).
///
/// # Errors
/// Unreadable or invalid tables, data no curve can be fitted to, I/O failures; on error
/// no output is written.
pub fn run(a: Args, results: PathBuf, how: How) -> anyhow::Result<()> {
    let request = CalibrateRequest {
        results,
        occlusion: a.occlusion.clone(),
        class: a.class.clone(),
        height: a.height,
        detector: a.detector.clone(),
        method: match a.method {
            Method::Mle => FitMethod::Mle,
            Method::Binned => FitMethod::Binned,
        },
        output: a.output.clone(),
        plot: a.plot.clone(),
        force: how.force,
    };
    let made = clearsight::calibrate::run::run(&request)?;
    print_report(&request, &made);
    if request.height.is_none() && !how.quiet {
        eprintln!("no --height given: the model assumes 2 cm (PFM-1); set --height to your object's height");
    }
    Ok(())
}

/// Both fits on stdout, and what was written.
fn print_report(r: &CalibrateRequest, made: &CalibrateOutputs) {
    let c = &made.calibration;
    let (m, b) = (&c.mle, &c.binned);
    outln!(
        "{}: {} images, {} detected, class {}",
        r.results.display(),
        c.n,
        c.n_detected,
        made.class
    );
    outln!(
        "binned least squares (paper): k = {:.6}, X0 = {:.4} %, LSE (sum of squared residuals) = {:.4}, R² = {:.4}, {} bins of 1 %",
        b.curve.k, b.curve.x0, b.sse, b.r2, b.points
    );
    outln!(
        "maximum likelihood:           k = {:.6} (95 % {:.6} … {:.6}), X0 = {:.4} % (95 % {:.4} … {:.4}), profile likelihood",
        m.curve.k, m.k_ci.lo, m.k_ci.hi, m.curve.x0, m.x0_ci.lo, m.x0_ci.hi
    );
    outln!("wrote {} ({} fit)", r.output.display(), r.method.label());
    if let Some(p) = &r.plot {
        outln!("wrote {}", p.display());
    }
}
