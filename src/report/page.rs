//! Turns a [`SiteAnalysis`] into the formatted [`ReportPage`]: headline sentence and
//! figures, zone rows, map layers. Presentation only: no figure is computed here that is
//! not already in the analysis (summary.json holds the same numbers unformatted).

use ndarray::ArrayView2;

use super::html::{breakable_path, glossary, limitations, ReportPage, ZoneRow, SHORT_HASH};
use super::image::{data_uri, detectability_css, detectability_rgba, png_bytes};
use super::map::{
    legend_svg, map_svg_with_badges, marker_details, MapItem, MapSpec, MapZone, MarkTable,
    Underlay, ZoneBadge, MAP_WIDTH_PX,
};
use crate::geometry::grid::Grid;
use crate::geometry::items::{Item, Zone};
use crate::model::RecallModel;
use crate::survey::field_qa::TruthStatus;
use crate::survey::remaining::{RankBy, Remaining};
use crate::survey::site::CalibrationSource;
use crate::survey::site::{SiteAnalysis, Status, ZoneResult};

/// What the page says about its inputs, besides the analysis.
#[derive(Debug, Clone, Default)]
pub struct PageMeta {
    /// Site name.
    pub site: String,
    /// Generation time.
    pub generated: String,
    /// Provenance rows (key, value).
    pub provenance: Vec<(String, String)>,
    /// Inputs: role, file, SHA-256.
    pub inputs: Vec<(String, String, String)>,
    /// Warnings.
    pub warnings: Vec<String>,
    /// Cell side in metres.
    pub cell_m: f64,
}

/// A number with `d` decimals, or an em dash.
pub fn fmt(v: Option<f64>, d: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.d$}"),
        _ => "—".to_string(),
    }
}

/// A figure per hectare rounded to what it means: two significant figures from 10 up
/// (a zone's count scaled to a hectare carries no more), one decimal below; an em dash
/// when there is none. The exact value is in summary.json.
pub fn per_ha(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() && x.abs() >= 10.0 => {
            let step = 10f64.powi(x.abs().log10().floor() as i32 - 1);
            format!("{:.0}", (x / step).round() * step)
        }
        other => fmt(other, 1),
    }
}

/// A probability as a percentage with one decimal.
pub fn pct(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{:.1} %", 100.0 * x),
        _ => "—".to_string(),
    }
}

fn upper(z: &ZoneResult) -> String {
    match z.estimate.upper_bound {
        Some(u) if u.capped => format!("> {}", u.count),
        Some(u) => u.count.to_string(),
        None => "—".into(),
    }
}

/// Whether floored detectabilities make up most of a Horvitz–Thompson total: each
/// floored find adds `1 / floor` (20 at the default), which then dominates the figure.
pub fn floors_dominate(ht: &crate::survey::estimate::HorvitzThompson) -> bool {
    ht.n_floored > 0 && ht.n_floored as f64 / ht.floor > 0.5 * ht.expected_total
}

/// An interval of counts as text.
fn interval(i: Option<[u64; 2]>) -> String {
    i.map_or("—".into(), |[lo, hi]| format!("{lo}–{hi}"))
}

/// A zone's figures of what remains: expected, 95 % interval, P(≥ 1), per ha; a zone
/// with nothing imaged says so instead of a number.
pub struct RemainingText {
    /// Expected remaining.
    pub expected: String,
    /// Its 95 % interval.
    pub interval: String,
    /// P(at least one remains).
    pub p_any: String,
    /// Expected remaining per hectare.
    pub per_ha: String,
}

impl RemainingText {
    /// The figures of `r` (none: not imaged).
    pub fn of(r: Option<&Remaining>) -> RemainingText {
        match r.and_then(|r| r.expected.map(|e| (r, e))) {
            Some((r, e)) => RemainingText {
                expected: format!("{e:.1}"),
                interval: interval(r.interval_95),
                p_any: pct(r.p_any),
                per_ha: per_ha(r.expected_per_ha),
            },
            None => RemainingText {
                expected: "not imaged".into(),
                interval: "any number".into(),
                p_any: "—".into(),
                per_ha: "—".into(),
            },
        }
    }
}

/// The detectability the figures use: the calibrated one when there is a calibration,
/// else the map's.
pub fn used_detectability(z: &ZoneResult) -> Option<f64> {
    match &z.estimate.calibrated {
        Some(c) => Some(c.mean_detectability),
        None => z.estimate.mean_detectability,
    }
}

/// The page's anchor of a ranked zone's row (`zone-3`); the map's badges link to it.
pub fn zone_anchor(rank: usize) -> String {
    format!("zone-{rank}")
}

/// Why a zone stands where it does, in one line: what was found there and how well a
/// `reference` item could be seen.
pub fn why_line(z: &ZoneResult, reference: &str) -> String {
    let e = &z.estimate;
    if e.remaining.as_ref().and_then(|r| r.expected).is_none() {
        return "nothing imaged: no figure rules out any number here".into();
    }
    let found = match e.n_found {
        0 => "nothing found".to_string(),
        1 => "1 found".to_string(),
        n => format!("{n} found"),
    };
    let seen = format!(
        "{found} where a {reference} is seen {} of the time",
        pct(used_detectability(z))
    );
    match e.imaged_fraction {
        Some(f) if f < 0.995 => format!("{seen}; {} of the ground imaged", pct(Some(f))),
        _ => seen,
    }
}

fn zone_row(z: &ZoneResult, reference: &str) -> ZoneRow {
    let e = &z.estimate;
    let ht = &e.horvitz_thompson;
    let det = z.layers.detectability.summary;
    let r = RemainingText::of(e.remaining.as_ref());
    let used = used_detectability(z);
    ZoneRow {
        rank: if z.rank == 0 {
            "—".into()
        } else {
            z.rank.to_string()
        },
        anchor: if z.rank == 0 {
            String::new()
        } else {
            zone_anchor(z.rank)
        },
        why: why_line(z, reference),
        name: z.name.clone(),
        area: fmt(Some(e.area_m2), 0),
        imaged: pct(e.imaged_fraction),
        found: e.n_found.to_string(),
        detectability: pct(used),
        map_detectability: pct(e.mean_detectability),
        colour: used
            .map(detectability_css)
            .unwrap_or_else(|| "#ffffff".into()),
        remaining: r.expected,
        interval: r.interval,
        p_any: r.p_any,
        remaining_per_ha: r.per_ha,
        per_area: fmt(e.per_area_expected_total, 1),
        undetected: fmt(e.per_area_expected_undetected, 1),
        ht: format!(
            "{} ± {}{}",
            fmt(Some(ht.expected_total), 1),
            fmt(Some(ht.std_error), 1),
            if floors_dominate(ht) {
                " (mostly floored p)"
            } else {
                ""
            }
        ),
        upper: upper(z),
        p_miss: pct(e.p_miss),
        density: per_ha(e.found_per_ha),
        hv: z
            .layers
            .hv_m
            .as_ref()
            .and_then(|s| s.summary)
            .map_or("—".into(), |s| {
                format!("{:.1} / {:.1}", 100.0 * s.mean, 100.0 * s.p95)
            }),
        fcover: fmt(
            z.layers
                .fcover_pct
                .as_ref()
                .and_then(|s| s.summary)
                .map(|s| s.mean),
            1,
        ),
        det_range: det.map_or("—".into(), |s| {
            format!("{:.0}–{:.0} %", 100.0 * s.p05, 100.0 * s.p95)
        }),
        cal_total: fmt(e.calibrated.as_ref().map(|c| c.expected_total), 1),
    }
}

/// How the finds were weighed, in a few words.
fn weighed_by(a: &SiteAnalysis) -> &'static str {
    match a.remaining_model.calibration {
        CalibrationSource::Field => "through the team's field calibration",
        CalibrationSource::Table1 => "through the calibration fitted to the paper's Table 1",
        CalibrationSource::MapAsIs => "by the map as it is (--map-as-is)",
    }
}

fn lead(a: &SiteAnalysis, reference: &str) -> String {
    let s = RemainingText::of(a.site.estimate.remaining.as_ref());
    let mut text = format!(
        "{} detections were used. Weighing what was found by how well the ground could be seen ({}; mean detectability of a {reference} {}), about {} items are expected to remain on the site, 95 % interval {}, and the probability that at least one remains is {}.",
        a.counts.used,
        weighed_by(a),
        pct(used_detectability(&a.site)),
        s.expected,
        s.interval,
        s.p_any,
    );
    if let Some(first) = a.zones.first() {
        let f = RemainingText::of(first.estimate.remaining.as_ref());
        match first.estimate.remaining.as_ref().and_then(|r| r.expected) {
            Some(_) => text.push_str(&format!(
                " Clear first: {} (expected remaining {}, 95 % interval {}, {} per ha).",
                first.name, f.expected, f.interval, f.per_ha
            )),
            None => text.push_str(&format!(
                " Clear first: {} (not imaged: nothing rules out any number there).",
                first.name
            )),
        }
    }
    text
}

/// An orthomosaic ready to draw under the map.
#[derive(Debug, Clone)]
pub struct OrthoLayer {
    /// The image as a data URI ([`super::ortho::OrthoImage::data_uri`]).
    pub uri: String,
    /// World extent `(xmin, ymin, xmax, ymax)` it covers.
    pub extent: (f64, f64, f64, f64),
    /// Its file name, for the caption.
    pub file: String,
}

/// What the map shows besides the analysis: an orthomosaic under it, and the name and
/// unit of its CRS for the caption of the coordinate ticks.
#[derive(Debug, Clone, Default)]
pub struct MapBackdrop {
    /// The orthomosaic, with `--ortho`.
    pub ortho: Option<OrthoLayer>,
    /// The CRS's name, e.g. `WGS 84 / UTM zone 36N`.
    pub crs: String,
    /// Its linear unit, e.g. `metre`.
    pub units: String,
}

impl MapBackdrop {
    /// The caption under the map: what lies under it, what the ticks, arrow and bar mean.
    pub fn caption(&self) -> String {
        let under = match &self.ortho {
            Some(o) => format!(
                "Under it, the orthomosaic {}; the detectability layer is drawn semi-transparent over it (hide or fade it with the control above the map). ",
                o.file
            ),
            None => String::new(),
        };
        let crs = if self.crs.is_empty() {
            "the map's CRS".to_string()
        } else {
            self.crs.clone()
        };
        let units = match self.units.as_str() {
            "" => "CRS units".to_string(),
            u if u.ends_with("foot") => format!("{}feet", u.trim_end_matches("foot")),
            u => format!("{u}s"),
        };
        format!(
            "{under}Ticks: eastings along the bottom and northings along the left edge, in {units} of {crs}. North is up (the raster is north-up: grid north of its CRS); the scale bar is in ground metres."
        )
    }
}

/// The map's layers: zones, detections and truth (with hover text), raster extent.
pub struct MapInput<'a> {
    /// The detectability the figures use, for the reference class: calibrated when they
    /// are (see `calibrated`), else the map's band.
    pub band: ArrayView2<'a, f32>,
    /// Whether `band` is calibrated.
    pub calibrated: bool,
    /// Its grid.
    pub grid: &'a Grid,
    /// Zone geometry, in the analysis' order of ids.
    pub zones: &'a [Zone],
    /// Truth items with found flags and their rows under the map (the cells of
    /// [`MARK_TABLES`]' reference table).
    pub truth: Vec<(Item, bool, Vec<String>)>,
    /// Orthomosaic and CRS.
    pub backdrop: &'a MapBackdrop,
}

/// The map's zones in priority order, each labelled with its name, and their badges.
fn map_zones<'a>(a: &SiteAnalysis, m: &MapInput<'a>) -> (Vec<MapZone<'a>>, Vec<ZoneBadge>) {
    let by_id: std::collections::HashMap<&str, &Zone> =
        m.zones.iter().rev().map(|z| (z.id.as_str(), z)).collect();
    a.zones
        .iter()
        .filter_map(|r| {
            let z = by_id.get(r.id.as_str())?;
            let zone = MapZone {
                polygons: &z.polygons,
                label: r.name.clone(),
                tooltip: {
                    let f = RemainingText::of(r.estimate.remaining.as_ref());
                    format!(
                        "#{} {}\nexpected remaining {} · 95 % interval {} · P(at least one remains) {} · {} per ha · imaged {} · found {} · detectability {}",
                        r.rank,
                        r.name,
                        f.expected,
                        f.interval,
                        f.p_any,
                        f.per_ha,
                        pct(r.estimate.imaged_fraction),
                        r.estimate.n_found,
                        pct(used_detectability(r)),
                    )
                },
                // The badge links the zone to its row.
                anchor: String::new(),
            };
            let badge = ZoneBadge {
                badge: r.rank.to_string(),
                href: format!("#{}", zone_anchor(r.rank)),
            };
            Some((zone, badge))
        })
        .unzip()
}

/// The tables of the map's markers' details, detections and reference items, that
/// the rows made for each marker fill.
pub const MARK_TABLES: [MarkTable; 2] = [
    MarkTable {
        class_prefix: "det",
        columns: &["detection", "class", "score", "detectability", "note"],
    },
    MarkTable {
        class_prefix: "truth",
        columns: &[
            "reference item",
            "class",
            "predicted detectability",
            "found",
        ],
    },
];

/// The map's markers: reference items, then detections over them.
fn map_items(a: &SiteAnalysis, m: &MapInput) -> Vec<MapItem> {
    // Reference items first, so the detection boxes stay visible on top of them.
    let mut items: Vec<MapItem> = m
        .truth
        .iter()
        .enumerate()
        .map(|(i, (t, found, row))| MapItem {
            footprint: t.footprint,
            class: if *found {
                "truth-found"
            } else {
                "truth-missed"
            },
            details: row.clone(),
            anchor: format!("r{}", i + 1),
        })
        .collect();
    items.extend(
        a.detections
            .iter()
            .enumerate()
            .filter(|(_, d)| d.status != Status::OutsideRaster)
            .map(|(i, d)| MapItem {
                anchor: format!("d{}", i + 1),
                footprint: d.item.footprint,
                class: if d.status == Status::Used {
                    "det"
                } else {
                    "det-low"
                },
                details: vec![
                    d.item.id.clone(),
                    d.item.class.clone().unwrap_or_else(|| "no class".into()),
                    fmt(d.item.score, 2),
                    pct(d.detectability_centre),
                    if d.status == Status::BelowMinScore {
                        "below --min-score".into()
                    } else {
                        String::new()
                    },
                ],
            }),
    );
    items
}

/// The map's SVG, and the tables of details its markers link to.
fn map(a: &SiteAnalysis, m: &MapInput) -> (String, String) {
    let png = png_bytes(m.band, detectability_rgba).unwrap_or_default();
    let uri = data_uri(&png);
    let (zones, badges) = map_zones(a, m);
    let spec = MapSpec {
        extent: m.grid.bounds(),
        metres_per_unit: m.grid.metres_per_unit,
        image_uri: &uri,
        underlay: m.backdrop.ortho.as_ref().map(|o| Underlay {
            uri: &o.uri,
            extent: o.extent,
        }),
        zones,
        items: map_items(a, m),
        width_px: MAP_WIDTH_PX,
    };
    (
        map_svg_with_badges(&spec, &badges),
        marker_details(&spec.items, &MARK_TABLES),
    )
}

/// Builds the page (QA section filled in separately).
pub fn build_page(
    a: &SiteAnalysis,
    model: &RecallModel,
    reference: &str,
    rank_by: RankBy,
    meta: &PageMeta,
    m: &MapInput,
) -> ReportPage {
    let s = RemainingText::of(a.site.estimate.remaining.as_ref());
    let cards = vec![
        (a.counts.used.to_string(), "detections used".to_string()),
        (
            pct(used_detectability(&a.site)),
            format!("mean detectability ({reference})"),
        ),
        (s.expected, "expected remaining on the site".into()),
        (s.interval, "95 % interval of the number remaining".into()),
        (s.p_any, "probability that at least one remains".into()),
        (a.zones.len().to_string(), "zones".into()),
    ];
    page(a, model, reference, rank_by, meta, m, cards)
}

/// The page around its headline cards.
fn page(
    a: &SiteAnalysis,
    model: &RecallModel,
    reference: &str,
    rank_by: RankBy,
    meta: &PageMeta,
    m: &MapInput,
    cards: Vec<(String, String)>,
) -> ReportPage {
    let ranking_note = format!(
        "Ranked by {} (--rank-by {}), ties by the upper end of the 95 % interval; a zone with nothing imaged ranks first (nothing rules out any number there). Expected remaining weighs what was found in each zone by how well its ground could be seen ({}): a zone where nothing was found under dense cover keeps most of what the site's other zones suggest it could hold, one in bare ground little. Detectability is the zone's area-weighted mean for a {reference}, ground not imaged counted as 0. The site's figures are the sum of its zones' and of the ground outside them.",
        match rank_by {
            RankBy::RemainingPerHa => "expected remaining per hectare",
            RankBy::Remaining => "expected remaining",
            RankBy::PAny => "the probability that at least one remains",
        },
        rank_by.name(),
        weighed_by(a),
    );
    let model_rows = model
        .classes
        .iter()
        .map(|c| {
            (
                c.name.clone(),
                format!("{:.1} cm", 100.0 * c.height_m),
                format!("{}", c.curve.k),
                format!("{}", c.curve.x0),
                format!("{:.4}", c.curve.recall(0.0)),
            )
        })
        .collect();
    let (map_svg, map_marks) = map(a, m);
    ReportPage {
        site: meta.site.clone(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        generated: meta.generated.clone(),
        reference_class: reference.to_string(),
        cell: format!("{} m", meta.cell_m),
        lead: lead(a, reference),
        cards,
        warnings: meta.warnings.clone(),
        map_svg,
        map_marks,
        has_ortho: m.backdrop.ortho.is_some(),
        map_caption: m.backdrop.caption(),
        legend_svg: legend_svg(detectability_css),
        ramp_name: crate::style::ramp::NAME.to_string(),
        map_colour: match m.calibrated {
            true => "calibrated".into(),
            false => "the map's".into(),
        },
        has_truth: !m.truth.is_empty(),
        ranking_note,
        calibrated: a.site.estimate.calibrated.is_some(),
        own_calibration: a.remaining_model.calibration == CalibrationSource::Field,
        trust_note: trust_note(model, a.remaining_model.calibration, None),
        zones: a.zones.iter().map(|z| zone_row(z, reference)).collect(),
        outside: a.outside.as_ref().map(|z| zone_row(z, reference)),
        total: Some(zone_row(&a.site, reference)).map(|mut t| {
            t.area = fmt(a.site.estimate.remaining.as_ref().map(|r| r.area_m2), 0);
            t
        }),
        qa: None,
        provenance: meta.provenance.clone(),
        inputs: meta
            .inputs
            .iter()
            .map(|(role, file, sha)| {
                let short = sha.get(..SHORT_HASH).unwrap_or(sha).to_string();
                (role.clone(), breakable_path(file), short)
            })
            .collect(),
        glossary: glossary(reference),
        model: model_rows,
        limitations: limitations(),
    }
}

/// What the figures assume, said on top of the page. Without a field calibration: that
/// the map is right, how far that failed in the pooled field evidence clearsight knows
/// (the paper's Table 1), and, with this site's truth, how far it failed here. With one:
/// what it was fitted on.
pub fn trust_note(
    model: &RecallModel,
    source: CalibrationSource,
    qa: Option<&crate::survey::field_qa::QaResult>,
) -> String {
    if let (CalibrationSource::Field, Some(c)) = (source, &model.field_calibration) {
        return format!(
            "Figures are calibrated with field truth: {} reference items from {} sites ({} model, chosen by {}), with the spread between sites (τ = {:.2}, 95 % {:.2}–{:.2}){} and the fit's uncertainty carried into every interval{}. The map's own estimators are kept as diagnostics below the zone table.",
            c.items,
            c.sites,
            c.method.name(),
            c.selection_method,
            c.tau,
            c.tau_ci95[0],
            c.tau_ci95[1],
            if c.tau_zone_from > 0 {
                format!(", between the zones of a site (τ zone = {:.2}, from {} QA zones)", c.tau_zone, c.tau_zone_from)
            } else {
                String::new()
            },
            match &c.precision {
                Some(p) => format!("; detections count as finds with the probability that they are real, by score ({} of {} were on the QA sites)", p.real, p.detections),
                None => String::new(),
            }
        );
    }
    if source == CalibrationSource::Table1 {
        return "No field calibration of this team's own: the figures are calibrated with the paper's Table 1 (nine field environments, YOLOv8 on PFM-1, 751 items), whose field recall ran below the map's prediction, with the spread between environments carried into every interval. Every detection counts as a find. Calibrate on your own QA sites (clearsight calibrate --field QA_REPORT_FOLDERS… --model model.toml -o calibrated.toml) before relying on them.".to_string();
    }
    let (held, of) = crate::field::table1::uncalibrated_bound_held();
    let mut note = format!(
        "These figures trust the detectability map as it is (--map-as-is), and it often is not right in the field. In the paper's {of} field environments (Table 1), the map's 95 % upper bound held the number of items present in {held} of {of}; field recall ran at about 0.83 × predicted + 7 %."
    );
    if let Some(q) = qa {
        let used: Vec<&crate::survey::field_qa::TruthResult> = q
            .truth
            .iter()
            .filter(|t| t.status == TruthStatus::Used && t.predicted.is_some())
            .collect();
        if !used.is_empty() {
            let predicted: f64 =
                used.iter().filter_map(|t| t.predicted).sum::<f64>() / used.len() as f64;
            let found = used.iter().filter(|t| t.found).count() as f64 / used.len() as f64;
            note.push_str(&format!(
                " On this site's {} reference items the detector found {} against {} predicted.",
                used.len(),
                pct(Some(found)),
                pct(Some(predicted))
            ));
        }
    }
    note.push_str(
        " Calibrate with field truth (clearsight calibrate --field) before relying on them.",
    );
    note
}

/// The QA section from the QA results; `curve` is the reference class's recall curve.
pub fn qa_view(
    q: &crate::survey::field_qa::QaResult,
    curve: &crate::model::RecallCurve,
) -> super::html::QaView {
    use super::plots::{recall_vs_cover_svg, rolling_recall_svg};
    let f = &q.field;
    let o = &q.matching.overall;
    let fit = f.fit_pct.map(|l| (l.slope, l.intercept));
    let points: Vec<(f64, f64)> = f
        .rolling
        .as_ref()
        .map(|r| {
            r.predicted_pct
                .iter()
                .copied()
                .zip(r.observed_pct.iter().copied())
                .collect()
        })
        .unwrap_or_default();
    let items: Vec<(f64, bool)> = q
        .truth
        .iter()
        .filter_map(|t| t.fcover_pct.map(|c| (c, t.found)))
        .collect();
    let bins: Vec<(f64, f64, usize)> = q
        .cover_bins
        .iter()
        .map(|b| (0.5 * (b.lower_pct + b.upper_pct), 100.0 * b.recall, b.count))
        .collect();
    let outside = match q.outside_raster {
        0 => String::new(),
        n => format!(" {n} more lie outside the raster and are left out of recall."),
    };
    let lead = format!(
        "{} reference items on the raster; {} found by a detection scoring at least the threshold.{outside} Items are sorted by predicted detectability and averaged over windows of {} (paper Fig. 12). Field recall usually runs below the prediction.",
        q.truth.len() - q.outside_raster,
        o.true_positives,
        f.rolling.as_ref().map_or("—".to_string(), |r| r.window.to_string())
    );
    super::html::QaView {
        lead,
        classes: qa_classes(q),
        cards: qa_cards(q),
        rolling_svg: rolling_recall_svg(
            &points,
            fit,
            "this site",
            "predicted detectability (rolling mean, %)",
        ),
        cover_svg: recall_vs_cover_svg(&items, &bins, curve),
        reliability: reliability_rows(&f.calibration),
    }
}

/// The QA section's rows per class (all first): class, items, TP, FN, FP, recall,
/// precision.
#[allow(clippy::type_complexity)]
fn qa_classes(
    q: &crate::survey::field_qa::QaResult,
) -> Vec<(String, String, String, String, String, String, String)> {
    let count = |c: &crate::survey::matching::Counts, n: usize| {
        (
            n.to_string(),
            c.true_positives.to_string(),
            c.false_negatives.to_string(),
            c.false_positives.to_string(),
            pct(c.recall),
            pct(c.precision),
        )
    };
    let o = &q.matching.overall;
    let mut classes = vec![{
        let (a, b, c, d, e, g) = count(o, q.truth.len() - q.outside_raster);
        ("all".to_string(), a, b, c, d, e, g)
    }];
    for (name, c) in &q.matching.per_class {
        let n = q
            .truth
            .iter()
            .filter(|t| t.status == TruthStatus::Used)
            .filter(|t| t.item.class.as_deref().unwrap_or("") == name)
            .count();
        let (a, b, cc, d, e, g) = count(c, n);
        classes.push((
            if name.is_empty() {
                "(no class)".into()
            } else {
                name.clone()
            },
            a,
            b,
            cc,
            d,
            e,
            g,
        ));
    }
    classes
}

/// The QA section's headline figures (value, label).
fn qa_cards(q: &crate::survey::field_qa::QaResult) -> Vec<(String, String)> {
    let f = &q.field;
    let o = &q.matching.overall;
    let fit = f.fit_pct.map(|l| (l.slope, l.intercept));
    vec![
        (
            pct(o.recall),
            "field recall (matched reference items)".to_string(),
        ),
        (
            fit.map_or("—".into(), |(a, b)| super::plots::line_equation(a, b, 2)),
            format!(
                "fit of observed on predicted (R² {}); paper: y = 0.83x + 7.14",
                fmt(f.fit_pct.and_then(|l| l.r_squared), 2)
            ),
        ),
        (
            fmt(f.rolling_mse, 3),
            format!(
                "mean squared error, rolling observed vs predicted (window {})",
                f.rolling.as_ref().map_or(0, |r| r.window)
            ),
        ),
        (
            fmt(f.calibration.expected_calibration_error, 3),
            "expected calibration error (10 bins)".into(),
        ),
        (fmt(f.calibration.brier_score, 3), "Brier score".into()),
    ]
}

/// The reliability table's rows: bin, items, mean predicted, observed, Wilson interval.
fn reliability_rows(
    c: &crate::survey::calibration::Calibration,
) -> Vec<(String, String, String, String, String)> {
    c.bins
        .iter()
        .filter(|b| b.count > 0)
        .map(|b| {
            (
                format!("{:.0}–{:.0} %", 100.0 * b.lower, 100.0 * b.upper),
                b.count.to_string(),
                pct(b.mean_predicted),
                pct(b.observed_rate),
                b.wilson_95.map_or("—".into(), |w| {
                    format!("{:.0}–{:.0} %", 100.0 * w.lower, 100.0 * w.upper)
                }),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn per_ha_keeps_two_significant_figures_from_ten_up() {
        let cases = [
            (989.9, "990"),
            (2089.5, "2100"),
            (10.0, "10"),
            (99.6, "100"),
            (9.96, "10.0"),
            (3.24, "3.2"),
            (0.0, "0.0"),
            (123_456.0, "120000"),
        ];
        for (v, want) in cases {
            assert_eq!(per_ha(Some(v)), want, "{v}");
        }
        assert_eq!(per_ha(None), "—");
        assert_eq!(per_ha(Some(f64::NAN)), "—");
    }
}
