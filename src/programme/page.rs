//! Formats a [`Programme`] into the programme page (index.html): cards, the sites, the
//! map, the zones in clearance order and the pooled field recall.

use askama::Template;

use crate::error::Result;
use crate::programme::contents::Programme;
use crate::programme::run::ProgrammeRequest;
use crate::programme::zones::ZoneFigures;
use crate::report::page::{fmt, pct, per_ha};
use crate::report::plots::rolling_recall_svg;
use crate::report::programme_map::{programme_map_svg, MapSite, MapZone};
use crate::report::programme_page::{ProgrammePage, RecallRow, SiteRow, ZoneRow};
use crate::text::count;

/// Colour of zones without a finite figure (nothing imaged where it matters).
const UNBOUNDED: &str = "#3d0008";

/// The colour scale's top: the largest finite remaining-per-ha figure (at least 1).
fn scale_top(p: &Programme) -> f64 {
    p.sites
        .iter()
        .flat_map(|s| &s.folder.zones)
        .filter_map(|z| z.figures.remaining_per_ha())
        .fold(1.0, f64::max)
}

/// The colour of `per_ha` remaining items on a scale up to `top`.
fn ramp(per_ha: f64, top: f64) -> String {
    let c = colorous::YELLOW_ORANGE_RED.eval_continuous((per_ha / top).clamp(0.0, 1.0));
    format!("#{:02x}{:02x}{:02x}", c.r, c.g, c.b)
}

/// A zone's colour: the ramp's, or [`UNBOUNDED`] without a finite figure.
fn colour(z: &ZoneFigures, top: f64) -> String {
    if z.unbounded() {
        return UNBOUNDED.into();
    }
    ramp(z.remaining_per_ha().unwrap_or(0.0), top)
}

/// A zone's remaining items per hectare, as the page writes it.
fn remaining_text(z: &ZoneFigures) -> String {
    if z.unbounded() {
        "unbounded (not imaged)".into()
    } else {
        per_ha(z.remaining_per_ha())
    }
}

/// A zone's 95 % interval per hectare, as the page writes it.
fn interval_text(z: &ZoneFigures) -> String {
    match z.interval_per_ha() {
        Some((lo, Some(hi))) => format!("{} – {}", per_ha(Some(lo)), per_ha(Some(hi))),
        Some((lo, None)) => format!("{} – no bound", per_ha(Some(lo))),
        None => "—".into(),
    }
}

/// A GeoJSON (multi)polygon's rings as coordinate pairs.
fn rings(geometry: &serde_json::Value) -> Vec<Vec<Vec<(f64, f64)>>> {
    let ring = |r: &serde_json::Value| -> Vec<(f64, f64)> {
        r.as_array()
            .into_iter()
            .flatten()
            .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
            .collect()
    };
    let polygon = |p: &serde_json::Value| -> Vec<Vec<(f64, f64)>> {
        p.as_array().into_iter().flatten().map(ring).collect()
    };
    match geometry["type"].as_str() {
        Some("Polygon") => vec![polygon(&geometry["coordinates"])],
        Some("MultiPolygon") => geometry["coordinates"]
            .as_array()
            .into_iter()
            .flatten()
            .map(polygon)
            .collect(),
        _ => vec![],
    }
}

/// Each site's most urgent zone: its first place in the clearance order.
fn first_places(p: &Programme) -> Vec<Option<usize>> {
    let mut first = vec![None; p.sites.len()];
    for (k, &(si, _)) in p.order.iter().enumerate() {
        first[si].get_or_insert(k);
    }
    first
}

/// The page's HTML.
///
/// # Errors
/// Template rendering.
pub fn build(p: &Programme, r: &ProgrammeRequest) -> Result<String> {
    let top = scale_top(p);
    let first = first_places(p);
    let top_rank: Vec<Option<usize>> = first.iter().map(|k| k.map(|k| k + 1)).collect();
    let zones = zone_rows(p, r.zones_listed, top);
    let zones_note = if p.order.len() > zones.len() {
        format!(
            "The {} most urgent of {} are listed; every zone, with every figure, is in zones.geojson and zones.gpkg (--zones-listed shows more).",
            zones.len(),
            count(p.order.len(), "zone")
        )
    } else {
        String::new()
    };
    let sites = site_rows(p, &top_rank);
    let map_sites = map_sites(p, &first, &top_rank, top);
    let key = vec![
        (ramp(0.0, top), "0 / ha".to_string()),
        (ramp(top / 2.0, top), format!("{:.1} / ha", top / 2.0)),
        (ramp(top, top), format!("{top:.1} / ha")),
        (UNBOUNDED.to_string(), "not imaged: no bound".to_string()),
    ];
    let totals = Totals::of(p);
    let page = ProgrammePage {
        title: r.title.clone(),
        version: env!("CARGO_PKG_VERSION").into(),
        generated: p.generated.clone(),
        lead: lead(p, &totals),
        cards: cards(p, &totals),
        warnings: p.warnings.clone(),
        sites,
        map_svg: programme_map_svg(&map_sites),
        map_cards: map_cards(p, &map_sites),
        key,
        zones,
        zones_note,
        ranking_note: "Every zone of every site, ranked by the items it probably still holds per hectare (expected remaining per ha, as each site's report works it out: nothing found weighed by how well the ground could be seen, through the site's field calibration or the paper's Table 1). Ties go to the higher upper end of the 95 % interval. A zone whose ground was not imaged has no finite figure and ranks first.".into(),
        recall_lead: recall_lead(p, r.window),
        density_note: p
            .density
            .as_ref()
            .map(crate::programme::density::sentence)
            .unwrap_or_default(),
        density_options: p
            .density
            .as_ref()
            .map(|d| d.report_options.join(" "))
            .unwrap_or_default(),
        recall_svg: recall_svg(p),
        recall_rows: recall_rows(p),
        excluded: p.excluded.clone(),
        manifests: p
            .sites
            .iter()
            .map(|s| {
                (
                    s.key.clone(),
                    s.folder.manifest_path.display().to_string(),
                    s.folder.manifest_sha256.clone(),
                )
            })
            .collect(),
    };
    Ok(page.render()?)
}

/// The programme's sums over its sites.
struct Totals {
    /// m² in zones.
    area: f64,
    /// Detections.
    found: u64,
    /// Items probably remaining.
    remaining: f64,
}

impl Totals {
    /// The sums over `p`'s sites.
    fn of(p: &Programme) -> Self {
        Totals {
            area: p.sites.iter().filter_map(|s| s.folder.totals.area_m2).sum(),
            found: p.sites.iter().filter_map(|s| s.folder.totals.n_found).sum(),
            remaining: p
                .sites
                .iter()
                .filter_map(|s| s.folder.totals.remaining)
                .sum(),
        }
    }
}

/// The zones listed, the first `listed` in clearance order.
fn zone_rows(p: &Programme, listed: usize, top: f64) -> Vec<ZoneRow> {
    p.order
        .iter()
        .take(listed)
        .enumerate()
        .map(|(rank, &(si, zi))| {
            let s = &p.sites[si];
            let z = &s.folder.zones[zi].figures;
            ZoneRow {
                rank: (rank + 1).to_string(),
                site: s.key.clone(),
                link: s.link.clone(),
                zone: z.name.clone(),
                area_ha: fmt(Some(z.area_m2 / 1e4), 3),
                found: z.n_found.to_string(),
                detectability: pct(z.mean_detectability),
                imaged: pct(z.imaged_fraction),
                remaining_per_ha: remaining_text(z),
                interval_per_ha: interval_text(z),
                colour: colour(z, top),
                estimator: z.estimator.label().into(),
            }
        })
        .collect()
}

/// The sites' table.
fn site_rows(p: &Programme, top_rank: &[Option<usize>]) -> Vec<SiteRow> {
    p.sites
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let f = &s.folder;
            let r = p.recall_of(i);
            SiteRow {
                number: (i + 1).to_string(),
                name: s.key.clone(),
                link: s.link.clone(),
                created: f.manifest.created.clone(),
                zones: f.zones.len().to_string(),
                area_ha: fmt(f.totals.area_m2.map(|m| m / 1e4), 3),
                found: f.totals.n_found.map_or("—".into(), |n| n.to_string()),
                detectability: pct(f.totals.mean_detectability),
                remaining: fmt(f.totals.remaining, 1),
                top_zone_rank: top_rank[i].map_or("—".into(), |r: usize| r.to_string()),
                recall: r.map_or("—".into(), |r| {
                    format!(
                        "{:.0} % / {:.0} %",
                        100.0 * r.recall,
                        100.0 * r.mean_predicted
                    )
                }),
                recall_low: r.is_some_and(|r| r.below_prediction),
                detector: f.detector.clone(),
                warnings: f.warnings.len().to_string(),
            }
        })
        .collect()
}

/// The map's sites, each coloured as its most urgent zone, with its zones.
fn map_sites(
    p: &Programme,
    first: &[Option<usize>],
    top_rank: &[Option<usize>],
    top: f64,
) -> Vec<MapSite> {
    p.sites
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let urgent = first[i].map(|k| &s.folder.zones[p.order[k].1].figures);
            MapSite {
                anchor: format!("site-{}", i + 1),
                label: (i + 1).to_string(),
                tooltip: format!(
                    "{}: {}; most urgent zone ranks {}",
                    s.key,
                    count(s.folder.zones.len(), "zone"),
                    top_rank[i].map_or("—".into(), |r: usize| r.to_string())
                ),
                colour: urgent.map_or("#999999".into(), |z| colour(z, top)),
                zones: s
                    .folder
                    .zones
                    .iter()
                    .enumerate()
                    .map(|(j, z)| MapZone {
                        anchor: format!("site-{}-zone-{}", i + 1, j + 1),
                        polygons: rings(&z.geometry),
                        colour: colour(&z.figures, top),
                        tooltip: format!(
                            "{} · {}: {} remaining per ha (95 % {})",
                            s.key,
                            z.figures.name,
                            remaining_text(&z.figures),
                            interval_text(&z.figures)
                        ),
                    })
                    .collect(),
            }
        })
        .collect()
}

/// The cards the map's sites and zones link to: (anchor, hover text, the site's report),
/// each site followed by its zones.
fn map_cards(p: &Programme, sites: &[MapSite]) -> Vec<(String, String, String)> {
    sites
        .iter()
        .zip(&p.sites)
        .flat_map(|(m, s)| {
            std::iter::once((m.anchor.clone(), m.tooltip.clone(), s.link.clone())).chain(
                m.zones
                    .iter()
                    .map(|z| (z.anchor.clone(), z.tooltip.clone(), s.link.clone())),
            )
        })
        .collect()
}

/// The page's first paragraph: what the programme holds and where to send teams first.
fn lead(p: &Programme, t: &Totals) -> String {
    let first: Vec<String> = p
        .order
        .iter()
        .take(3)
        .map(|&(si, zi)| {
            let s = &p.sites[si];
            let z = &s.folder.zones[zi].figures;
            format!("{} at {} ({}/ha)", z.name, s.key, remaining_text(z))
        })
        .collect();
    format!(
        "{}, {} over {:.2} ha, {}. Send teams first to {}.",
        count(p.sites.len(), "site"),
        count(p.order.len(), "zone"),
        t.area / 1e4,
        count(t.found as usize, "detection"),
        if first.is_empty() {
            "—".to_string()
        } else {
            first.join("; then ")
        }
    )
}

/// The figure cards under the lead.
fn cards(p: &Programme, t: &Totals) -> Vec<(String, String)> {
    let mut cards = vec![
        (p.sites.len().to_string(), "sites".to_string()),
        (p.order.len().to_string(), "zones".to_string()),
        (
            format!("{:.2}", t.area / 1e4),
            "hectares in zones".to_string(),
        ),
        (t.found.to_string(), "detections".to_string()),
        (
            format!("{:.0}", t.remaining),
            "items probably remaining (sum of the sites' figures)".to_string(),
        ),
    ];
    if let Some(r) = p.recall.pooled.as_ref() {
        cards.push((
            format!(
                "{:.0} % / {:.0} %",
                100.0 * r.recall,
                100.0 * r.mean_predicted
            ),
            "pooled field recall / predicted".to_string(),
        ));
    }
    cards
}

/// The field recall section's paragraph.
fn recall_lead(p: &Programme, window: usize) -> String {
    match p.recall.pooled.as_ref() {
        Some(r) => format!(
            "Over {} with reference items ({}), the detector found {:.1} % (95 % {:.1}–{:.1} %) where the map predicted {:.1} % on average. The rolling curve below pools every item of every site (windows of {}), as the paper pools its nine minefields (observed = 0.83 × predicted + 7.14 %).",
            count(p.with_truth.len(), "site"),
            count(r.n_items, "item"),
            100.0 * r.recall,
            100.0 * r.recall_95.lower,
            100.0 * r.recall_95.upper,
            100.0 * r.mean_predicted,
            window
        ),
        None => "No site has reference items (truth): field recall cannot be compared with the prediction. Until it is, read every remaining-items figure as a lower bound.".into(),
    }
}

/// The pooled rolling recall curve (empty without one).
fn recall_svg(p: &Programme) -> String {
    p.recall
        .qa
        .rolling
        .as_ref()
        .map(|r| {
            let pts: Vec<(f64, f64)> = r
                .predicted_pct
                .iter()
                .copied()
                .zip(r.observed_pct.iter().copied())
                .collect();
            rolling_recall_svg(
                &pts,
                p.recall.qa.fit_pct.map(|f| (f.slope, f.intercept)),
                "pooled",
                "predicted detectability (rolling mean, %)",
            )
        })
        .unwrap_or_default()
}

/// The field recall table: every site with truth items with a prediction.
fn recall_rows(p: &Programme) -> Vec<RecallRow> {
    p.with_truth
        .iter()
        .enumerate()
        .filter_map(|(k, &i)| {
            let r = p.recall.sites[k].as_ref()?;
            Some(RecallRow {
                site: p.sites[i].key.clone(),
                items: r.n_items.to_string(),
                found: r.n_found.to_string(),
                observed: format!(
                    "{:.1} % ({:.1}–{:.1} %)",
                    100.0 * r.recall,
                    100.0 * r.recall_95.lower,
                    100.0 * r.recall_95.upper
                ),
                predicted: format!("{:.1} %", 100.0 * r.mean_predicted),
                verdict: if r.below_prediction {
                    "field recall below the map's prediction".into()
                } else if r.above_prediction {
                    "above prediction".into()
                } else {
                    "consistent with prediction".into()
                },
                low: r.below_prediction,
            })
        })
        .collect()
}
