//! One density distribution for a programme's sites: the empirical-Bayes fit over every
//! zone of every site at once ([`fit_pooled`]), read from what each report recorded of
//! its zones (summary.json `remaining_model.evidence`).
//!
//! A site of a few zones says little of how densities spread across zones; its own fit
//! leans on the weak hyperprior. Pooled over a programme's sites, the spread is learnt
//! from all their zones. The programme does not refigure any zone with it: every
//! figure stays its report's, so that one zone has one value on every surface. It gives
//! the pooled distribution back as report options (`--density-prior LOW-HIGH
//! --density-empty SHARE`), for the batch to report every site with, and says which
//! sites' figures already use it.

use serde::Serialize;

use crate::programme::contents::Site;
use crate::survey::remaining::{fit_pooled, significant, DensityGamma, Hyperprior, ZoneEvidence};

/// The density distribution pooled over a programme's sites (summary.json
/// `density_pooled`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PooledDensity {
    /// The sites pooled (every site whose report records its zones' evidence).
    pub sites: Vec<String>,
    /// Zones pooled, the ground outside sites' zones included.
    pub zones: usize,
    /// The fit.
    pub density: DensityGamma,
    /// Its mean, items per ha, in zones that hold items.
    pub mean_per_ha: f64,
    /// The options that report a site with it, as `clearsight report` (or `batch`
    /// after `--`) takes them.
    pub report_options: Vec<String>,
    /// The sites whose figures were made with those options.
    pub reported_with_it: Vec<String>,
    /// Sites whose report does not record its zones' evidence (made by an older
    /// clearsight): left out of the fit.
    pub left_out: Vec<String>,
}

impl PooledDensity {
    /// Whether every site's figures were made with the pooled distribution.
    pub fn all_use_it(&self) -> bool {
        self.left_out.is_empty() && self.reported_with_it.len() == self.sites.len()
    }
}

/// The pooled fit over `sites`, when at least two of them record their zones'
/// evidence and the fit can be made.
pub fn pool(sites: &[Site]) -> Option<PooledDensity> {
    let with: Vec<(&Site, &[ZoneEvidence])> = sites
        .iter()
        .filter_map(|s| Some((s, s.folder.density_evidence.as_deref()?)))
        .collect();
    if with.len() < 2 {
        return None;
    }
    let evidence: Vec<&[ZoneEvidence]> = with.iter().map(|w| w.1).collect();
    let density = fit_pooled(&evidence, &Hyperprior::default()).ok()?;
    let report_options = density.report_options();
    let given_back = given_back(&report_options)?;
    let reported_with_it = sites
        .iter()
        .filter(|s| {
            s.folder
                .density
                .as_ref()
                .is_some_and(|(source, g)| source == "given" && same(g, &given_back))
        })
        .map(|s| s.key.clone())
        .collect();
    Some(PooledDensity {
        sites: with.iter().map(|w| w.0.key.clone()).collect(),
        zones: evidence.iter().map(|e| e.len()).sum(),
        mean_per_ha: density.mean_per_ha(),
        density,
        report_options,
        reported_with_it,
        left_out: sites
            .iter()
            .filter(|s| s.folder.density_evidence.is_none())
            .map(|s| s.key.clone())
            .collect(),
    })
}

/// The distribution a report makes of `options` (what [`DensityGamma::report_options`]
/// wrote).
fn given_back(options: &[String]) -> Option<DensityGamma> {
    let empty = match options.get(2).map(String::as_str) {
        Some("--density-empty") => Some(options.get(3)?.parse().ok()?),
        _ => None,
    };
    DensityGamma::parse_prior(options.get(1)?, empty).ok()
}

/// Equal to the last digits a summary.json's round trip leaves.
fn same(a: &DensityGamma, b: &DensityGamma) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300);
    close(a.shape, b.shape) && close(a.rate_m2, b.rate_m2) && (a.empty - b.empty).abs() < 1e-12
}

/// The sentence a page and the command's output show.
pub fn sentence(d: &PooledDensity) -> String {
    // The range as the options give it back, so that the page and the options agree.
    let range = d.report_options[1].replace('-', "–");
    let head = format!(
        "Pooled over the {} zones of {} sites, {:.0} % of zones hold no item and the others hold {range} items per ha (90 % of them; mean {}).",
        d.zones,
        d.sites.len(),
        d.density.empty * 100.0,
        significant(d.mean_per_ha),
    );
    let left = match d.left_out.len() {
        0 => String::new(),
        n => format!(
            " {n} site(s) record no evidence of their zones and were left out: {}.",
            d.left_out.join(", ")
        ),
    };
    let used = if d.all_use_it() {
        " Every site's figures were made with it.".to_string()
    } else {
        format!(
            " {} of {} sites' figures were made with it; each other site's were made with its own fit. To report every site with it, give `{}` to each site's report (in a batch, after `--`, with `--force`), then make this programme again.",
            d.reported_with_it.len(),
            d.sites.len() + d.left_out.len(),
            d.report_options.join(" ")
        )
    };
    format!("{head}{left}{used}")
}
