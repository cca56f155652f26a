//! The forecast's outputs: per-zone series and flying days, summary.json,
//! zones.geojson (WGS84), forecast.html and the manifest, committed together with
//! forecast.tif.

use std::collections::BTreeMap;
use std::time::{Duration, UNIX_EPOCH};

use anyhow::{bail, Context};
use askama::Template;
use clearsight::forecast::growth::Growth;
use clearsight::forecast::plan::ForecastPlan;
use clearsight::forecast::zones::{first_day_below, ZoneSums, ZoneWeights};
use clearsight::geometry::grid::Grid;
use clearsight::geometry::items::Zone;
use clearsight::io::atomic::{stage, PendingFile};
use clearsight::io::evidence::provenance::{command_line, timestamp};
use clearsight::io::styles::stage_sidecar;
use clearsight::io::vector::{feature, spatial_ref, stage_feature_collection, wgs84, Reprojector};
use clearsight::report::forecast_page::{DayMap, ForecastPage, ForecastRow};
use clearsight::report::geojson::zone_geometry;
use clearsight::report::image::{data_uri, detectability_css, detectability_rgba, png_bytes};
use clearsight::report::map::{legend_svg, map_svg, MapSpec, MapZone, MAP_WIDTH_PX};
use clearsight::report::plots::{forecast_svg, ForecastLine};
use clearsight::style::raster::{band_style, BandRamp};
use clearsight::text::some_of;
use clearsight::units::cm_label;
use serde::Serialize;
use serde_json::{json, Map};

use super::two_dates::GrowthSource;
use super::Args;
use crate::clearsight_cli::bundle::Bundle;
use crate::clearsight_cli::how::How;

/// The survey's date and the days between the surveys.
#[derive(Debug, Clone, Copy)]
pub struct Dates {
    /// This survey's date, days since 1970-01-01.
    pub today: Option<i64>,
    /// Days between the earlier survey and this one.
    pub between: Option<f64>,
}

/// Parses `YYYY-MM-DD` into days since 1970-01-01.
///
/// # Errors
/// A message naming the flag, with an example.
pub fn parse_date(flag: &str, text: &str) -> anyhow::Result<i64> {
    let t = text.trim();
    let ok = t.len() == 10 && t.as_bytes()[4] == b'-' && t.as_bytes()[7] == b'-';
    let parsed = ok
        .then(|| humantime::parse_rfc3339_weak(&format!("{t} 00:00:00")).ok())
        .flatten();
    let Some(time) = parsed else {
        bail!("{flag} '{t}': give a date as YYYY-MM-DD, e.g. 2026-05-14");
    };
    let year: i32 = t[..4].parse().unwrap_or(0);
    if !(1900..=2999).contains(&year) {
        bail!("{flag} '{t}': give a survey date between 1900 and 2999, as YYYY-MM-DD");
    }
    let secs = match time.duration_since(UNIX_EPOCH) {
        Ok(d) => d.as_secs() as i64,
        Err(e) => -(e.duration().as_secs() as i64),
    };
    Ok(secs.div_euclid(86_400))
}

/// `YYYY-MM-DD` of a day since 1970-01-01.
pub fn date_label(day: i64) -> String {
    let t = if day >= 0 {
        UNIX_EPOCH + Duration::from_secs(day as u64 * 86_400)
    } else {
        UNIX_EPOCH - Duration::from_secs(day.unsigned_abs() * 86_400)
    };
    humantime::format_rfc3339_seconds(t).to_string()[..10].to_string()
}

/// One day of a series.
#[derive(Debug, Clone, Serialize)]
struct SeriesPoint {
    day: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    date: Option<String>,
    /// The reference class's mean over the zone's imaged ground.
    mean_detectability: Option<f64>,
    by_class: BTreeMap<String, Option<f64>>,
}

/// One scenario of a zone.
#[derive(Debug, Clone, Serialize)]
struct ScenarioResult {
    series: Vec<SeriesPoint>,
    fly_before_day: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    fly_before_date: Option<String>,
    /// The reference class's mean on every day up to the horizon.
    daily_mean_detectability: Vec<Option<f64>>,
}

/// One zone's forecast.
#[derive(Debug, Clone, Serialize)]
struct ZoneForecast {
    id: String,
    name: String,
    area_m2: f64,
    imaged_fraction: Option<f64>,
    growth: Growth,
    #[serde(skip_serializing_if = "Option::is_none")]
    measured_growth: Option<super::two_dates::ZoneMeasure>,
    #[serde(flatten)]
    grown: ScenarioResult,
    #[serde(skip_serializing_if = "Option::is_none")]
    cut: Option<ScenarioResult>,
}

/// What the forecast computed, to be written.
pub struct Forecast<'a> {
    /// The command's arguments.
    pub args: &'a Args,
    /// Output options.
    pub how: How,
    /// The plan.
    pub plan: &'a ForecastPlan,
    /// The cell grid.
    pub cells: &'a Grid,
    /// The zones (without the site).
    pub zones: &'a [Zone],
    /// Their weights (the site last).
    pub weights: &'a ZoneWeights,
    /// Their sums (the site last).
    pub sums: &'a ZoneSums,
    /// The growth.
    pub growth: &'a GrowthSource,
    /// Dates.
    pub dates: Option<&'a Dates>,
    /// forecast.tif, closed at its temporary path.
    pub tif: PendingFile,
    /// The days the page maps, with the reference class's band of each.
    pub maps: Vec<(u32, ndarray::Array2<f32>)>,
    /// Warnings so far.
    pub warnings: Vec<String>,
    /// The detector's description.
    pub detector: &'a str,
    /// The reference class's name.
    pub reference_name: &'a str,
}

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
    let fly = first_day_below(&daily, f.args.threshold);
    ScenarioResult {
        series,
        fly_before_day: fly,
        fly_before_date: fly.and_then(date),
        daily_mean_detectability: daily,
    }
}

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

/// When to fly, in words.
fn fly_text(s: &ScenarioResult, horizon: u32) -> String {
    match (s.fly_before_day, &s.fly_before_date) {
        (_, _)
            if s.daily_mean_detectability
                .first()
                .is_some_and(Option::is_none) =>
        {
            "not imaged".into()
        }
        (Some(0), _) => "now: already below".into(),
        (Some(d), Some(date)) => format!("day {d} ({date})"),
        (Some(d), None) => format!("day {d}"),
        (None, _) => format!("not within {horizon} days"),
    }
}

/// Writes every output and commits them with the raster.
///
/// # Errors
/// When a file cannot be written.
pub fn write(f: Forecast) -> anyhow::Result<()> {
    let a = f.args;
    let mut warnings = f.warnings.clone();
    let n = f.zones.len();
    let mut zones: Vec<ZoneForecast> = f
        .zones
        .iter()
        .enumerate()
        .map(|(z, zone)| zone_forecast(&f, z, &zone.id, &zone.name))
        .collect();
    let site_name = a.site.clone().unwrap_or_else(|| "This site".into());
    let site = zone_forecast(&f, n, "site", &site_name);
    let (outside, inside): (Vec<_>, Vec<_>) = zones
        .drain(..)
        .partition(|z| z.imaged_fraction.is_none_or(|v| v <= 0.0));
    let mut zones = inside;
    if !outside.is_empty() {
        let names: Vec<String> = outside.iter().map(|z| z.name.clone()).collect();
        warnings.push(format!(
            "{} of the zones do not overlap the DSM's valid cells and have no forecast: {}",
            outside.len(),
            some_of(&names, 3, ", ")
        ));
    }
    if zones.is_empty() {
        use clearsight::geometry::placement::{bounds_of, describe, offset};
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
        bail!("none of the zones overlaps the DSM's valid cells: {place}; check the zones' CRS (--zones-crs), whether latitude and longitude are swapped, and that they belong to this site");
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
    // Most urgent first: the soonest flying day, then the lowest detectability at the
    // horizon, then the name.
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
    let generated = timestamp();
    let horizon = *f.plan.days.last().unwrap_or(&0);
    let summary = json!({
        "tool": "clearsight",
        "version": env!("CARGO_PKG_VERSION"),
        "generated": generated,
        "command": command_line(),
        "site": site_name,
        "dsm": a.dsm.file_name().map(|n| n.to_string_lossy().into_owned()),
        "date": f.dates.and_then(|d| d.today).map(date_label),
        "growth": f.growth.groups[0],
        "growth_label": f.growth.label,
        "measured_growth": f.growth.measured,
        "vegetated_above_m": f.plan.vegetated_above_m,
        "cut_to_m": f.plan.cut_to_m,
        "threshold": a.threshold,
        "days": f.plan.days,
        "horizon_days": horizon,
        "detector": f.detector,
        "reference_class": f.reference_name,
        "classes": f.plan.classes.iter().map(|c| json!({"name": c.name, "height_m": c.height_m})).collect::<Vec<_>>(),
        "mean_detectability_over": "each zone's imaged ground (cells with a value); imaged_fraction gives its share of the zone",
        "site_forecast": site,
        "zones": zones,
        "zones_outside": outside.iter().map(|z| &z.name).collect::<Vec<_>>(),
        "warnings": warnings,
    });

    // zones.geojson, WGS84.
    let srs = spatial_ref(&f.cells.crs_wkt, "DSM CRS")?;
    let to_wgs84 = Reprojector::new(&srs, &wgs84()?)?;
    let by_id: std::collections::HashMap<&str, &Zone> =
        f.zones.iter().map(|z| (z.id.as_str(), z)).collect();
    let mut features = Vec::with_capacity(zones.len());
    for (rank, z) in zones.iter().enumerate() {
        let Some(zone) = by_id.get(z.id.as_str()) else {
            continue;
        };
        let mut props = Map::new();
        props.insert("name".into(), json!(z.name));
        props.insert("id".into(), json!(z.id));
        props.insert("urgency_rank".into(), json!(rank + 1));
        props.insert("fly_before_day".into(), json!(z.grown.fly_before_day));
        props.insert("fly_before_date".into(), json!(z.grown.fly_before_date));
        props.insert("imaged_fraction".into(), json!(z.imaged_fraction));
        if let Growth::Additive { m_per_day } = z.growth {
            props.insert("growth_cm_per_day".into(), json!(m_per_day * 100.0));
        }
        for s in &z.grown.series {
            props.insert(
                format!("detectability_d{}", s.day),
                json!(s.mean_detectability),
            );
        }
        if let Some(c) = &z.cut {
            props.insert("cut_fly_before_day".into(), json!(c.fly_before_day));
        }
        features.push(feature(
            zone_geometry(zone, &|p| to_wgs84.points(p))?,
            props,
        ));
    }

    let page = page(&f, &zones, &site, &warnings, &generated)?;
    let html = clearsight::text::visible(&page.render().context("rendering forecast.html")?);

    let out = |name: &str| a.output.join(name);
    let mut bundle = Bundle::new(
        out("manifest.json"),
        json!({
            "forecast": {
                "growth": f.growth.label, "days": f.plan.days, "threshold": a.threshold,
                "vegetated_above_m": f.plan.vegetated_above_m, "cut_to_m": f.plan.cut_to_m,
            },
            "detectability": a.terrain.params(f.plan.classes.clone()),
        }),
    );
    bundle.input("dsm", &a.dsm)?;
    for (role, p) in [
        ("earlier", &a.earlier),
        ("zones", &a.zones),
        ("model", &a.model),
    ] {
        if let Some(p) = p {
            bundle.input(role, p)?;
        }
    }
    bundle.output("forecast", f.tif)?;
    bundle.output(
        "style (QGIS) of forecast.tif",
        stage_sidecar(&out("forecast.tif"), &today_style(f.plan))?,
    )?;
    let summary = (serde_json::to_string_pretty(&summary)? + "\n").into_bytes();
    bundle.output("summary", stage(&out("summary.json"), &summary)?)?;
    bundle.output(
        "zones",
        stage_feature_collection(&out("zones.geojson"), &features, None)?,
    )?;
    bundle.output("page", stage(&out("forecast.html"), html.as_bytes())?)?;
    bundle.commit_signed(Some(&a.signing))?;
    if !f.how.quiet {
        eprintln!(
            "wrote {} (forecast.html, forecast.tif, forecast.qml, summary.json, zones.geojson, manifest.json)",
            a.output.display()
        );
    }
    crate::clearsight_cli::print_warnings(
        &warnings,
        f.how.quiet,
        Some("summary.json and forecast.html"),
    );
    Ok(())
}

/// forecast.tif's style: the reference class's detectability today (day 0, as flown)
/// on the detectability ramp.
fn today_style(plan: &ForecastPlan) -> clearsight::style::Style {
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
const MAX_MAPS: usize = 12;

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

fn pct(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{:.0} %", v * 100.0))
}

fn row(z: &ZoneForecast, horizon: u32) -> ForecastRow {
    ForecastRow {
        name: z.name.clone(),
        imaged: pct(z.imaged_fraction),
        growth: z.growth.to_string(),
        days: z
            .grown
            .series
            .iter()
            .map(|s| {
                (
                    pct(s.mean_detectability),
                    s.mean_detectability
                        .map_or("#ffffff".into(), detectability_css),
                )
            })
            .collect(),
        fly_before: fly_text(&z.grown, horizon),
        urgent: z.grown.fly_before_day.is_some(),
        cut_fly_before: z
            .cut
            .as_ref()
            .map_or(String::new(), |c| fly_text(c, horizon)),
    }
}

fn page(
    f: &Forecast,
    zones: &[ZoneForecast],
    site: &ZoneForecast,
    warnings: &[String],
    generated: &str,
) -> anyhow::Result<ForecastPage> {
    let a = f.args;
    let p = f.plan;
    let horizon = *p.days.last().unwrap_or(&0);
    let today = f.dates.and_then(|d| d.today);
    let day_label = |d: u32| match (d, today) {
        (0, Some(t)) => format!("today ({})", date_label(t)),
        (0, None) => "today".into(),
        (d, Some(t)) => format!("day {d} ({})", date_label(t + d as i64)),
        (d, None) => format!("day {d}"),
    };
    let thr = format!("{:.0} %", a.threshold * 100.0);
    let soon: Vec<&ZoneForecast> = zones
        .iter()
        .filter(|z| z.grown.fly_before_day.is_some())
        .collect();
    let now = zones
        .iter()
        .filter(|z| z.grown.fly_before_day == Some(0))
        .count();
    let lead = match soon.first() {
        None => format!(
            "No zone's mean detectability falls below {thr} within {horizon} days at {}: any day in that window is as good.",
            f.growth.label
        ),
        Some(first) => format!(
            "{} of {} zones fall below {thr} within {horizon} days{}; the first, {}, {}. Fly the zones at the top of the table first.",
            soon.len(),
            zones.len(),
            if now > 0 { format!(" ({now} already are today)") } else { String::new() },
            first.name,
            match first.grown.fly_before_day {
                Some(0) => "is below it already".to_string(),
                Some(d) => format!("on {}", day_label(d)),
                None => String::new(),
            }
        ),
    };
    let mut cards = vec![
        (
            pct(site.grown.series.first().and_then(|s| s.mean_detectability)),
            "site mean detectability today".to_string(),
        ),
        (
            pct(site.grown.series.last().and_then(|s| s.mean_detectability)),
            format!("site mean on day {horizon}"),
        ),
        (
            format!("{} / {}", soon.len(), zones.len()),
            format!("zones below {thr} within {horizon} days"),
        ),
        (
            fly_text(&site.grown, horizon),
            "the site as a whole: fly before".to_string(),
        ),
    ];
    if let Some(m) = &f.growth.measured {
        cards.push((
            format!("{:.3} cm/day", m.site_m_per_day * 100.0),
            format!("growth measured over {} days", m.between_days),
        ));
        cards.push((
            m.shift_m.map_or("not measured".into(), |(x, y)| {
                format!("{:.2} m", x.hypot(y))
            }),
            "misregistration of the two surveys".to_string(),
        ));
    }
    // The chart: every zone (coloured and named when few), the site thick, the cut dashed.
    let named = zones.len() <= 8;
    let line = |s: &ScenarioResult, emphasis: bool, dashed: bool, label: String| ForecastLine {
        label,
        points: s
            .daily_mean_detectability
            .iter()
            .enumerate()
            .filter_map(|(d, v)| v.map(|v| (d as f64, v)))
            .collect(),
        emphasis,
        dashed,
    };
    let mut lines: Vec<ForecastLine> = zones
        .iter()
        .map(|z| {
            line(
                &z.grown,
                false,
                false,
                if named { z.name.clone() } else { String::new() },
            )
        })
        .collect();
    lines.push(line(&site.grown, true, false, site.name.clone()));
    if let (Some(c), Some(cut)) = (&site.cut, p.cut_to_m) {
        lines.push(line(
            c,
            true,
            true,
            format!("{} after a cut to {}", site.name, cm_label(cut)),
        ));
    }
    let chart = forecast_svg(&lines, a.threshold, horizon);
    // One map per day asked for.
    let (x0, y0, x1, y1) = f.cells.bounds();
    let map_day = a.map_day.unwrap_or(horizon);
    let by_id: std::collections::HashMap<&str, &ZoneForecast> =
        zones.iter().map(|z| (z.id.as_str(), z)).collect();
    let mut maps = Vec::new();
    for (day, band) in &f.maps {
        let day = *day;
        let png = png_bytes(band.view(), detectability_rgba).context("encoding the map")?;
        let uri = data_uri(&png);
        let spec = MapSpec {
            extent: (x0, y0, x1, y1),
            metres_per_unit: f.cells.metres_per_unit,
            image_uri: &uri,
            underlay: None,
            zones: f
                .zones
                .iter()
                .filter_map(|zone| {
                    let z = by_id.get(zone.id.as_str())?;
                    let v = z
                        .grown
                        .series
                        .iter()
                        .find(|s| s.day == day)
                        .and_then(|s| s.mean_detectability);
                    Some(MapZone {
                        polygons: &zone.polygons,
                        label: if f.zones.len() <= 60 {
                            zone.name.clone()
                        } else {
                            String::new()
                        },
                        tooltip: format!(
                            "{}: mean detectability {} on {}; fly before: {}",
                            z.name,
                            pct(v),
                            day_label(day),
                            fly_text(&z.grown, horizon)
                        ),
                    })
                })
                .collect(),
            items: vec![],
            width_px: MAP_WIDTH_PX,
        };
        maps.push(DayMap {
            day,
            label: day_label(day),
            svg: map_svg(&spec),
            checked: day == map_day,
        });
    }
    let cls = &p.classes[p.reference];
    let mut method = vec![
        format!(
            "Vegetation height is the DSM's Gaussian high-pass (σ {} m), and foliar cover the share of a cell's pixels above the object's height, as in the detectability map. Growth is applied to vegetated pixels only (vegetation height above {}); bare ground does not grow.",
            a.terrain.sigma.metres(),
            cm_label(p.vegetated_above_m).replace("cm", " cm")
        ),
        "A pixel above the object on day t is a pixel above a lower threshold today (height − rate·t for additive growth, height / (1 + rate)^t for relative growth), so every day is counted in one pass over today's DSM: the forecast grows today's vegetation, it does not model new plants or seasons.".to_string(),
        format!(
            "Zone figures are for the reference class {} ({}), the mean over each zone's imaged ground; the flying day is found to the day from a daily series. Detectability here is the map's, not a field calibration's.",
            cls.name,
            cm_label(cls.height_m).replace("cm", " cm")
        ),
    ];
    if let Some(cut) = p.cut_to_m {
        method.push(format!("The cut scenario lowers all vegetation to {} today and lets the stubble of vegetated pixels grow at the same rate.", cm_label(cut).replace("cm", " cm")));
    }
    if let Some(m) = &f.growth.measured {
        method.push(format!(
            "Growth was measured per zone between {} and this survey, {} days apart, as the rate with which the forecast from the first survey reproduces the second survey's mean detectability of the reference class; zones where growth cannot change it use the site's rate, and detectability that did not fall counts as no growth. The change of Hv (each cell's 99th percentile of vegetation height) is in summary.json beside it. The two Hv maps were cross-correlated to check the surveys' registration{}.",
            m.earlier,
            m.between_days,
            m.shift_m.map_or(" (it could not be measured)".to_string(), |(x, y)| format!(": {x:.2} m east, {y:.2} m south"))
        ));
    }
    Ok(ForecastPage {
        site: site.name.clone(),
        version: env!("CARGO_PKG_VERSION").into(),
        generated: generated.into(),
        command: command_line(),
        dsm: a
            .dsm
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        growth: f.growth.label.clone(),
        reference: format!("{} ({})", cls.name, cm_label(cls.height_m)),
        threshold: thr,
        lead,
        cards,
        day_heads: p.days.iter().map(|&d| day_label(d)).collect(),
        rows: zones.iter().map(|z| row(z, horizon)).collect(),
        site_row: row(site, horizon),
        has_cut: p.cut_to_m.is_some(),
        cut: p
            .cut_to_m
            .map(|c| cm_label(c).replace("cm", " cm"))
            .unwrap_or_default(),
        chart,
        maps,
        legend: legend_svg(detectability_css),
        warnings: warnings.to_vec(),
        method,
    })
}
