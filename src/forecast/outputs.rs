//! The forecast's outputs: per-zone series and flying days, summary.json,
//! zones.geojson (WGS84) and forecast.html, staged beside forecast.tif for the caller
//! to record in the manifest and commit. One serde struct per level (the site, a zone,
//! a zone's GIS feature) gives every writer its fields.

use std::path::PathBuf;

use askama::Template;
use serde::Serialize;

use super::page::page;
use super::request::ForecastRequest;
use super::results::Ranked;
pub use super::results::{
    date_label, fly_text, parse_date, Dates, Forecast, ScenarioResult, SeriesPoint, ZoneForecast,
};
use super::two_dates::Measured;
use crate::error::{refuse, Context, Result};
use crate::forecast::growth::Growth;
use crate::forecast::plan::ForecastPlan;
use crate::forecast::zones::first_day_below;
use crate::geometry::items::Zone;
use crate::io::atomic::{stage, NewFolders, PendingFile};
use crate::io::evidence::provenance::{command_line, timestamp};
use crate::io::styles::stage_sidecar;
use crate::io::vector::{feature_of, spatial_ref, stage_feature_collection, wgs84, Reprojector};
use crate::report::geojson::zone_geometry;
use crate::style::raster::{band_style, BandRamp};
use crate::terrain::DetectabilityParams;
use crate::text::some_of;

/// One scenario's series and flying day.
fn scenario(f: &Forecast, scenario: usize, means: &[Option<f64>]) -> ScenarioResult {
    let p = f.plan;
    let today = f.dates.and_then(|d| d.today);
    let date = |day: u32| today.map(|t| date_label(t + day as i64));
    let horizon = *p.days.last().unwrap_or(&0);
    let daily: Vec<Option<f64>> = (0..=horizon)
        .map(|d| p.entry(scenario, p.reference, d).and_then(|e| means[e]))
        .collect();
    let series = p
        .days
        .iter()
        .map(|&day| SeriesPoint {
            day,
            date: date(day),
            mean_detectability: daily[day as usize],
            by_class: p
                .classes
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    (
                        c.name.clone(),
                        p.entry(scenario, k, day).and_then(|e| means[e]),
                    )
                })
                .collect(),
        })
        .collect();
    let fly = first_day_below(&daily, f.request.threshold);
    ScenarioResult {
        series,
        fly_before_day: fly,
        fly_before_date: fly.and_then(date),
        daily_mean_detectability: daily,
    }
}

/// One zone's forecast (`z` = the zones' count: the site).
fn zone_forecast(f: &Forecast, z: usize, id: &str, name: &str) -> ZoneForecast {
    let area = f.weights.areas_m2[z];
    let m = f.sums.means(z, area);
    let group = f.growth.zone_group.get(z).copied().unwrap_or(0);
    let measured = f.growth.measured.as_ref().map(|m| match f.zones.get(z) {
        Some(_) => m.zones[z],
        None => m.site,
    });
    ZoneForecast {
        id: id.to_string(),
        name: name.to_string(),
        area_m2: area,
        imaged_fraction: m.imaged_fraction,
        growth: f.growth.groups[group],
        measured_growth: measured,
        grown: scenario(f, 0, &m.means),
        cut: f.plan.cut_to_m.map(|_| scenario(f, 1, &m.means)),
    }
}

/// What a forecast staged, for the caller to record in its manifest and commit.
pub struct ForecastOutputs {
    /// The parameters the manifest records.
    pub parameters: ForecastParameters,
    /// The inputs to record: role and file (the DSM first).
    pub inputs: Vec<(&'static str, PathBuf)>,
    /// The staged outputs with their roles, in the manifest's order.
    pub files: Vec<(&'static str, PendingFile)>,
    /// The warnings, as summary.json and forecast.html record them.
    pub warnings: Vec<String>,
    /// Each zone's "fly before" answer, most urgent first, the site last.
    pub fly_before: Vec<(String, String)>,
    /// The output folder, if this run made it: keep it once the files are committed.
    pub folders: NewFolders,
}

/// The parameters of a forecast's manifest.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastParameters {
    /// The forecast's own settings.
    pub forecast: ForecastSettings,
    /// The detectability method's.
    pub detectability: DetectabilityParams,
}

/// The forecast's settings, as the manifest records them.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastSettings {
    /// The growth, as shown.
    pub growth: String,
    /// Days forecast.
    pub days: Vec<u32>,
    /// The flying threshold.
    pub threshold: f64,
    /// Bare-ground height, metres.
    pub vegetated_above_m: f64,
    /// The what-if cut, metres.
    pub cut_to_m: Option<f64>,
}

/// A class's name and height, as summary.json lists them.
#[derive(Debug, Clone, Serialize)]
pub struct ClassHeight {
    /// Class name.
    pub name: String,
    /// Object height, metres.
    pub height_m: f64,
}

/// summary.json of a forecast.
#[derive(Debug, Clone, Serialize)]
pub struct ForecastSummary<'a> {
    /// "clearsight".
    pub tool: &'static str,
    /// Its version.
    pub version: &'static str,
    /// When it was made.
    pub generated: &'a str,
    /// The command line.
    pub command: String,
    /// The site's name.
    pub site: &'a str,
    /// The DSM's file name.
    pub dsm: Option<String>,
    /// The survey's date.
    pub date: Option<String>,
    /// The site's growth.
    pub growth: Growth,
    /// The growth, as shown.
    pub growth_label: &'a str,
    /// What two surveys measured.
    pub measured_growth: Option<&'a Measured>,
    /// Bare-ground height, metres.
    pub vegetated_above_m: f64,
    /// The what-if cut, metres.
    pub cut_to_m: Option<f64>,
    /// The flying threshold.
    pub threshold: f64,
    /// Days forecast.
    pub days: &'a [u32],
    /// The last of them.
    pub horizon_days: u32,
    /// The detector's description.
    pub detector: &'a str,
    /// The zones' reference class.
    pub reference_class: &'a str,
    /// Every class.
    pub classes: Vec<ClassHeight>,
    /// What the zone means are over.
    pub mean_detectability_over: &'static str,
    /// The site as a whole.
    pub site_forecast: &'a ZoneForecast,
    /// The zones, most urgent first.
    pub zones: &'a [ZoneForecast],
    /// The zones off the DSM's valid cells.
    pub zones_outside: Vec<&'a str>,
    /// The warnings.
    pub warnings: &'a [String],
}

/// A zone's feature properties in zones.geojson.
#[derive(Debug, Clone, Serialize)]
pub struct ZoneProperties<'a> {
    /// Zone name.
    pub name: &'a str,
    /// Zone id.
    pub id: &'a str,
    /// 1 = fly first.
    pub urgency_rank: usize,
    /// The first day below the threshold.
    pub fly_before_day: Option<u32>,
    /// Its date.
    pub fly_before_date: Option<&'a str>,
    /// Share imaged.
    pub imaged_fraction: Option<f64>,
    /// Additive growth, cm/day.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub growth_cm_per_day: Option<f64>,
    /// `detectability_d{day}` for each day asked for.
    #[serde(flatten)]
    pub by_day: serde_json::Map<String, serde_json::Value>,
    /// After the cut: the first day below the threshold (with `--cut-to`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cut_fly_before_day: Option<Option<u32>>,
}

/// Stages every output beside forecast.tif.
///
/// # Errors
/// When no zone has imaged ground, or a file cannot be written.
pub fn write(f: Forecast) -> Result<ForecastOutputs> {
    let r = f.request;
    let ranked = rank(&f)?;
    let generated = timestamp();
    let summary = summary(&f, &ranked, &generated);
    let features = features(&f, &ranked.zones)?;
    let page = page(&f, &ranked, &generated)?;
    let html = crate::text::visible(&page.render().context("rendering forecast.html")?);
    let out = |name: &str| r.output.join(name);
    let summary = (serde_json::to_string_pretty(&summary)? + "\n").into_bytes();
    let horizon = *f.plan.days.last().unwrap_or(&0);
    let fly_before = ranked
        .zones
        .iter()
        .chain([&ranked.site])
        .map(|z| (z.name.clone(), fly_text(&z.grown, horizon)))
        .collect();
    let style = stage_sidecar(&out("forecast.tif"), &today_style(f.plan))?;
    let files = vec![
        ("forecast", f.tif),
        ("style (QGIS) of forecast.tif", style),
        ("summary", stage(&out("summary.json"), &summary)?),
        (
            "zones",
            stage_feature_collection(&out("zones.geojson"), &features, None)?,
        ),
        ("page", stage(&out("forecast.html"), html.as_bytes())?),
    ];
    Ok(ForecastOutputs {
        parameters: ForecastParameters {
            forecast: ForecastSettings {
                growth: f.growth.label.clone(),
                days: f.plan.days.clone(),
                threshold: r.threshold,
                vegetated_above_m: f.plan.vegetated_above_m,
                cut_to_m: f.plan.cut_to_m,
            },
            detectability: r.method.params(f.plan.classes.clone()),
        },
        inputs: recorded_inputs(r),
        files,
        warnings: ranked.warnings,
        fly_before,
        folders: f.folders,
    })
}

/// The inputs the manifest records, with their roles.
fn recorded_inputs(r: &ForecastRequest) -> Vec<(&'static str, PathBuf)> {
    let mut v = vec![("dsm", r.dsm.clone())];
    for (role, p) in [
        ("earlier", &r.earlier),
        ("zones", &r.zones),
        ("model", &r.model),
    ] {
        v.extend(p.clone().map(|p| (role, p)));
    }
    v
}

/// Every zone's forecast, those with imaged ground ranked most urgent first: the
/// soonest flying day, then the lowest detectability at the horizon, then the name.
///
/// # Errors
/// When no zone overlaps the DSM's valid cells, saying where they lie.
fn rank(f: &Forecast) -> Result<Ranked> {
    let mut warnings = f.warnings.clone();
    let n = f.zones.len();
    let all = f
        .zones
        .iter()
        .enumerate()
        .map(|(z, zone)| zone_forecast(f, z, &zone.id, &zone.name));
    let site_name = f.request.site.clone().unwrap_or_else(|| "This site".into());
    let site = zone_forecast(f, n, "site", &site_name);
    let (outside, mut zones): (Vec<_>, Vec<_>) =
        all.partition(|z| z.imaged_fraction.is_none_or(|v| v <= 0.0));
    if !outside.is_empty() {
        let names: Vec<String> = outside.iter().map(|z| z.name.clone()).collect();
        warnings.push(format!(
            "{} of the zones do not overlap the DSM's valid cells and have no forecast: {}",
            outside.len(),
            some_of(&names, 3, ", ")
        ));
    }
    if zones.is_empty() {
        refuse_off_dsm(f)?;
    }
    let partly: Vec<String> = zones
        .iter()
        .filter(|z| z.imaged_fraction.is_some_and(|v| v < 0.5))
        .map(|z| z.name.clone())
        .collect();
    if !partly.is_empty() {
        warnings.push(format!(
            "{} zones are less than half imaged; their figures are for the imaged part only: {}",
            partly.len(),
            some_of(&partly, 3, ", ")
        ));
    }
    let last = |z: &ZoneForecast| {
        z.grown
            .daily_mean_detectability
            .last()
            .copied()
            .flatten()
            .unwrap_or(0.0)
    };
    zones.sort_by(|x, y| {
        let key = |z: &ZoneForecast| z.grown.fly_before_day.unwrap_or(u32::MAX);
        key(x)
            .cmp(&key(y))
            .then(last(x).total_cmp(&last(y)))
            .then(x.name.cmp(&y.name))
    });
    Ok(Ranked {
        zones,
        site,
        outside,
        warnings,
    })
}

/// The refusal when no zone overlaps the DSM's valid cells, saying where they lie.
fn refuse_off_dsm(f: &Forecast) -> Result<()> {
    use crate::geometry::placement::{bounds_of, describe, offset};
    let points = f.zones.iter().flat_map(|z| {
        z.polygons
            .iter()
            .flat_map(|p| p.iter().flat_map(|r| r.iter().copied()))
    });
    let place = bounds_of(points)
        .and_then(|b| offset(f.cells.bounds(), b, f.cells.metres_per_unit))
        .map_or_else(
            || "they lie within its extent, but only on nodata cells".to_string(),
            |o| describe("the zones", &o),
        );
    refuse!("none of the zones overlaps the DSM's valid cells: {place}; check the zones' CRS (--zones-crs), whether latitude and longitude are swapped, and that they belong to this site");
}

/// summary.json's content.
fn summary<'a>(f: &'a Forecast, ranked: &'a Ranked, generated: &'a str) -> ForecastSummary<'a> {
    let r = f.request;
    ForecastSummary {
        tool: "clearsight",
        version: env!("CARGO_PKG_VERSION"),
        generated,
        command: command_line(),
        site: &ranked.site.name,
        dsm: r.dsm.file_name().map(|n| n.to_string_lossy().into_owned()),
        date: f.dates.and_then(|d| d.today).map(date_label),
        growth: f.growth.groups[0],
        growth_label: &f.growth.label,
        measured_growth: f.growth.measured.as_ref(),
        vegetated_above_m: f.plan.vegetated_above_m,
        cut_to_m: f.plan.cut_to_m,
        threshold: r.threshold,
        days: &f.plan.days,
        horizon_days: *f.plan.days.last().unwrap_or(&0),
        detector: f.detector,
        reference_class: f.reference_name,
        classes: f
            .plan
            .classes
            .iter()
            .map(|c| ClassHeight {
                name: c.name.clone(),
                height_m: c.height_m,
            })
            .collect(),
        mean_detectability_over: "each zone's imaged ground (cells with a value); imaged_fraction gives its share of the zone",
        site_forecast: &ranked.site,
        zones: &ranked.zones,
        zones_outside: ranked.outside.iter().map(|z| z.name.as_str()).collect(),
        warnings: &ranked.warnings,
    }
}

/// zones.geojson's features, in WGS84, most urgent first.
fn features(f: &Forecast, zones: &[ZoneForecast]) -> Result<Vec<serde_json::Value>> {
    let srs = spatial_ref(&f.cells.crs_wkt, "DSM CRS")?;
    let to_wgs84 = Reprojector::new(&srs, &wgs84()?)?;
    let by_id: std::collections::HashMap<&str, &Zone> =
        f.zones.iter().map(|z| (z.id.as_str(), z)).collect();
    let mut features = Vec::with_capacity(zones.len());
    for (rank, z) in zones.iter().enumerate() {
        let Some(zone) = by_id.get(z.id.as_str()) else {
            continue;
        };
        let props = ZoneProperties {
            name: &z.name,
            id: &z.id,
            urgency_rank: rank + 1,
            fly_before_day: z.grown.fly_before_day,
            fly_before_date: z.grown.fly_before_date.as_deref(),
            imaged_fraction: z.imaged_fraction,
            growth_cm_per_day: match z.growth {
                Growth::Additive { m_per_day } => Some(m_per_day * 100.0),
                _ => None,
            },
            by_day: z
                .grown
                .series
                .iter()
                .map(|s| {
                    (
                        format!("detectability_d{}", s.day),
                        serde_json::to_value(s.mean_detectability).unwrap_or_default(),
                    )
                })
                .collect(),
            cut_fly_before_day: z.cut.as_ref().map(|c| c.fly_before_day),
        };
        features.push(feature_of(
            zone_geometry(zone, &|p| to_wgs84.points(p))?,
            &props,
        )?);
    }
    Ok(features)
}

/// forecast.tif's style: the reference class's detectability today (day 0, as flown)
/// on the detectability ramp.
fn today_style(plan: &ForecastPlan) -> crate::style::Style {
    let bands = plan.raster_entries();
    let band = plan
        .entry(0, plan.reference, 0)
        .and_then(|e| bands.iter().position(|&b| b == e))
        .unwrap_or(0);
    let title = bands
        .get(band)
        .map_or_else(String::new, |&e| plan.band_name(&plan.entries[e]));
    band_style(&BandRamp::detectability(band + 1, &title))
}

/// Most maps on the page (each is an embedded image).
pub const MAX_MAPS: usize = 12;

/// The days the page maps: every day asked for, or, beyond [`MAX_MAPS`], that many
/// spread evenly from today to the horizon, with `map_day` among them.
pub fn map_days(days: &[u32], map_day: Option<u32>) -> Vec<u32> {
    if days.len() <= MAX_MAPS {
        return days.to_vec();
    }
    let mut v: Vec<u32> = (0..MAX_MAPS - 1)
        .map(|i| days[i * (days.len() - 1) / (MAX_MAPS - 2)])
        .collect();
    v.extend(map_day);
    v.sort_unstable();
    v.dedup();
    v
}
