//! What a forecast computed, shared by its writers ([`super::outputs`]) and its page
//! ([`super::page`]): the survey's dates, each zone's series and flying day, and the
//! zones ranked.

use std::collections::BTreeMap;
use std::time::{Duration, UNIX_EPOCH};

use serde::Serialize;

use super::growth::Growth;
use super::plan::ForecastPlan;
use super::request::ForecastRequest;
use super::two_dates::{GrowthSource, ZoneMeasure};
use super::zones::{ZoneSums, ZoneWeights};
use crate::error::{refuse, Result};
use crate::geometry::grid::Grid;
use crate::geometry::items::Zone;
use crate::io::atomic::{NewFolders, PendingFile};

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
pub fn parse_date(flag: &str, text: &str) -> Result<i64> {
    let t = text.trim();
    let ok = t.len() == 10 && t.as_bytes()[4] == b'-' && t.as_bytes()[7] == b'-';
    let parsed = ok
        .then(|| humantime::parse_rfc3339_weak(&format!("{t} 00:00:00")).ok())
        .flatten();
    let Some(time) = parsed else {
        refuse!("{flag} '{t}': give a date as YYYY-MM-DD, e.g. 2026-05-14");
    };
    let year: i32 = t[..4].parse().unwrap_or(0);
    if !(1900..=2999).contains(&year) {
        refuse!("{flag} '{t}': give a survey date between 1900 and 2999, as YYYY-MM-DD");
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
pub struct SeriesPoint {
    /// Days from today.
    pub day: u32,
    /// Its date, when the survey's is known.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub date: Option<String>,
    /// The reference class's mean over the zone's imaged ground.
    pub mean_detectability: Option<f64>,
    /// Each class's mean.
    pub by_class: BTreeMap<String, Option<f64>>,
}

/// One scenario of a zone.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioResult {
    /// The days asked for.
    pub series: Vec<SeriesPoint>,
    /// The first day below the threshold.
    pub fly_before_day: Option<u32>,
    /// Its date.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fly_before_date: Option<String>,
    /// The reference class's mean on every day up to the horizon.
    pub daily_mean_detectability: Vec<Option<f64>>,
}

/// One zone's forecast.
#[derive(Debug, Clone, Serialize)]
pub struct ZoneForecast {
    /// Zone id.
    pub id: String,
    /// Zone name.
    pub name: String,
    /// Area, m².
    pub area_m2: f64,
    /// Share of the zone with a value.
    pub imaged_fraction: Option<f64>,
    /// The growth used.
    pub growth: Growth,
    /// What two surveys measured of it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub measured_growth: Option<ZoneMeasure>,
    /// As it grows.
    #[serde(flatten)]
    pub grown: ScenarioResult,
    /// After the cut, with `--cut-to`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cut: Option<ScenarioResult>,
}

/// What the forecast computed, to be written.
pub struct Forecast<'a> {
    /// The request.
    pub request: &'a ForecastRequest,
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
    /// The output folder, if this run made it.
    pub folders: NewFolders,
}

/// When to fly, in words.
pub fn fly_text(s: &ScenarioResult, horizon: u32) -> String {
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

/// The zones with a forecast, most urgent first; the site; the zones off the DSM.
pub(crate) struct Ranked {
    /// Zones with imaged ground, most urgent first.
    pub zones: Vec<ZoneForecast>,
    /// The site as a whole.
    pub site: ZoneForecast,
    /// Zones without imaged ground.
    pub outside: Vec<ZoneForecast>,
    /// Warnings so far.
    pub warnings: Vec<String>,
}
