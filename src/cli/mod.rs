//! Command-line interface: argument types and dispatch. Each subcommand lives in its own
//! module with an `Args` struct and a `run` function; arguments are validated into the
//! library's parameter types before any work starts.

/// `println!` for results on stdout that shrugs off a closed pipe (`clearsight … | head`):
/// the outputs are written by then, and a reader that stopped early is no error.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

pub mod batch;
pub mod bundle;
pub mod calibrate;
pub mod calibrate_field;
pub mod detectability;
pub mod forecast;
pub mod how;
pub mod import;
pub mod occlude;
pub mod programme;
pub mod progress;
pub mod report;
pub mod sign;
pub mod simulate;
pub mod verify;

use clap::{Parser, Subcommand};

/// What the UAV detector could not see: detectability maps and missed-mine estimates.
#[derive(Debug, Parser)]
#[command(name = "clearsight", version, about, long_about = None)]
pub struct Cli {
    /// No progress bar.
    #[arg(long, short, global = true, help_heading = "General")]
    pub quiet: bool,
    /// Replace outputs that exist (never an input); without it, existing outputs are refused.
    #[arg(long, global = true, help_heading = "General")]
    pub force: bool,
    /// The subcommand.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// DSM → vegetation height, foliar cover and detectability per cell (GeoTIFF).
    Detectability(detectability::Args),
    /// Detections × detectability → what was missed per zone (HTML, GeoJSON, JSON).
    Report(Box<report::Args>),
    /// Detector pixel boxes on image tiles (YOLO, COCO) → one georeferenced detections file.
    Import(import::Args),
    /// Write a deterministic synthetic survey site (DSM, truth, detections, zones).
    Simulate(simulate::Args),
    /// Grow synthetic grass over images of an object: occluded images, labels, occlusion.csv.
    Occlude(occlude::Args),
    /// Fit a recall curve: to detector results on occluded images, or (`--field`) to QA
    /// sites' field recall; write a model file.
    Calibrate(calibrate::Args),
    /// Make an Ed25519 key pair for signing evidence (KEY and KEY.pub, minisign format).
    Keygen(sign::KeygenArgs),
    /// Sign a bundle's manifest.json (manifest.json.minisig, verifiable with minisign).
    Sign(sign::SignCmdArgs),
    /// Re-hash the files a manifest.json lists and say which differ or are missing.
    Verify(verify::Args),
    /// DSM + growth rate → detectability per zone and day: when and where to fly.
    Forecast(Box<forecast::Args>),
    /// Many report folders → one programme view: sites compared, zones ranked together.
    Programme(programme::Args),
    /// Run the report of every site in a CSV into OUT/SITE/: resumable, --jobs, --shard I/N.
    Batch(batch::Args),
}

/// Parses the command line (exiting with clap's message and status 2 on a bad one),
/// and refuses a flag the command would ignore: `verify` writes nothing, so a `--force`
/// given to it would promise what it cannot do.
pub fn parse() -> Cli {
    let cli = Cli::parse();
    if cli.force && matches!(cli.command, Command::Verify(_)) {
        let mut cmd = <Cli as clap::CommandFactory>::command();
        cmd.build();
        if let Some(verify) = cmd.find_subcommand_mut("verify") {
            verify
                .error(
                    clap::error::ErrorKind::ArgumentConflict,
                    "--force does not apply to verify, which writes nothing (it re-hashes the files a manifest lists); run it without --force",
                )
                .exit();
        }
    }
    cli
}

/// Runs the parsed command.
///
/// # Errors
/// Whatever the subcommand fails with, with context.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    let how = how::How {
        quiet: cli.quiet,
        force: cli.force,
    };
    match cli.command {
        Command::Detectability(a) => detectability::run(a, how),
        Command::Report(a) => report::run(*a, how),
        Command::Simulate(a) => simulate::run(a, how),
        Command::Import(a) => import::run(a, how),
        Command::Verify(a) => verify::run(a, how),
        Command::Programme(a) => programme::run(a, how),
        Command::Forecast(a) => forecast::run(*a, how),
        Command::Batch(a) => batch::run(a, how),
        Command::Keygen(a) => sign::keygen(a, how),
        Command::Sign(a) => sign::sign(a, how),
        Command::Occlude(a) => occlude::run(a, how),
        Command::Calibrate(a) => match a.results.clone() {
            Some(results) => calibrate::run(a, results, how),
            None => calibrate_field::run(&a, how),
        },
    }
}

/// Prints a run's warnings on stderr once its outputs are written, where a person
/// looks (unless `quiet`): the same sentences the outputs record, at the end so that
/// progress lines do not bury them. `recorded` names where they are kept, if anywhere.
pub(crate) fn print_warnings(warnings: &[String], quiet: bool, recorded: Option<&str>) {
    if quiet || warnings.is_empty() {
        return;
    }
    use std::io::Write as _;
    let mut err = std::io::stderr().lock();
    let n = warnings.len();
    let _ = writeln!(
        err,
        "{n} warning{}{}:",
        if n == 1 { "" } else { "s" },
        recorded.map_or_else(String::new, |r| format!(" (also in {r})"))
    );
    for w in warnings {
        // Input text (class and zone names) is shown, not obeyed by the terminal.
        let _ = writeln!(err, "warning: {}", clearsight::text::visible(w));
    }
}

/// Leaves `value`'s memory to the end of the process instead of freeing it now: for
/// what a command holds until it returns, when the process ends right after. Freeing a
/// large report's millions of small allocations one by one took about 2 s of its 9 s
/// (100 000 detections); the system reclaims the pages at once. Only for values whose
/// drop does nothing else (no file, thread or GDAL handle).
pub(crate) fn free_at_exit<T>(value: T) {
    std::mem::forget(value);
}
