//! forecast.html's content: the lead sentence, the cards, the chart of every zone's
//! mean detectability against day, one map per day and the method, formatted for
//! [`ForecastPage`].

use super::results::{date_label, fly_text, Forecast, Ranked, ScenarioResult, ZoneForecast};
use crate::error::{Context, Result};
use crate::io::evidence::provenance::command_line;
use crate::report::forecast_page::{DayMap, ForecastPage, ForecastRow};
use crate::report::image::{data_uri, detectability_css, detectability_rgba, png_bytes};
use crate::report::map::{legend_svg, map_svg, zone_details, MapSpec, MapZone, MAP_WIDTH_PX};
use crate::report::plots::{forecast_svg, ForecastLine};
use crate::units::cm_label;

/// A share as a whole percent, or "–".
fn pct(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{:.0} %", v * 100.0))
}

/// A day as the page names it: "today (2026-05-14)", "day 7".
fn day_label(day: u32, today: Option<i64>) -> String {
    match (day, today) {
        (0, Some(t)) => format!("today ({})", date_label(t)),
        (0, None) => "today".into(),
        (d, Some(t)) => format!("day {d} ({})", date_label(t + d as i64)),
        (d, None) => format!("day {d}"),
    }
}

/// A zone's row of the table.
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

/// The whole page.
///
/// # Errors
/// When a map cannot be encoded.
pub(crate) fn page(f: &Forecast, ranked: &Ranked, generated: &str) -> Result<ForecastPage> {
    let r = f.request;
    let p = f.plan;
    let (zones, site) = (&ranked.zones, &ranked.site);
    let horizon = *p.days.last().unwrap_or(&0);
    let today = f.dates.and_then(|d| d.today);
    let cls = &p.classes[p.reference];
    Ok(ForecastPage {
        site: site.name.clone(),
        version: env!("CARGO_PKG_VERSION").into(),
        generated: generated.into(),
        command: command_line(),
        dsm: r
            .dsm
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default(),
        growth: f.growth.label.clone(),
        reference: format!("{} ({})", cls.name, cm_label(cls.height_m)),
        threshold: format!("{:.0} %", r.threshold * 100.0),
        lead: lead(f, zones),
        cards: cards(f, ranked),
        day_heads: p.days.iter().map(|&d| day_label(d, today)).collect(),
        rows: zones.iter().map(|z| row(z, horizon)).collect(),
        site_row: row(site, horizon),
        has_cut: p.cut_to_m.is_some(),
        cut: p
            .cut_to_m
            .map(|c| cm_label(c).replace("cm", " cm"))
            .unwrap_or_default(),
        chart: chart(f, ranked),
        chart_note: flat_note(f, ranked),
        maps: maps(f, zones)?,
        legend: legend_svg(detectability_css),
        warnings: ranked.warnings.clone(),
        method: method(f),
    })
}

/// The headline sentence: how many zones fall below the threshold, and the first.
fn lead(f: &Forecast, zones: &[ZoneForecast]) -> String {
    let horizon = *f.plan.days.last().unwrap_or(&0);
    let today = f.dates.and_then(|d| d.today);
    let thr = format!("{:.0} %", f.request.threshold * 100.0);
    let soon: Vec<&ZoneForecast> = zones
        .iter()
        .filter(|z| z.grown.fly_before_day.is_some())
        .collect();
    let now = zones
        .iter()
        .filter(|z| z.grown.fly_before_day == Some(0))
        .count();
    match soon.first() {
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
                Some(d) => format!("on {}", day_label(d, today)),
                None => String::new(),
            }
        ),
    }
}

/// The cards above the table: the site today and at the horizon, the zones below the
/// threshold, when to fly the site; with --earlier, the measured growth and the
/// surveys' misregistration.
fn cards(f: &Forecast, ranked: &Ranked) -> Vec<(String, String)> {
    let (zones, site) = (&ranked.zones, &ranked.site);
    let horizon = *f.plan.days.last().unwrap_or(&0);
    let thr = format!("{:.0} %", f.request.threshold * 100.0);
    let soon = zones
        .iter()
        .filter(|z| z.grown.fly_before_day.is_some())
        .count();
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
            format!("{soon} / {}", zones.len()),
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
    cards
}

/// A scenario's daily means as a chart line.
fn line(s: &ScenarioResult, emphasis: bool, dashed: bool, label: String) -> ForecastLine {
    ForecastLine {
        label,
        points: s
            .daily_mean_detectability
            .iter()
            .enumerate()
            .filter_map(|(d, v)| v.map(|v| (d as f64, v)))
            .collect(),
        emphasis,
        dashed,
    }
}

/// The chart: every zone (coloured and named when few), the site thick, the cut dashed.
fn chart(f: &Forecast, ranked: &Ranked) -> String {
    let (zones, site) = (&ranked.zones, &ranked.site);
    let horizon = *f.plan.days.last().unwrap_or(&0);
    let named = zones.len() <= 8;
    let mut lines: Vec<ForecastLine> = zones
        .iter()
        .map(|z| {
            let label = if named { z.name.clone() } else { String::new() };
            line(&z.grown, false, false, label)
        })
        .collect();
    lines.push(line(&site.grown, true, false, site.name.clone()));
    if let (Some(c), Some(cut)) = (&site.cut, f.plan.cut_to_m) {
        lines.push(line(
            c,
            true,
            true,
            format!("{} after a cut to {}", site.name, cm_label(cut)),
        ));
    }
    forecast_svg(&lines, f.request.threshold, horizon)
}

/// The sentence under the chart when curves go flat within the horizon: the day from
/// which the site's growth has lifted every vegetated pixel above the reference class,
/// so that only bare ground (which does not grow) is left; empty otherwise.
fn flat_note(f: &Forecast, ranked: &Ranked) -> String {
    let p = f.plan;
    let cls = &p.classes[p.reference];
    let horizon = *p.days.last().unwrap_or(&0) as f64;
    let floor = |z: &ZoneForecast| z.growth.floor_day(cls.height_m, p.vegetated_above_m);
    let Some(day) = floor(&ranked.site).filter(|&d| d < horizon) else {
        return String::new();
    };
    let every = ranked
        .zones
        .iter()
        .all(|z| floor(z).is_some_and(|d| (d - day).abs() < 1e-9));
    let v0 = cm_label(p.vegetated_above_m).replace("cm", " cm");
    format!(
        "{} flat from day {}: at {} every vegetated pixel (taller than {v0} today) is above the {} ({}) by then, and the model keeps ground at or below {v0} bare, so detectability can fall no further. The flat stretch is the model's floor, not a fault; a slower growth rate or a lower --vegetated-above moves it.",
        if every { "Every curve goes" } else { "The site's curve goes" },
        day.ceil() as u32,
        f.growth.label,
        cls.name,
        cm_label(cls.height_m).replace("cm", " cm"),
    )
}

/// One map per day mapped, the page opening on `--map-day` (default the last day).
///
/// # Errors
/// When a map cannot be encoded.
fn maps(f: &Forecast, zones: &[ZoneForecast]) -> Result<Vec<DayMap>> {
    let horizon = *f.plan.days.last().unwrap_or(&0);
    let today = f.dates.and_then(|d| d.today);
    // The page opens on today's map unless asked otherwise.
    let map_day = f.request.map_day.unwrap_or(0);
    let by_id: std::collections::HashMap<&str, &ZoneForecast> =
        zones.iter().map(|z| (z.id.as_str(), z)).collect();
    let mut maps = Vec::new();
    for (day, band) in &f.maps {
        let day = *day;
        let png = png_bytes(band.view(), detectability_rgba).context("encoding the map")?;
        let uri = data_uri(&png);
        let map_zones = f
            .zones
            .iter()
            .enumerate()
            .filter_map(|(k, zone)| {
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
                        day_label(day, today),
                        fly_text(&z.grown, horizon)
                    ),
                    // A tap on the zone shows this day's card of it.
                    anchor: format!("day{day}-zone{}", k + 1),
                })
            })
            .collect();
        let spec = MapSpec {
            extent: f.cells.bounds(),
            metres_per_unit: f.cells.metres_per_unit,
            image_uri: &uri,
            underlay: None,
            zones: map_zones,
            items: vec![],
            width_px: MAP_WIDTH_PX,
        };
        maps.push(DayMap {
            day,
            label: day_label(day, today),
            svg: map_svg(&spec),
            cards: zone_details(&spec.zones),
            checked: day == map_day,
        });
    }
    Ok(maps)
}

/// The method, in sentences.
fn method(f: &Forecast) -> Vec<String> {
    let p = f.plan;
    let cls = &p.classes[p.reference];
    let mut method = vec![
        format!(
            "Vegetation height is the DSM's Gaussian high-pass (σ {} m), and foliar cover the share of a cell's pixels above the object's height, as in the detectability map. Growth is applied to vegetated pixels only (vegetation height above {}); bare ground does not grow.",
            f.request.method.sigma.metres(),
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
    method
}
