//! The field calibration's page: what was fitted and why, reliability before and after,
//! the pooled field recall against prediction (paper Fig. 12), each site left out in
//! turn, and the breakdown by class. One self-contained HTML file; askama escapes every
//! value not marked `safe`, and the SVG marked safe carries numbers and fixed labels only.

use askama::Template;

use super::page::{fmt, pct};
use super::plots::{line_equation, reliability_svg, rolling_recall_svg};
use crate::field::validate::HeldOut;
use crate::field::FieldCalibration;
use crate::survey::calibration::calibration;
use crate::survey::qa::{field_recall, QaItem, QaParams};

/// One item (or aggregated row) with its probabilities.
#[derive(Debug, Clone, PartialEq)]
pub struct PageItem {
    /// Site index.
    pub site: usize,
    /// Class index.
    pub class: usize,
    /// The map's prediction.
    pub predicted: f64,
    /// The calibrated probability for a new site (averaged over draws).
    pub calibrated: f64,
    /// Found of present.
    pub found: u32,
    /// Present.
    pub present: u32,
}

/// What the page shows besides the calibration.
#[derive(Debug, Clone)]
pub struct FieldPageInput<'a> {
    /// Title (the sites or the table).
    pub title: String,
    /// Detector description.
    pub detector: String,
    /// The calibration.
    pub calibration: &'a FieldCalibration,
    /// Every item or row.
    pub items: Vec<PageItem>,
    /// Site names, by index.
    pub site_names: Vec<String>,
    /// Each site left out in turn (empty with one site).
    pub held_out: &'a [HeldOut],
}

/// A row of the per-site table: site, items, found, recall, map predicts, calibrated,
/// expected present, 95 % interval, whether it holds the count.
type SiteRow = (
    String,
    String,
    String,
    String,
    String,
    String,
    String,
    String,
    String,
);

#[derive(Template)]
#[template(path = "field.html")]
struct FieldPage {
    version: String,
    title: String,
    detector: String,
    sites: usize,
    items: usize,
    found: usize,
    lead: String,
    warnings: Vec<String>,
    formula: String,
    reason: String,
    coefficients: Vec<(String, String, String)>,
    tau: String,
    tau_ci: String,
    /// τ_zone and what it was estimated from; empty when not estimated.
    tau_zone: String,
    tau_zone_from: String,
    selection_method: String,
    selection: Vec<(String, String, String, String)>,
    reliability_svg: String,
    rolling_before_svg: String,
    rolling_after_svg: String,
    window: usize,
    held_out_summary: String,
    sites_table: Vec<SiteRow>,
    classes_table: Vec<(String, String, String, String, String, String)>,
    bundles: Vec<(String, String, String, String)>,
}

/// Items expanded to one 0/1 outcome each, with the probability `p` picks. An
/// aggregated row's finds are spread evenly through its items (item k is found when
/// `⌊(k+1)f/n⌋ > ⌊kf/n⌋`), so that rolling windows cutting through the row see its
/// share found, not a run of finds then a run of misses.
fn outcomes(items: &[PageItem], p: impl Fn(&PageItem) -> f64) -> Vec<QaItem> {
    items
        .iter()
        .flat_map(|i| {
            let v = p(i);
            let (f, n) = (i.found as u64, i.present.max(1) as u64);
            (0..n).map(move |k| QaItem {
                predicted: v,
                found: (k + 1) * f / n > k * f / n,
            })
        })
        .collect()
}

/// Items, found, recall, mean predicted and mean calibrated of a group.
fn tally(items: &[&PageItem]) -> (u32, u32, String, String, String) {
    let n: u32 = items.iter().map(|i| i.present).sum();
    let f: u32 = items.iter().map(|i| i.found).sum();
    let mean = |g: &dyn Fn(&PageItem) -> f64| {
        (n > 0).then(|| items.iter().map(|i| g(i) * i.present as f64).sum::<f64>() / n as f64)
    };
    (
        n,
        f,
        pct((n > 0).then(|| f as f64 / n as f64)),
        pct(mean(&|i| i.predicted)),
        pct(mean(&|i| i.calibrated)),
    )
}

/// The per-site table's rows, with each site's left-out check.
fn sites_table(input: &FieldPageInput) -> Vec<SiteRow> {
    (0..input.site_names.len())
        .map(|s| {
            let group: Vec<&PageItem> = input.items.iter().filter(|i| i.site == s).collect();
            let (n, f, recall, pred, cal) = tally(&group);
            let h = input.held_out.iter().find(|h| h.site == s);
            (
                input.site_names[s].clone(),
                n.to_string(),
                f.to_string(),
                recall,
                pred,
                cal,
                fmt(h.map(|h| h.expected), 1),
                h.map_or("—".into(), |h| {
                    format!("{}–{}", h.interval_95[0], h.interval_95[1])
                }),
                h.map_or("—".into(), |h| {
                    if h.covered { "yes" } else { "no" }.to_string()
                }),
            )
        })
        .collect()
}

/// The per-class table's rows: class, items, found, recall, map predicts, calibrated.
fn classes_table(input: &FieldPageInput) -> Vec<(String, String, String, String, String, String)> {
    input
        .calibration
        .classes
        .iter()
        .enumerate()
        .map(|(ci, name)| {
            let group: Vec<&PageItem> = input.items.iter().filter(|i| i.class == ci).collect();
            let (n, f, recall, pred, cal) = tally(&group);
            (
                name.clone(),
                n.to_string(),
                f.to_string(),
                recall,
                pred,
                cal,
            )
        })
        .collect()
}

/// The fitted coefficients: parameter, estimate, standard error.
fn coefficients(c: &FieldCalibration) -> Vec<(String, String, String)> {
    (0..c.coefficients.len())
        .map(|i| {
            (
                c.parameters.get(i).cloned().unwrap_or_default(),
                format!("{:.4}", c.coefficients[i]),
                format!("{:.4}", c.covariance[i][i].max(0.0).sqrt()),
            )
        })
        .collect()
}

/// How often the left-out sites' intervals held their counts, as the end of a sentence.
fn held_out_summary(held_out: &[HeldOut]) -> String {
    let held = held_out.iter().filter(|h| h.covered).count();
    if held_out.is_empty() {
        "not possible with one site.".to_string()
    } else {
        format!(
            "the 95 % interval holds it at {held} of {} sites.",
            held_out.len()
        )
    }
}

/// The forms compared: form, formula, parameters, held-out log-likelihood.
fn selection(c: &FieldCalibration) -> Vec<(String, String, String, String)> {
    c.selection
        .iter()
        .map(|s| {
            (
                s.form.name().to_string(),
                s.form.formula().to_string(),
                s.parameters.to_string(),
                fmt(s.held_out_log_likelihood, 1),
            )
        })
        .collect()
}

/// The data fitted on: site, folder or row, when made, SHA-256.
fn bundles(c: &FieldCalibration) -> Vec<(String, String, String, String)> {
    c.bundles
        .iter()
        .map(|b| {
            (
                b.site.clone(),
                b.path.clone(),
                b.generated.clone(),
                b.manifest_sha256.clone(),
            )
        })
        .collect()
}

/// The page.
///
/// # Errors
/// Rendering failures (askama).
pub fn field_page(input: &FieldPageInput) -> Result<String, askama::Error> {
    let c = input.calibration;
    let qa = QaParams::default();
    let before = field_recall(&outcomes(&input.items, |i| i.predicted), &qa);
    let after = field_recall(&outcomes(&input.items, |i| i.calibrated), &qa);
    let rolling = |f: &crate::survey::qa::FieldRecallQa| -> Vec<(f64, f64)> {
        f.rolling.as_ref().map_or(vec![], |r| {
            r.predicted_pct
                .iter()
                .copied()
                .zip(r.observed_pct.iter().copied())
                .collect()
        })
    };
    let fit = |f: &crate::survey::qa::FieldRecallQa| f.fit_pct.map(|l| (l.slope, l.intercept));
    let coefficients = coefficients(c);
    let held_out_summary = held_out_summary(input.held_out);
    let sites_table = sites_table(input);
    let classes_table = classes_table(input);
    let all: Vec<&PageItem> = input.items.iter().collect();
    let (_, _, recall, predicted, _) = tally(&all);
    let lead = format!(
        "Pooled over {} sites, the map predicted {predicted} and the detector found {recall}; after calibration the rolling field recall follows {} against the calibrated probability ({} against the map's prediction; 1:1 is perfect). Every report made with this model carries the calibration's uncertainty and the spread between sites into its intervals.",
        c.sites,
        fit(&after).map_or("—".into(), |(a, b)| line_equation(a, b, 2)),
        fit(&before).map_or("—".into(), |(a, b)| line_equation(a, b, 2)),
    );
    FieldPage {
        version: env!("CARGO_PKG_VERSION").to_string(),
        title: input.title.clone(),
        detector: input.detector.clone(),
        sites: c.sites,
        items: c.items,
        found: c.found,
        lead,
        warnings: c.warnings.clone(),
        formula: c.formula.clone(),
        reason: c.reason.clone(),
        coefficients,
        tau: format!("{:.3}", c.tau),
        tau_ci: format!("{:.3}–{:.3}", c.tau_ci95[0], c.tau_ci95[1]),
        tau_zone: if c.tau_zone_from > 0 {
            format!("{:.3}", c.tau_zone)
        } else {
            String::new()
        },
        tau_zone_from: format!("from {} QA zones", c.tau_zone_from),
        selection_method: c.selection_method.clone(),
        selection: selection(c),
        reliability_svg: reliability_svg(
            &calibration(&outcomes(&input.items, |i| i.predicted), 10),
            &calibration(&outcomes(&input.items, |i| i.calibrated), 10),
        ),
        rolling_before_svg: rolling_recall_svg(
            &rolling(&before),
            fit(&before),
            "pooled, the map as it is",
            "predicted detectability (rolling mean, %)",
        ),
        rolling_after_svg: rolling_recall_svg(
            &rolling(&after),
            fit(&after),
            "pooled, calibrated",
            "calibrated probability (rolling mean, %)",
        ),
        window: qa.window,
        held_out_summary,
        sites_table,
        classes_table,
        bundles: bundles(c),
    }
    .render()
}
