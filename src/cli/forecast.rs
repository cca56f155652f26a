//! `clearsight forecast`: detectability as vegetation grows, per zone and day, in one
//! pass over the DSM (paper §5: when and where to fly).

mod outputs;
mod sink;
mod two_dates;

use std::path::PathBuf;

use anyhow::{bail, Context};
use clearsight::forecast::growth::{Growth, MAX_DAY};
use clearsight::forecast::plan::ForecastPlan;
use clearsight::forecast::zones::{ZoneSums, ZoneWeights};
use clearsight::geometry::items::{grid_zones, Zone};
use clearsight::io::raster::DsmReader;
use clearsight::io::targets::{check_targets, same_file};
use clearsight::io::vector::features::{read_zones, ReadOptions};
use clearsight::io::vector::spatial_ref;
use clearsight::survey::coverage::Polygon;
use clearsight::survey::site::polygons;
use clearsight::terrain::{self};
use clearsight::units::Length;

use super::detectability::{classes, TerrainArgs};
use super::how::How;
use super::sign::SignArgs;

/// Arguments of `clearsight forecast`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Today's DSM (GeoTIFF or any GDAL raster in a metric CRS).
    pub dsm: PathBuf,
    /// Output folder: forecast.tif (with forecast.qml, its QGIS style), forecast.html,
    /// summary.json, zones.geojson, manifest.json.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Growth of vegetated pixels: additive (`1cm/day`, `5mm/day`, `2cm/week`) or
    /// relative, compounded daily (`3%/day`). Not with --earlier, which measures it.
    #[arg(long, allow_hyphen_values = true, value_name = "RATE")]
    pub growth: Option<Growth>,
    /// Days from today to forecast, in increasing order (today, day 0, is always
    /// included), e.g. 7,14,30. At most 366.
    #[arg(long, value_delimiter = ',', required = true, value_parser = parse_day, allow_hyphen_values = true)]
    pub days: Vec<u32>,
    /// Zones (GeoJSON, GeoPackage, Shapefile…: polygons, named by a `name` property).
    #[arg(long, conflicts_with = "grid")]
    pub zones: Option<PathBuf>,
    /// Or square zones of this side over the DSM, named A1, A2, … B1 (default: 10 m).
    #[arg(long, value_name = "LENGTH")]
    pub grid: Option<Length>,
    /// CRS of a zones file that declares none (e.g. EPSG:32636).
    #[arg(long = "zones-crs", value_name = "CRS")]
    pub zones_crs: Option<String>,
    /// Recall model (TOML): its classes (height and curve each); its default class is
    /// the zones' reference.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Object height Ho (repeatable); default 2, 4, 6, 8 cm without --model.
    #[arg(
        long = "object-height",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub object_heights: Vec<Length>,
    /// Pixels whose vegetation height is at or below this are bare ground: they do not
    /// grow.
    #[arg(
        long = "vegetated-above",
        default_value = "1cm",
        value_name = "LENGTH",
        allow_hyphen_values = true
    )]
    pub vegetated_above: Length,
    /// A zone should be flown before its mean detectability falls below this (0–1).
    #[arg(long, default_value_t = 0.8, allow_hyphen_values = true)]
    pub threshold: f64,
    /// What-if: vegetation cut to this height today (e.g. by a brush cutter), then
    /// growing; forecast beside the uncut series.
    #[arg(long = "cut-to", value_name = "LENGTH", allow_hyphen_values = true)]
    pub cut_to: Option<Length>,
    /// An earlier DSM of the same site (same CRS and cell grid): the growth rate of each
    /// zone is measured from the two surveys.
    #[arg(long, requires_all = ["earlier_date", "date"], conflicts_with = "growth")]
    pub earlier: Option<PathBuf>,
    /// Date of the earlier survey (YYYY-MM-DD).
    #[arg(long = "earlier-date", value_name = "DATE", requires = "earlier")]
    pub earlier_date: Option<String>,
    /// Date of this DSM's survey (YYYY-MM-DD): days are also shown as dates.
    #[arg(long, value_name = "DATE")]
    pub date: Option<String>,
    /// The day whose map the page opens on (default: the last day).
    #[arg(long = "map-day", value_name = "DAY")]
    pub map_day: Option<u32>,
    /// Site name for the page.
    #[arg(long)]
    pub site: Option<String>,
    /// Method parameters (as for `detectability`).
    #[command(flatten)]
    pub terrain: TerrainArgs,
    /// DSM band to read.
    #[arg(long, default_value_t = 1)]
    pub band: usize,
    /// Signing the bundle.
    #[command(flatten)]
    pub signing: SignArgs,
}

/// Most zones a forecast takes (each holds a sum per class, scenario and day).
const MAX_ZONES: usize = 20_000;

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

/// The files a forecast writes, in its folder.
fn output_names(a: &Args) -> Vec<&'static str> {
    let mut v = vec![
        "forecast.tif",
        "forecast.qml",
        "summary.json",
        "zones.geojson",
        "forecast.html",
        "manifest.json",
    ];
    if a.signing.sign.is_some() {
        v.push("manifest.json.minisig");
    }
    v
}

/// Everything checked before the DSM is read.
struct Checked {
    /// Days between the two surveys and the later one's date, with --earlier.
    dates: Option<outputs::Dates>,
}

fn check_args(a: &Args) -> anyhow::Result<Checked> {
    if let Some(w) = a.days.windows(2).find(|w| w[1] <= w[0]) {
        bail!(
            "--days: {} comes after {}; give days in increasing order, e.g. --days 7,14,30",
            w[1],
            w[0]
        );
    }
    if a.growth.is_none() && a.earlier.is_none() {
        bail!("give --growth RATE (e.g. 1cm/day or 3%/day), or --earlier DSM with --earlier-date and --date to measure it");
    }
    if !(a.threshold > 0.0 && a.threshold < 1.0) {
        bail!(
            "--threshold {}: give a detectability between 0 and 1, e.g. 0.8",
            a.threshold
        );
    }
    let v0 = a.vegetated_above.metres();
    if !(v0.is_finite() && (0.0..=0.5).contains(&v0)) {
        bail!("--vegetated-above {v0} m: give a height of 0 to 50 cm, e.g. 1cm");
    }
    if let Some(c) = a.cut_to {
        if !(c.metres().is_finite() && c.metres() >= 0.0 && c.metres() <= 2.0) {
            bail!("--cut-to {}: give a height of 0 to 2 m, e.g. 5cm", c);
        }
    }
    if let Some(m) = a.map_day {
        if m != 0 && !a.days.contains(&m) {
            bail!("--map-day {m}: not one of --days (or 0, today)");
        }
    }
    let date = a
        .date
        .as_deref()
        .map(|d| outputs::parse_date("--date", d))
        .transpose()?;
    let dates = match (&a.earlier_date, date) {
        (Some(e), Some(d)) => {
            let e = outputs::parse_date("--earlier-date", e)?;
            let between = (d - e) as f64;
            if between <= 0.0 {
                bail!(
                    "--earlier-date {} is not before --date {}: the earlier survey must come first",
                    a.earlier_date.as_deref().unwrap_or_default(),
                    a.date.as_deref().unwrap_or_default()
                );
            }
            Some(outputs::Dates {
                today: Some(d),
                between: Some(between),
            })
        }
        (_, d) => Some(outputs::Dates {
            today: d,
            between: None,
        }),
    };
    Ok(Checked { dates })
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
    let checked = check_args(a)?;
    a.signing.key()?;
    let model = classes(a.model.as_deref(), &a.object_heights)?;
    let reference = model
        .classes
        .iter()
        .position(|c| c.name == model.default_class)
        .unwrap_or(0);
    let targets: Vec<PathBuf> = output_names(a).iter().map(|n| a.output.join(n)).collect();
    let mut inputs = vec![("the DSM", a.dsm.as_path())];
    inputs.extend(a.earlier.as_deref().map(|p| ("--earlier", p)));
    inputs.extend(a.zones.as_deref().map(|p| ("--zones", p)));
    inputs.extend(a.model.as_deref().map(|p| ("--model", p)));
    inputs.extend(a.signing.sign.as_deref().map(|p| ("--sign", p)));
    let target_refs: Vec<&std::path::Path> = targets.iter().map(PathBuf::as_path).collect();
    check_targets(&inputs, &target_refs, how.force)?;
    if let Some(e) = a.earlier.as_deref().filter(|e| same_file(e, &a.dsm)) {
        bail!(
            "--earlier {} is the same file as the DSM: give the survey of an earlier date",
            e.display()
        );
    }

    let mut warnings = Vec::new();
    if model.field_calibration.is_some() {
        warnings.push(format!(
            "{} carries a field calibration; the forecast's figures are the map's own, not calibrated: the report's calibrated detectability of today may be lower",
            a.model.as_deref().map_or("the model".into(), |m| m.display().to_string())
        ));
    }
    let reader = DsmReader::open_as(&a.dsm, a.band, a.terrain.z_unit)?;
    let unit = reader.vertical_unit().to_string();
    let grid = reader.grid().clone();
    warnings.extend(super::detectability::check_gsd(
        &a.dsm,
        &model.classes,
        grid.pixel_size_m(),
        a.terrain.allow_coarse_gsd,
    )?);
    let params = a.terrain.params(model.classes.clone());
    let tplan = params
        .plan(grid.pixel_size_m())
        .with_context(|| format!("parameters for {}", a.dsm.display()))?;
    let cells = grid.coarsen(tplan.rule.block_px);
    let srs = spatial_ref(&grid.crs_wkt, &format!("{}: CRS", a.dsm.display()))?;
    let zones = read_zone_list(a, &srs, &grid, &mut warnings)?;
    // The whole raster is the last zone: the site's own series.
    let (x0, y0, x1, y1) = cells.bounds();
    let mut parts: Vec<Vec<Polygon>> = zones.iter().map(polygons).collect();
    parts.push(vec![Polygon::rect(x0, y0, x1, y1)]);
    let weights = ZoneWeights::new(&cells, &parts).map_err(|(z, e)| {
        let name = zones.get(z).map_or("the site", |z| z.name.as_str());
        anyhow::anyhow!("zone '{name}': {e}")
    })?;

    let growth_src = match &a.earlier {
        Some(earlier) => two_dates::measure(
            &two_dates::Surveys {
                earlier,
                later: &a.dsm,
                band: a.band,
                params: &params,
                between_days: checked
                    .dates
                    .as_ref()
                    .and_then(|d| d.between)
                    .unwrap_or(1.0),
                vegetated_above_m: a.vegetated_above.metres(),
                reference: &model.classes[reference],
                z_unit: a.terrain.z_unit,
            },
            &parts,
            &zones,
            how.quiet,
            &mut warnings,
        )?,
        None => two_dates::GrowthSource::given(a.growth.expect("checked")),
    };
    let plan = ForecastPlan::new(
        model.classes.clone(),
        reference,
        &a.days,
        growth_src.groups.clone(),
        a.vegetated_above.metres(),
        a.cut_to.map(Length::metres),
    );
    // Made now, removed again if the run fails.
    let folders = clearsight::io::atomic::NewFolders::create(&a.output)
        .with_context(|| format!("cannot create folder {}", a.output.display()))?;
    let map_days = outputs::map_days(&plan.days, a.map_day);
    let keep: Vec<usize> = map_days
        .iter()
        .filter_map(|&d| plan.entry(0, reference, d))
        .collect();
    let mut sink = sink::ForecastSink::create(
        &a.output.join("forecast.tif"),
        &plan,
        &tplan.rule,
        &cells,
        &weights,
        &growth_src.zone_group,
        sink::Metadata {
            dsm: &a.dsm,
            growth: &growth_src.label,
            params: &params,
            source_px: (grid.width, grid.height),
            keep: &keep,
        },
    )?;
    let tile = a
        .terrain
        .tile_cells
        .unwrap_or_else(|| tplan.default_tile_cells());
    let n_tiles = tplan.tile_count(grid.width, grid.height, tile);
    let pb = crate::clearsight_cli::progress::bar(n_tiles as u64, "DSM tiles", how.quiet);
    let mut source = reader;
    let stats = terrain::run(&mut source, &mut sink, &tplan, tile, &mut |done, _| {
        pb.set_position(done as u64)
    })?;
    pb.finish_and_clear();
    if stats.valid_cells == 0 {
        bail!(
            "{}: no cell has {:.0} % valid pixels; fill the DSM's gaps first (gdal_fillnodata.py) or lower --min-valid",
            a.dsm.display(),
            a.terrain.min_valid * 100.0
        );
    }
    super::detectability::check_heights(&a.dsm, &unit, a.terrain.z_unit, &stats, &grid)?;
    let (tif, sums, maps): (_, ZoneSums, _) = sink.finish()?;
    outputs::write(outputs::Forecast {
        args: a,
        how,
        plan: &plan,
        cells: &cells,
        zones: &zones,
        weights: &weights,
        sums: &sums,
        growth: &growth_src,
        dates: checked.dates.as_ref(),
        tif,
        maps: map_days.into_iter().zip(maps).collect(),
        warnings,
        detector: &model.detector,
        reference_name: &model.classes[reference].name,
    })?;
    folders.keep();
    Ok(())
}

/// The zones: read from --zones (into the DSM's CRS) or a --grid over it.
fn read_zone_list(
    a: &Args,
    srs: &gdal::spatial_ref::SpatialRef,
    grid: &clearsight::geometry::grid::Grid,
    warnings: &mut Vec<String>,
) -> anyhow::Result<Vec<Zone>> {
    match &a.zones {
        Some(z) => {
            let (zones, notes) = read_zones(
                z,
                ReadOptions::new(srs, "--zones-crs", a.zones_crs.as_deref(), None),
            )?;
            warnings.extend(notes.warnings);
            if zones.is_empty() {
                bail!(
                    "{}: no usable zone polygon; give Polygon features, or use --grid 10m",
                    z.display()
                );
            }
            if zones.len() > MAX_ZONES {
                bail!(
                    "{}: {} zones; a forecast takes at most {MAX_ZONES}: merge them or forecast parts of the site",
                    z.display(),
                    zones.len()
                );
            }
            Ok(zones)
        }
        None => {
            let side = a.grid.map_or(10.0, Length::metres);
            let cell = a.terrain.cell.metres().max(grid.pixel_size_m());
            if !(side.is_finite() && side >= cell) {
                bail!("--grid {side} m: give a zone side of at least one cell ({cell} m), e.g. --grid 10m");
            }
            let (x0, y0, x1, y1) = grid.bounds();
            let n = ((x1 - x0) * grid.metres_per_unit / side).ceil()
                * ((y1 - y0) * grid.metres_per_unit / side).ceil();
            if n > MAX_ZONES as f64 {
                bail!("--grid {side} m makes {n:.0} zones over this DSM; at most {MAX_ZONES}: give a larger side");
            }
            Ok(grid_zones(grid.bounds(), side / grid.metres_per_unit))
        }
    }
}
