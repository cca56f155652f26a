//! `clearsight batch`: a programme's sites from one CSV, each site's report run into
//! `OUT/<site>/` as its own `clearsight report` process. The work is
//! [`clearsight::programme::batch`]'s (its documentation describes the batch's records);
//! this file asks for it and prints each site's line as it ends.

use std::path::PathBuf;

use anyhow::Context;
use clearsight::programme::batch::{warning_count, BatchRequest, Outcome, Shard, SiteEnd};

use super::how::How;

/// Arguments of `clearsight batch`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The site list: CSV with columns name, dsm (or detectability), detections, and
    /// optionally zones, truth, orthomosaic, model; paths relative to the CSV's folder.
    #[arg(value_name = "SITES.csv")]
    pub sites: PathBuf,
    /// Recall model (TOML) for every site whose row gives none (a row's own wins).
    /// `-- --model FILE` does the same, its path relative to the CSV's folder.
    #[arg(help_heading = "Inputs", long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Zones for every site whose row gives none (e.g. one grid of zones shared by
    /// sites of one field); `-- --zones FILE` likewise.
    #[arg(help_heading = "Inputs", long, value_name = "FILE")]
    pub zones: Option<PathBuf>,
    /// Validated reference items for every site whose row gives none; `-- --truth
    /// FILE` likewise.
    #[arg(help_heading = "Inputs", long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Output folder: one report folder per site, `OUT/<name>/`.
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
    /// Sites run at once (each report also uses every core for its own work).
    #[arg(
        help_heading = "General",
        long,
        short = 'j',
        default_value = "1",
        value_name = "SITES"
    )]
    pub jobs: usize,
    /// Run only shard I of N (1-based): the sites in rows I, I+N, I+2N, … e.g.
    /// `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`.
    #[arg(help_heading = "General", long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Options passed to every site's `clearsight report`, after `--` (e.g. `-- --grid 10m
    /// --sign team.key`); their paths are relative to the CSV's folder, as the CSV's are.
    #[arg(last = true, value_name = "REPORT OPTIONS")]
    pub report_args: Vec<String>,
}

/// Sites that failed: the exit status is their number (capped at 125).
#[derive(Debug, thiserror::Error)]
#[error("{failed} of {total} sites failed (listed above; their logs are in {logs})")]
pub struct SitesFailed {
    /// Sites that failed.
    pub failed: usize,
    /// Sites this run was given.
    pub total: usize,
    /// Where the logs are.
    pub logs: String,
}

/// Runs `clearsight batch`.
///
/// # Errors
/// A bad site list, options, output folder or shard plan (nothing runs then), or
/// [`SitesFailed`] after every site was tried.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let request = BatchRequest {
        program: std::env::current_exe().context("cannot find the clearsight executable")?,
        sites: a.sites,
        output: a.output,
        jobs: a.jobs,
        shard: a.shard,
        model: a.model,
        zones: a.zones,
        truth: a.truth,
        report_args: a.report_args,
        force: how.force,
    };
    let done = clearsight::programme::batch::run(&request, &report_line)?;
    if !how.quiet {
        eprintln!(
            "{} sites{}: {} run, {} skipped (outputs verify), {} failed",
            done.total,
            if done.shard.count > 1 {
                format!(" of shard {}/{}", done.shard.index, done.shard.count)
            } else {
                String::new()
            },
            done.done,
            done.skipped,
            done.failed
        );
    }
    if done.failed > 0 {
        return Err(SitesFailed {
            failed: done.failed,
            total: done.total,
            logs: done.logs.display().to_string(),
        }
        .into());
    }
    Ok(())
}

/// A site's line on stdout as it ends.
fn report_line(e: SiteEnd) {
    let (row, k, n, dir) = (e.row, e.finished, e.total, e.dir);
    match e.outcome {
        Outcome::Done(s) => outln!(
            "done     [{k}/{n}] {} in {s:.1} s: {}{}",
            row.name,
            dir.display(),
            warning_count(dir)
        ),
        Outcome::Skipped => outln!(
            "skipped  [{k}/{n}] {}: its outputs and inputs verify{}",
            row.name,
            warning_count(dir)
        ),
        Outcome::Failed(why) => outln!("FAILED   [{k}/{n}] {}: {why}", row.name),
    }
}
