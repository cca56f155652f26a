//! The analysis's warnings: detections not used and why, zones not fully imaged or
//! left out, finds outside every zone, estimates floored.

use crate::survey::site::{SiteAnalysis, SiteParams};

/// The analysis's warnings; `(zones, detections)` say where those outside the raster
/// lie ([`placement::where_outside`]).
pub(super) fn analysis_warnings(
    a: &SiteAnalysis,
    reference: &str,
    p: &SiteParams,
    (zones_at, detections_at): (String, String),
) -> Vec<String> {
    let mut w = Vec::new();
    let c = &a.counts;
    if c.below_min_score > 0 {
        w.push(format!("{} of {} detections score below --min-score {} and are not used (drawn dashed on the map)", c.below_min_score, c.total, p.min_score));
    }
    if c.outside_raster > 0 {
        w.push(format!(
            "{} detections lie outside the detectability raster and are not used{detections_at}",
            c.outside_raster
        ));
    }
    for (class, n) in &c.unknown_classes {
        w.push(format!("{n} detections of class '{class}', which the model does not know, use the {reference} detectability"));
    }
    if c.no_detectability > 0 {
        w.push(format!("{} used detections lie on nodata cells: counted as found, at the Horvitz–Thompson floor of {}", c.no_detectability, p.estimate.min_detectability));
    }
    let partial: Vec<String> = a
        .zones
        .iter()
        .filter_map(|z| {
            let f = z.estimate.imaged_fraction?;
            (f < 0.99).then(|| format!("{} ({:.0} %)", z.name, 100.0 * f))
        })
        .collect();
    if !partial.is_empty() {
        w.push(format!(
            "{} zones were not fully imaged; their unimaged ground counts as detectability 0 (imaged share in brackets): {}",
            partial.len(),
            partial.join(", ")
        ));
    }
    if let Some(o) = a.outside.as_ref().filter(|o| o.estimate.n_found > 0) {
        w.push(format!(
            "{} used detections lie outside every zone ({:.0} m² of the raster is in no zone): they count in the 'outside zones' row and in the site's figures; draw zones over that ground if it is to be cleared",
            o.estimate.n_found, o.estimate.area_m2
        ));
    }
    let floored = a.site.estimate.horvitz_thompson.n_floored;
    if floored > 0 {
        w.push(format!("{floored} detections had detectability below --min-detectability {} and were floored to it", p.estimate.min_detectability));
    }
    if !a.zones_outside.is_empty() {
        w.push(format!(
            "{} zones do not overlap the raster at all and are left out: {}{zones_at}",
            a.zones_outside.len(),
            a.zones_outside.join(", ")
        ));
    }
    w
}
