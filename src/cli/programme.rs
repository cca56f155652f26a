//! `clearsight programme`: many report folders → one programme view. Each folder's
//! manifest is verified before its figures are read; the zones of every site are ranked
//! together by the items they probably still hold per hectare; field recall is pooled
//! over every site with truth. Writes index.html, zones.geojson, zones.gpkg and
//! summary.json, with a manifest naming every site's manifest. The work is
//! [`clearsight::programme::run`]'s; this file fills its request, commits the bundle
//! and prints.

use std::path::PathBuf;

use clearsight::programme::outputs::ProgrammeOutputs;
use clearsight::programme::run::ProgrammeRequest;

use super::bundle::Bundle;
use super::how::How;
use super::progress::Shown;
use super::sign::SignArgs;

/// Arguments of `clearsight programme`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Report folders (`clearsight report -o DIR`), or folders holding them (a
    /// `clearsight batch` output).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Leave out folders that fail verification or cannot be read (each is named on the
    /// page and in summary.json) instead of refusing the programme.
    #[arg(help_heading = "Inputs", long = "exclude-failing")]
    pub exclude_failing: bool,
    /// Pool sites whose reports used different recall models (their figures then do not
    /// compare like for like; the page says so).
    #[arg(help_heading = "Method", long = "allow-mixed-models")]
    pub allow_mixed_models: bool,
    /// Reference items per rolling window in the pooled field recall.
    #[arg(
        help_heading = "Method",
        long,
        default_value = "30",
        value_name = "ITEMS"
    )]
    pub window: usize,
    /// Output folder.
    #[arg(help_heading = "Outputs", short, long)]
    pub output: PathBuf,
    /// The programme's name, for the page.
    #[arg(help_heading = "Outputs", long, default_value = "Programme")]
    pub title: String,
    /// Zones listed on the page (every zone is in zones.geojson and zones.gpkg).
    #[arg(
        help_heading = "Outputs",
        long = "zones-listed",
        default_value = "500",
        value_name = "ZONES"
    )]
    pub zones_listed: usize,
    /// Signing the bundle.
    #[command(flatten, next_help_heading = "Evidence")]
    pub signing: SignArgs,
}

impl Args {
    /// The request these arguments make.
    fn request(&self, force: bool) -> ProgrammeRequest {
        ProgrammeRequest {
            dirs: self.dirs.clone(),
            output: self.output.clone(),
            title: self.title.clone(),
            allow_mixed_models: self.allow_mixed_models,
            exclude_failing: self.exclude_failing,
            window: self.window,
            zones_listed: self.zones_listed,
            sign_key: self.signing.sign.clone(),
            force,
        }
    }
}

/// Runs `clearsight programme`.
///
/// # Errors
/// Folders that are not reports or fail verification (unless excluded), mixed models
/// (unless allowed), bad output targets; nothing is written then.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let request = a.request(how.force);
    request.check()?;
    a.signing.key()?;
    let made = clearsight::programme::run::run(&request, &mut Shown::new(how.quiet))?;
    let (sites, zones) = (made.sites, made.zones);
    let density_note = made.density_note.clone();
    let warnings = commit(&a, made)?;
    if !how.quiet {
        eprintln!(
            "wrote {}: {} ({}, {})",
            a.output.display(),
            request.output_names().join(", "),
            clearsight::text::count(sites, "site"),
            clearsight::text::count(zones, "zone")
        );
        if let Some(note) = density_note {
            eprintln!("{note}");
        }
        eprintln!("open {}", a.output.join("index.html").display());
    }
    super::print_warnings(&warnings, how.quiet, Some("summary.json and index.html"));
    Ok(())
}

/// Records the programme's inputs and outputs in manifest.json and commits them all
/// (signed with `--sign`); returns the warnings.
fn commit(a: &Args, made: ProgrammeOutputs) -> anyhow::Result<Vec<String>> {
    Bundle::commit_staged(
        a.output.join("manifest.json"),
        &made.parameters,
        &made.inputs,
        made.files,
        &a.signing,
    )?;
    made.folders.keep();
    Ok(made.warnings)
}
