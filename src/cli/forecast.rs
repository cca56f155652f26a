//! `clearsight forecast`: detectability as vegetation grows, per zone and day, in one
//! pass over the DSM (paper §5: when and where to fly). The work is
//! [`clearsight::forecast::run`]'s; this file asks for it, records the outputs in the
//! manifest and commits them.

use std::path::PathBuf;

use clearsight::forecast::growth::{Growth, MAX_DAY};
use clearsight::forecast::outputs::ForecastOutputs;
use clearsight::forecast::run::ForecastRequest;
use clearsight::units::Length;

use super::bundle::Bundle;
use super::detectability::TerrainArgs;
use super::how::How;
use super::progress::Shown;
use super::sign::SignArgs;

/// Arguments of `clearsight forecast`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Today's DSM (GeoTIFF or any GDAL raster in a metric CRS).
    pub dsm: PathBuf,
    /// Zones (GeoJSON, GeoPackage, Shapefile…: polygons, named by a `name` property).
    #[arg(help_heading = "Inputs", long, conflicts_with = "grid")]
    pub zones: Option<PathBuf>,
    /// Or square zones of this side over the DSM, named A1, A2, … B1 (default: 10 m).
    #[arg(help_heading = "Inputs", long, value_name = "LENGTH")]
    pub grid: Option<Length>,
    /// CRS of a zones file that declares none (e.g. EPSG:32636).
    #[arg(help_heading = "Inputs", long = "zones-crs", value_name = "CRS")]
    pub zones_crs: Option<String>,
    /// Recall model (TOML): its classes (height and curve each); its default class is
    /// the zones' reference.
    #[arg(help_heading = "Inputs", long)]
    pub model: Option<PathBuf>,
    /// An earlier DSM of the same site (same CRS and cell grid): the growth rate of each
    /// zone is measured from the two surveys.
    #[arg(help_heading = "Inputs", long, requires_all = ["earlier_date", "date"], conflicts_with = "growth")]
    pub earlier: Option<PathBuf>,
    /// Date of the earlier survey (YYYY-MM-DD).
    #[arg(
        help_heading = "Inputs",
        long = "earlier-date",
        value_name = "DATE",
        requires = "earlier"
    )]
    pub earlier_date: Option<String>,
    /// Date of this DSM's survey (YYYY-MM-DD): days are also shown as dates.
    #[arg(help_heading = "Inputs", long, value_name = "DATE")]
    pub date: Option<String>,
    /// Site name for the page.
    #[arg(help_heading = "Inputs", long)]
    pub site: Option<String>,
    /// DSM band to read.
    #[arg(help_heading = "Inputs", long, default_value_t = 1)]
    pub band: usize,
    /// Growth of vegetated pixels: additive (`1cm/day`, `5mm/day`, `2cm/week`) or
    /// relative, compounded daily (`3%/day`). Not with --earlier, which measures it.
    #[arg(
        help_heading = "Method",
        long,
        allow_hyphen_values = true,
        value_name = "RATE"
    )]
    pub growth: Option<Growth>,
    /// Days from today to forecast, in increasing order (today, day 0, is always
    /// included), e.g. 7,14,30. At most 366.
    #[arg(help_heading = "Method", long, value_delimiter = ',', required = true, value_parser = parse_day, allow_hyphen_values = true)]
    pub days: Vec<u32>,
    /// Object height Ho (repeatable); default 2, 4, 6, 8 cm without --model.
    #[arg(
        help_heading = "Method",
        long = "object-height",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub object_heights: Vec<Length>,
    /// Pixels whose vegetation height is at or below this are bare ground: they do not
    /// grow.
    #[arg(
        help_heading = "Method",
        long = "vegetated-above",
        default_value = "1cm",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub vegetated_above: Length,
    /// A zone should be flown before its mean detectability falls below this (0–1).
    #[arg(
        help_heading = "Method",
        long,
        default_value_t = 0.8,
        allow_hyphen_values = true
    )]
    pub threshold: f64,
    /// What-if: vegetation cut to this height today (e.g. by a brush cutter), then
    /// growing; forecast beside the uncut series.
    #[arg(
        help_heading = "Method",
        long = "cut-to",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub cut_to: Option<Length>,
    /// Method parameters (as for `detectability`).
    #[command(flatten, next_help_heading = "Method")]
    pub terrain: TerrainArgs,
    /// Output folder: forecast.tif (with forecast.qml, its QGIS style), forecast.html,
    /// summary.json, zones.geojson, manifest.json.
    #[arg(help_heading = "Outputs", short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// The day whose map the page opens on (default: today, day 0).
    #[arg(help_heading = "Outputs", long = "map-day", value_name = "DAY")]
    pub map_day: Option<u32>,
    /// Signing the bundle.
    #[command(flatten, next_help_heading = "Evidence")]
    pub signing: SignArgs,
}

/// A day of `--days`: a whole number of days from today.
fn parse_day(s: &str) -> Result<u32, String> {
    let t = s.trim();
    let d: i64 = t
        .parse()
        .map_err(|_| format!("'{t}' is not a whole number of days, e.g. --days 7,14,30"))?;
    if d < 0 {
        return Err(format!("'{t}': days count forward from today (0)"));
    }
    if d > MAX_DAY as i64 {
        return Err(format!("'{t}': at most {MAX_DAY} days (one season ahead)"));
    }
    Ok(d as u32)
}

impl Args {
    /// The request these arguments make.
    fn request(&self, force: bool) -> ForecastRequest {
        ForecastRequest {
            dsm: self.dsm.clone(),
            band: self.band,
            output: self.output.clone(),
            growth: self.growth,
            days: self.days.clone(),
            zones: self.zones.clone(),
            grid: self.grid,
            zones_crs: self.zones_crs.clone(),
            model: self.model.clone(),
            object_heights: self.object_heights.clone(),
            vegetated_above: self.vegetated_above,
            threshold: self.threshold,
            cut_to: self.cut_to,
            earlier: self.earlier.clone(),
            earlier_date: self.earlier_date.clone(),
            date: self.date.clone(),
            map_day: self.map_day,
            site: self.site.clone(),
            method: self.terrain.method(),
            sign_key: self.signing.sign.clone(),
            force,
        }
    }
}

/// Runs `clearsight forecast`.
///
/// # Errors
/// Bad input or parameters, I/O failures, outputs that exist (without `--force`).
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    let existed = a.output.exists();
    let result = forecast(&a, how);
    if result.is_err() && !existed {
        // Only an empty folder is removed: one this run made and wrote nothing into.
        let _ = std::fs::remove_dir(&a.output);
    }
    result
}

fn forecast(a: &Args, how: How) -> anyhow::Result<()> {
    let request = a.request(how.force);
    request.check()?;
    a.signing.key()?;
    let made = clearsight::forecast::run::run(&request, &mut Shown::new(how.quiet))?;
    let fly_before = made.fly_before.clone();
    let warnings = commit(a, made)?;
    // The answer the command is for, on stdout: each zone's last day to fly, most
    // urgent first, the site last.
    let width = fly_before
        .iter()
        .map(|(z, _)| z.chars().count())
        .max()
        .unwrap_or(0);
    for (zone, answer) in &fly_before {
        outln!("fly before  {zone:<width$}  {answer}");
    }
    if !how.quiet {
        eprintln!(
            "wrote {} (forecast.html, forecast.tif, forecast.qml, summary.json, zones.geojson, manifest.json)",
            a.output.display()
        );
    }
    super::print_warnings(&warnings, how.quiet, Some("summary.json and forecast.html"));
    Ok(())
}

/// Records the forecast's inputs and outputs in manifest.json and commits them all
/// (signed with `--sign`); returns the warnings.
fn commit(a: &Args, made: ForecastOutputs) -> anyhow::Result<Vec<String>> {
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
