//! The forecast page: when each zone should be flown, its mean detectability against
//! day, and the map of any forecast day (chosen with radio buttons styled by CSS, so
//! the page needs no script). Self-contained like the report; the template is
//! `templates/forecast.html`.

use askama::Template;

/// One zone's row, formatted.
#[derive(Debug, Clone, Default)]
pub struct ForecastRow {
    /// Zone name.
    pub name: String,
    /// Share imaged.
    pub imaged: String,
    /// Growth used (cm/day or %/day).
    pub growth: String,
    /// Mean detectability on each day asked for, with its CSS colour.
    pub days: Vec<(String, String)>,
    /// "Fly before" text (day and date, "now", or "not within N days").
    pub fly_before: String,
    /// Whether the zone must be flown before the horizon (row highlighted).
    pub urgent: bool,
    /// After the cut: "fly before" text; empty without --cut-to.
    pub cut_fly_before: String,
}

/// One day's map.
#[derive(Debug, Clone, Default)]
pub struct DayMap {
    /// Day from today.
    pub day: u32,
    /// Button label ("today", "day 14 (2026-06-15)").
    pub label: String,
    /// The map (inline SVG).
    pub svg: String,
    /// The cards its zones link to, one shown at a time by `:target` (HTML, built with
    /// escaping).
    pub cards: String,
    /// Whether the page opens on it.
    pub checked: bool,
}

/// The whole page.
#[derive(Template, Debug, Clone, Default)]
#[template(path = "forecast.html")]
pub struct ForecastPage {
    /// Site name.
    pub site: String,
    /// clearsight version.
    pub version: String,
    /// When it was made.
    pub generated: String,
    /// The command line.
    pub command: String,
    /// The DSM's file name.
    pub dsm: String,
    /// The growth, in words.
    pub growth: String,
    /// The reference class and its height.
    pub reference: String,
    /// The threshold, percent.
    pub threshold: String,
    /// Headline sentence.
    pub lead: String,
    /// Headline figures (value, label).
    pub cards: Vec<(String, String)>,
    /// Column heads of the day columns.
    pub day_heads: Vec<String>,
    /// Zone rows, most urgent first.
    pub rows: Vec<ForecastRow>,
    /// The site's row.
    pub site_row: ForecastRow,
    /// Whether there is a cut scenario (its column shown).
    pub has_cut: bool,
    /// The cut's height, e.g. "5 cm".
    pub cut: String,
    /// Detectability against day (inline SVG).
    pub chart: String,
    /// The sentence under the chart explaining flat curves (empty: none go flat).
    pub chart_note: String,
    /// Maps, one per day asked for.
    pub maps: Vec<DayMap>,
    /// The colour key (inline SVG).
    pub legend: String,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Method and assumptions, one paragraph each.
    pub method: Vec<String>,
}
