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
    /// Imaged zones the fit read, each site's ground outside its zones counted as one.
    pub zones: usize,
    /// The fit.
    pub density: DensityGamma,
    /// Its mean, items per ha, in zones that hold items (as a report's
    /// `remaining_model.density_mean_per_ha`).
    pub density_mean_per_ha: f64,
    /// Items per ha holding the central 90 % of the zones that hold items, as
    /// `--density-prior` gives it back.
    pub range_90_per_ha: [f64; 2],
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

/// The pooled fit over `sites`: `None` when fewer than two of them record their zones'
/// evidence; an error, a sentence for the programme's warnings, when the fit cannot be
/// made or given back as report options.
pub fn pool(sites: &[Site]) -> Option<Result<PooledDensity, String>> {
    let with: Vec<(&Site, &[ZoneEvidence])> = sites
        .iter()
        .filter_map(|s| Some((s, s.folder.density_evidence.as_deref()?)))
        .collect();
    if with.len() < 2 {
        return None;
    }
    let evidence: Vec<&[ZoneEvidence]> = with.iter().map(|w| w.1).collect();
    let density = match fit_pooled(&evidence, &Hyperprior::default()) {
        Ok(d) => d,
        Err(e) => return Some(Err(format!("no density pooled over the sites: {e}"))),
    };
    let report_options = density.report_options();
    let given_back = match given_back(&report_options) {
        Ok(g) => g,
        Err(e) => {
            return Some(Err(format!(
                "the density pooled over the sites (shape {:.3}, mean {} items per ha where there are items) cannot be given to reports as --density-prior ({e}); each site keeps its own fit",
                density.shape,
                significant(density.mean_per_ha())
            )))
        }
    };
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
    Some(Ok(PooledDensity {
        sites: with.iter().map(|w| w.0.key.clone()).collect(),
        zones: evidence
            .iter()
            .map(|e| e.iter().filter(|z| !z.not_imaged()).count())
            .sum(),
        density_mean_per_ha: density.mean_per_ha(),
        range_90_per_ha: [
            given_back.quantile_per_ha(0.05),
            given_back.quantile_per_ha(0.95),
        ],
        density,
        report_options,
        reported_with_it,
        left_out: sites
            .iter()
            .filter(|s| s.folder.density_evidence.is_none())
            .map(|s| s.key.clone())
            .collect(),
    }))
}

/// The distribution a report makes of `options` (what [`DensityGamma::report_options`]
/// wrote), or why there is none.
fn given_back(options: &[String]) -> Result<DensityGamma, String> {
    let empty = match options.get(2).map(String::as_str) {
        Some("--density-empty") => Some(
            options
                .get(3)
                .and_then(|e| e.parse().ok())
                .ok_or("no share after --density-empty")?,
        ),
        _ => None,
    };
    DensityGamma::parse_prior(options.get(1).ok_or("no range")?, empty)
}

/// Equal to the last digits a summary.json's round trip leaves.
fn same(a: &DensityGamma, b: &DensityGamma) -> bool {
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-9 * x.abs().max(y.abs()).max(1e-300);
    close(a.shape, b.shape) && close(a.rate_m2, b.rate_m2) && (a.empty - b.empty).abs() < 1e-12
}

/// The sentence a page and the command's output show (the options apart, see
/// [`PooledDensity::report_options`]).
pub fn sentence(d: &PooledDensity) -> String {
    // The range as the options give it back, so that the page and the options agree.
    let range = d.report_options[1].replace('-', "–");
    let head = format!(
        "Pooled over the {} imaged zones of {} sites (each site's ground outside its zones counted as one), an estimated {} % of zones hold no item and the others {range} items per ha (90 % of them; mean {}). The pooled fit takes every site's zones as alike and is used as if known: pool sites of one kind of ground, and of many zones between them.",
        d.zones,
        d.sites.len(),
        significant(d.density.empty * 100.0),
        significant(d.density_mean_per_ha),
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
            " {} of {} sites' figures were made with it, the others' with their own fit or another --density-prior. To report every site with it, give each site's report the options that follow (in a batch, after --, with --force), then make this programme again.",
            d.reported_with_it.len(),
            d.sites.len() + d.left_out.len(),
        )
    };
    format!("{head}{left}{used}")
}
