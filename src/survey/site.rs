//! The whole site's analysis: every detection sampled on its class's detectability band,
//! joined to zones through the R-tree, and every zone's estimates and Table 1 statistics,
//! in clearance-priority order. Pure: bands and items in, figures out.

use crate::field::form::log_hv_ratio;
use std::collections::BTreeMap;

use ndarray::ArrayView2;
use rayon::prelude::*;
use serde::Serialize;

use crate::geometry::grid::Grid;
use crate::geometry::items::{Footprint, Item, Zone, OUTSIDE_ZONE_ID, WHOLE_SITE_ID};
use crate::geometry::join::ZoneIndex;
use crate::model::ObjectClass;
use crate::survey::calibrated::{calibrated_zone, FieldModel, ZoneCells, ZoneEffect};
use crate::survey::coverage::{
    area_mean, pixel_coverage, raster_stats, PixelCoverage, PixelWeight, Polygon, ZoneRasterStats,
};
use crate::survey::estimate::horvitz_thompson;
use crate::survey::remaining::{
    rank, remaining, DensityGamma, DensitySource, EvidenceRecord, Finds, Hyper, RankBy,
    SiteRemaining, ZoneEvidence,
};
use crate::survey::sample::{box_mean, point_value};
use crate::survey::site_total::site_total;
use crate::survey::zone::{estimate_zone, EstimateParams, ZoneEstimate, ZoneInput};

/// Calibration draws the model of what remains mixes (evenly spaced among the report's
/// draws, the same ones in every zone): each has its own empirical-Bayes fit.
pub const REMAINING_DRAWS: usize = 200;

/// One object class's layers on the cell grid.
#[derive(Debug, Clone)]
pub struct ClassLayer<'a> {
    /// The class (name, height, curve).
    pub class: ObjectClass,
    /// Detectability 0–1, NaN for nodata.
    pub detectability: ArrayView2<'a, f32>,
    /// Foliar cover above the class's height, percent, when known.
    pub fcover: Option<ArrayView2<'a, f32>>,
}

/// The rasters the analysis samples.
#[derive(Debug, Clone)]
pub struct Layers<'a> {
    /// The cell grid (all bands share it).
    pub grid: &'a Grid,
    /// Per class; the first is the fallback for unknown classes unless `reference` says otherwise.
    pub classes: Vec<ClassLayer<'a>>,
    /// Index into `classes` of the reference class (zone D̄, the map, unknown classes).
    pub reference: usize,
    /// Hv in metres, when known.
    pub hv: Option<ArrayView2<'a, f32>>,
    /// The median Hv of each cell's eight neighbours, metres
    /// ([`crate::terrain::surroundings`]): what a field calibration reads as Hv.
    pub hv_around: Option<ArrayView2<'a, f32>>,
    /// A field calibration with its draws: every figure then also comes calibrated.
    pub field: Option<&'a FieldModel<'a>>,
}

impl Layers<'_> {
    /// The layer for a class label: `(index, known)`; unknown labels get the reference.
    pub fn layer_for(&self, class: Option<&str>) -> (usize, bool) {
        match class.and_then(|c| self.classes.iter().position(|l| l.class.name == c)) {
            Some(i) => (i, true),
            None => (self.reference, false),
        }
    }
}

/// Parameters of the analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SiteParams {
    /// Detections scoring below this are counted but not used (`--min-score`).
    pub min_score: f64,
    /// Estimator parameters (floor, α, cap).
    pub estimate: EstimateParams,
    /// Which figure of what remains ranks zones (`--rank-by`).
    pub rank_by: RankBy,
    /// Where the distribution of densities across zones comes from (`--density-prior`).
    pub density: Hyper,
    /// Which calibration [`Layers::field`] is (none with `--map-as-is`).
    pub calibration: CalibrationSource,
}

/// Which calibration weighs the finds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CalibrationSource {
    /// The model's own field calibration, fitted on the team's QA sites.
    Field,
    /// The calibration fitted to the paper's Table 1, for a model without one of its own.
    #[default]
    Table1,
    /// None: the map taken as it is (`--map-as-is`).
    MapAsIs,
}

/// Why a detection was or was not used.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Used in the estimates.
    Used,
    /// Score below `--min-score`.
    BelowMinScore,
    /// Centre outside the raster's data extent.
    OutsideRaster,
}

/// A detection with what the analysis found about it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DetectionResult {
    /// The detection as read.
    pub item: Item,
    /// Used or why not.
    pub status: Status,
    /// The class whose band was sampled.
    pub class_used: String,
    /// Index of that class in [`Layers::classes`].
    #[serde(skip)]
    pub layer: usize,
    /// Whether its own class was in the model.
    pub class_known: bool,
    /// Detectability at the box centre.
    pub detectability_centre: Option<f64>,
    /// Area-weighted detectability over the box footprint.
    pub detectability_box: Option<f64>,
    /// With a field calibration: the calibrated probability at the box centre for a new
    /// site, averaged over the calibration's draws (unimaged ground: 0).
    pub calibrated_detectability: Option<f64>,
    /// Ids of the zones its centre lies in.
    pub zones: Vec<String>,
}

/// Table 1 statistics of a zone (area-weighted over the zone's cells).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneLayers {
    /// Hv, metres.
    pub hv_m: Option<ZoneRasterStats>,
    /// Fcover for the reference class, percent.
    pub fcover_pct: Option<ZoneRasterStats>,
    /// Detectability for the reference class, 0–1.
    pub detectability: ZoneRasterStats,
    /// Mean detectability per class over the zone's whole area, unimaged ground
    /// counted as 0 (name → D̄).
    pub detectability_by_class: BTreeMap<String, Option<f64>>,
}

/// One zone's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneResult {
    /// Zone id.
    pub id: String,
    /// Zone name.
    pub name: String,
    /// Clearance priority, 1 = first (0 for the whole-site figures).
    pub rank: usize,
    /// Found per class.
    pub found_by_class: BTreeMap<String, usize>,
    /// The estimates (D̄ of the reference class; HT with each detection's own class).
    pub estimate: ZoneEstimate,
    /// Band statistics.
    pub layers: ZoneLayers,
}

/// Counts of what happened to the detections.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct DetectionCounts {
    /// All detections read.
    pub total: usize,
    /// Used.
    pub used: usize,
    /// Below `--min-score`.
    pub below_min_score: usize,
    /// Outside the raster.
    pub outside_raster: usize,
    /// Used detections whose centre has no detectability value (nodata cell): counted
    /// as found, at the Horvitz–Thompson floor.
    pub no_detectability: usize,
    /// Unknown class labels → count (sampled on the reference class).
    pub unknown_classes: BTreeMap<String, usize>,
}

/// The whole analysis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SiteAnalysis {
    /// The whole raster extent as one zone.
    pub site: ZoneResult,
    /// Zones in priority order.
    pub zones: Vec<ZoneResult>,
    /// Every detection, in the order given (the readers' canonical order).
    pub detections: Vec<DetectionResult>,
    /// Counts.
    pub counts: DetectionCounts,
    /// Zones left out: they do not overlap the raster's data extent at all.
    pub zones_outside: Vec<String>,
    /// The ground of the raster outside every zone (id [`OUTSIDE_ZONE_ID`]), when there is
    /// some: its figures count in the site's.
    pub outside: Option<ZoneResult>,
    /// How the figures of what remains were made.
    pub remaining_model: RemainingModel,
}

/// How the figures of what remains were made (summary.json `remaining_model`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RemainingModel {
    /// Which calibration weighs the finds.
    pub calibration: CalibrationSource,
    /// The detectability they weigh the finds by: `calibrated` (through the model's
    /// field calibration) or `map` (the map as it is).
    pub detectability: &'static str,
    /// Where the density distribution comes from.
    pub density_source: DensitySource,
    /// The density distribution (the central fit under empirical Bayes).
    pub density: DensityGamma,
    /// Its mean, items per hectare, in zones that hold items.
    pub density_mean_per_ha: f64,
    /// Calibration draws mixed (1 for the map as it is).
    pub draws: usize,
    /// Whether the finds were thinned by the precision model (a detection real with
    /// P(real | score)) rather than all counted as items.
    pub false_positives_modelled: bool,
    /// The figure that ranks the zones.
    pub rank_by: &'static str,
    /// Each zone's evidence (the ground outside every zone last, when there is some),
    /// as a programme pools the density over its sites.
    pub evidence: Vec<EvidenceRecord>,
}

/// Why no honest analysis can be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SiteError {
    /// Every detection lies outside the raster.
    #[error("all {0} detections lie outside the detectability raster: check that the detections and the raster are of the same site, and the detections' CRS (--vector-crs)")]
    AllOutside(usize),
    /// No zone overlaps the raster's valid cells.
    #[error("none of the {0} zones overlaps the detectability raster's valid cells: check the zones' CRS (--vector-crs) and that they belong to this site")]
    NoZoneOverlaps(usize),
    /// The model of what remains could not be fitted.
    #[error("what remains per zone: {0}")]
    Remaining(String),
    /// A zone polygon could not be rasterised.
    #[error("zone '{zone}': {message}")]
    Zone {
        /// Zone name.
        zone: String,
        /// What is wrong.
        message: String,
    },
}

/// A zone's polygons as the coverage code takes them.
pub fn polygons(z: &Zone) -> Vec<Polygon> {
    let ring = |r: &Vec<(f64, f64)>| r.iter().map(|p| [p.0, p.1]).collect::<Vec<_>>();
    z.polygons
        .iter()
        .map(|p| Polygon::new(ring(&p[0]), p[1..].iter().map(ring).collect()))
        .collect()
}

/// Samples every detection on its class's band.
fn sample_detections(
    layers: &Layers,
    detections: &[Item],
    params: &SiteParams,
) -> (Vec<DetectionResult>, DetectionCounts) {
    // Each detection on its own (in parallel: with a field calibration each averages
    // its probability over every draw), then counted in their order.
    let out: Vec<DetectionResult> = detections
        .par_iter()
        .map(|d| sample_detection(layers, d, params))
        .collect();
    let mut counts = DetectionCounts {
        total: detections.len(),
        ..Default::default()
    };
    for r in &out {
        if !r.class_known {
            *counts
                .unknown_classes
                .entry(r.item.class.clone().unwrap_or_else(|| "(none)".into()))
                .or_default() += 1;
        }
        match r.status {
            Status::Used => counts.used += 1,
            Status::BelowMinScore => counts.below_min_score += 1,
            Status::OutsideRaster => counts.outside_raster += 1,
        }
        if r.status == Status::Used
            && r.detectability_centre.is_none()
            && r.detectability_box.is_none()
        {
            counts.no_detectability += 1;
        }
    }
    (out, counts)
}

/// One detection with the map's values at it.
fn sample_detection(layers: &Layers, d: &Item, params: &SiteParams) -> DetectionResult {
    let (li, known) = layers.layer_for(d.class.as_deref());
    let layer = &layers.classes[li];
    let (cx, cy) = d.footprint.centre();
    let status = if d.score.is_some_and(|s| s < params.min_score) {
        Status::BelowMinScore
    } else if !layers.grid.holds(cx, cy) {
        Status::OutsideRaster
    } else {
        Status::Used
    };
    let band = layer.detectability;
    let centre = point_value(layers.grid, band, cx, cy).map(f64::from);
    let boxed = match d.footprint {
        Footprint::Box {
            xmin,
            ymin,
            xmax,
            ymax,
        } => box_mean(layers.grid, band, xmin, ymin, xmax, ymax),
        Footprint::Point { .. } => centre,
    };
    let calibrated = layers.field.map(|f| match centre.or(boxed) {
        Some(p) => {
            let hv = layers
                .hv_around
                .and_then(|b| point_value(layers.grid, b, cx, cy))
                .map_or(f64::NAN, f64::from);
            let class = f.calibration.class_index(&layer.class.name);
            f.mean_probability(p, log_hv_ratio(hv, layer.class.height_m), class)
        }
        None => 0.0,
    });
    DetectionResult {
        item: d.clone(),
        status,
        class_used: layer.class.name.clone(),
        layer: li,
        class_known: known,
        detectability_centre: centre,
        detectability_box: boxed,
        calibrated_detectability: calibrated,
        zones: vec![],
    }
}

/// A zone's pixels, or the error naming it.
fn coverage(layers: &Layers, zone: &Zone) -> Result<PixelCoverage, SiteError> {
    pixel_coverage(layers.grid, &polygons(zone)).map_err(|e| SiteError::Zone {
        zone: zone.name.clone(),
        message: e.to_string(),
    })
}

/// The site's pixels less every zone's: the ground outside every zone, pixel by pixel
/// (zones that overlap each other take their overlap once).
fn outside_coverage(site: &PixelCoverage, zones: &[&PixelCoverage], grid: &Grid) -> PixelCoverage {
    let w = grid.width;
    let mut taken = vec![0.0f64; grid.width * grid.height];
    for z in zones {
        for p in &z.weights {
            taken[p.row * w + p.col] += p.area_m2;
        }
    }
    let weights: Vec<PixelWeight> = site
        .weights
        .iter()
        .filter_map(|p| {
            let left = p.area_m2 - taken[p.row * w + p.col].min(p.area_m2);
            (left > 1e-9 * p.area_m2).then_some(PixelWeight {
                row: p.row,
                col: p.col,
                area_m2: left,
            })
        })
        .collect();
    let area: f64 = weights.iter().map(|p| p.area_m2).sum();
    PixelCoverage {
        weights,
        area_m2: area,
        in_grid_area_m2: area,
    }
}

/// The evenly spaced draws of [`REMAINING_DRAWS`] among `all`, the same indices for
/// every zone.
fn thinned(all: &[f64]) -> Vec<f64> {
    let step = all.len().div_ceil(REMAINING_DRAWS).max(1);
    all.iter().step_by(step).copied().collect()
}

/// One zone's statistics and estimates from its detections, and the evidence the model
/// of what remains takes from it.
fn zone_result(
    layers: &Layers,
    zone: (&str, &str, ZoneEffect),
    cov: &PixelCoverage,
    dets: &[&DetectionResult],
    params: &SiteParams,
) -> Result<(ZoneResult, ZoneEvidence), SiteError> {
    let (id, name, effect) = zone;
    let reference = &layers.classes[layers.reference];
    let det_stats = raster_stats(reference.detectability, cov);
    // D̄ per class over the whole zone: unimaged ground is ground where nothing was seen.
    let class_means: Vec<Option<f64>> = layers
        .classes
        .iter()
        .map(|l| area_mean(l.detectability, cov))
        .collect();
    let by_class = layers
        .classes
        .iter()
        .zip(&class_means)
        .map(|(l, m)| (l.class.name.clone(), *m))
        .collect();
    let mut found_by_class = BTreeMap::new();
    for d in dets {
        *found_by_class.entry(d.class_used.clone()).or_default() += 1;
    }
    let p: Vec<f64> = dets
        .iter()
        .map(|d| {
            d.detectability_centre
                .or(d.detectability_box)
                .unwrap_or(f64::NAN)
        })
        .collect();
    let found_class_mean: Vec<f64> = dets
        .iter()
        .map(|d| class_means[d.layer].unwrap_or(0.0))
        .collect();
    let mut estimate = estimate_zone(
        &ZoneInput {
            id,
            area_m2: cov.area_m2,
            detection_p: &p,
            found_class_mean: &found_class_mean,
            mean_detectability: class_means[layers.reference],
            imaged_fraction: det_stats.valid_fraction,
        },
        &params.estimate,
    );
    let mut evidence = ZoneEvidence {
        area_m2: cov.area_m2,
        detectability: vec![class_means[layers.reference].unwrap_or(0.0)],
        finds: Finds::count(dets.len() as u64),
    };
    if let Some(field) = layers.field {
        let (c, p_real) = calibrated(layers, field, (id, effect), cov, dets, params);
        evidence.detectability = thinned(&c.p_by_draw);
        if let Some(p_real) = p_real {
            evidence.finds = Finds::poisson_binomial(&p_real)
                .map_err(|e| SiteError::Remaining(format!("zone '{name}': {e}")))?;
        }
        estimate.calibrated = Some(c);
    }
    let result = ZoneResult {
        id: id.to_string(),
        name: name.to_string(),
        rank: 0,
        found_by_class,
        estimate,
        layers: ZoneLayers {
            hv_m: layers.hv.map(|b| raster_stats(b, cov)),
            fcover_pct: reference.fcover.map(|b| raster_stats(b, cov)),
            detectability: det_stats,
            detectability_by_class: by_class,
        },
    };
    Ok((result, evidence))
}

/// A zone's figures through the field calibration: the cells of every class the QA
/// sites' class mix holds (and of the reference class), each with its calibrated
/// probability per draw.
///
/// Also each find's probability of being real, averaged over the precision model's
/// draws, when the calibration has one.
fn calibrated(
    layers: &Layers,
    field: &FieldModel,
    (zone_id, effect): (&str, ZoneEffect),
    cov: &PixelCoverage,
    dets: &[&DetectionResult],
    params: &SiteParams,
) -> (
    crate::survey::calibrated::CalibratedEstimate,
    Option<Vec<f64>>,
) {
    let cal = field.calibration;
    let share = |li: usize| {
        let c = cal.class_index(&layers.classes[li].class.name);
        cal.class_mix.get(c).copied().unwrap_or(0.0)
    };
    let used: Vec<usize> = (0..layers.classes.len())
        .filter(|&li| li == layers.reference || share(li) > 0.0)
        .collect();
    let total: f64 = used.iter().map(|&li| share(li)).sum();
    let mix: Vec<f64> = used
        .iter()
        .map(|&li| match total > 0.0 {
            true => share(li) / total,
            false => (li == layers.reference) as u8 as f64,
        })
        .collect();
    let sets: Vec<ZoneCells> = used
        .iter()
        .map(|&li| {
            let layer = &layers.classes[li];
            let class = cal.class_index(&layer.class.name);
            let cells = cov.weights.iter().filter_map(|w| {
                let p = *layer.detectability.get((w.row, w.col))?;
                let h = layers
                    .hv_around
                    .and_then(|b| b.get((w.row, w.col)).copied())
                    .unwrap_or(f32::NAN);
                Some((
                    w.area_m2,
                    p as f64,
                    log_hv_ratio(h as f64, layer.class.height_m),
                ))
            });
            ZoneCells::new(class, cov.area_m2, cells)
        })
        .collect();
    let reference = used
        .iter()
        .position(|&li| li == layers.reference)
        .unwrap_or(0);
    let scores: Vec<Option<f64>> = dets.iter().map(|d| d.item.score).collect();
    let mut e = calibrated_zone(field, (zone_id, effect), &sets, &mix, reference, &scores);
    let p: Vec<f64> = dets
        .iter()
        .map(|d| d.calibrated_detectability.unwrap_or(0.0))
        .collect();
    e.horvitz_thompson = Some(horvitz_thompson(&p, params.estimate.min_detectability));
    let p_real = cal.precision.as_ref().map(|prec| {
        let draws = field.precision.len().max(1) as f64;
        scores
            .iter()
            .map(|&s| {
                field
                    .precision
                    .iter()
                    .map(|c| prec.probability(c, s))
                    .sum::<f64>()
                    / draws
            })
            .collect()
    });
    (e, p_real)
}

/// Whether a zone touches the raster's data extent at all (by bounding box, then by
/// area inside it).
fn overlaps_data(layers: &Layers, zone: &Zone) -> bool {
    let (a, b, c, d) = layers.grid.bounds();
    let (za, zb, zc, zd) = zone.bbox();
    if zc < a || za > c || zd < b || zb > d {
        return false;
    }
    pixel_coverage(layers.grid, &polygons(zone)).is_ok_and(|cov| cov.in_grid_area_m2 > 0.0)
}

/// Runs the analysis.
///
/// # Errors
/// [`SiteError`] when every detection is outside the raster or no zone overlaps it.
pub fn analyse(
    layers: &Layers,
    detections: &[Item],
    zones: &[Zone],
    params: &SiteParams,
) -> Result<SiteAnalysis, SiteError> {
    let (mut dets, counts) = sample_detections(layers, detections, params);
    let outside = |d: &Item| {
        let (x, y) = d.footprint.centre();
        !layers.grid.holds(x, y)
    };
    if !detections.is_empty() && detections.iter().all(outside) {
        return Err(SiteError::AllOutside(detections.len()));
    }
    let per_zone = assign_to_zones(&mut dets, zones);
    let mut computed = compute_zones(layers, zones, &per_zone, &dets, params)?;
    let imaged = |r: &ZoneResult| r.layers.detectability.summary.is_some();
    if !zones.is_empty() && !computed.results.iter().any(imaged) {
        return Err(SiteError::NoZoneOverlaps(zones.len()));
    }
    let (a, b, c, d) = layers.grid.bounds();
    let whole = Zone {
        id: WHOLE_SITE_ID.into(),
        name: "whole site".into(),
        polygons: vec![vec![vec![(a, b), (c, b), (c, d), (a, d), (a, b)]]],
    };
    let site_cov = coverage(layers, &whole)?;
    // A site without zones is one zone of ground, with its own departure from the
    // curve; with zones, its row sums zones whose departures are their own and average
    // out, so it takes none.
    let whole = match zones.is_empty() {
        true => ZoneEffect::Own,
        false => ZoneEffect::None,
    };
    let used: Vec<&DetectionResult> = dets.iter().filter(|d| d.status == Status::Used).collect();
    let (mut site, site_evidence) = zone_result(
        layers,
        (WHOLE_SITE_ID, "whole site", whole),
        &site_cov,
        &used,
        params,
    )?;
    let rest = outside_zones(
        layers,
        &mut computed,
        (&site_cov, site_evidence),
        &used,
        params,
    )?;
    let Computed {
        mut results,
        evidence,
        outside,
        ..
    } = computed;
    let fitted =
        remaining(&evidence, &params.density).map_err(|e| SiteError::Remaining(e.to_string()))?;
    for (r, f) in results.iter_mut().zip(&fitted.zones) {
        r.estimate.remaining = Some(f.clone());
    }
    let rest = rest.map(|mut r| {
        r.estimate.remaining = fitted.zones.last().cloned();
        r
    });
    site.estimate.remaining = Some(site_total(
        &fitted,
        &evidence,
        crate::survey::calibrated::DRAW_SEED,
    ));
    let zones = ranked(results, params.rank_by);
    Ok(SiteAnalysis {
        site,
        zones,
        detections: dets,
        counts,
        zones_outside: outside,
        outside: rest,
        remaining_model: remaining_model(layers, params, &fitted, &evidence),
    })
}

/// Each used detection joined to the zones its centre lies in: the detections of
/// every zone, by index, and each detection's zone ids.
fn assign_to_zones(dets: &mut [DetectionResult], zones: &[Zone]) -> Vec<Vec<usize>> {
    let index = ZoneIndex::new(zones);
    let mut per_zone: Vec<Vec<usize>> = vec![Vec::new(); zones.len()];
    for (i, d) in dets.iter_mut().enumerate() {
        if d.status != Status::Used {
            continue;
        }
        let (x, y) = d.item.footprint.centre();
        for z in index.zones_at(x, y) {
            per_zone[z].push(i);
            d.zones.push(zones[z].id.clone());
        }
    }
    per_zone
}

/// The zones that overlap the data, each with its result, evidence and coverage, in
/// zone order; the names of those that do not.
struct Computed {
    results: Vec<ZoneResult>,
    evidence: Vec<ZoneEvidence>,
    covs: Vec<PixelCoverage>,
    outside: Vec<String>,
}

/// Computes every zone that overlaps the data. Zones are independent: computed in
/// parallel, then taken in their order (so the first zone that fails gives the error,
/// as one after the other would).
fn compute_zones(
    layers: &Layers,
    zones: &[Zone],
    per_zone: &[Vec<usize>],
    dets: &[DetectionResult],
    params: &SiteParams,
) -> Result<Computed, SiteError> {
    type One = Result<(ZoneResult, ZoneEvidence, PixelCoverage), SiteError>;
    let computed: Vec<Option<One>> = zones
        .par_iter()
        .zip(per_zone)
        .map(|(z, members)| {
            overlaps_data(layers, z).then(|| {
                let ds: Vec<&DetectionResult> = members.iter().map(|&i| &dets[i]).collect();
                let cov = coverage(layers, z)?;
                let (r, e) =
                    zone_result(layers, (&z.id, &z.name, ZoneEffect::Own), &cov, &ds, params)?;
                Ok((r, e, cov))
            })
        })
        .collect();
    let mut c = Computed {
        results: Vec::with_capacity(zones.len()),
        evidence: Vec::with_capacity(zones.len() + 1),
        covs: Vec::with_capacity(zones.len()),
        outside: Vec::new(),
    };
    for (z, r) in zones.iter().zip(computed) {
        match r {
            None => c.outside.push(z.name.clone()),
            Some(r) => {
                let (r, e, cov) = r?;
                c.results.push(r);
                c.evidence.push(e);
                c.covs.push(cov);
            }
        }
    }
    Ok(c)
}

/// The ground outside every zone: a row of its own (when it has any area), and a part
/// of the site's figure, its evidence last among the zones'. Without zones the whole
/// site's evidence stands in.
fn outside_zones(
    layers: &Layers,
    computed: &mut Computed,
    (site_cov, site_evidence): (&PixelCoverage, ZoneEvidence),
    used: &[&DetectionResult],
    params: &SiteParams,
) -> Result<Option<ZoneResult>, SiteError> {
    let covs: Vec<&PixelCoverage> = computed.covs.iter().collect();
    let rest_cov = outside_coverage(site_cov, &covs, layers.grid);
    if computed.results.is_empty() {
        computed.evidence.push(site_evidence);
        return Ok(None);
    }
    if rest_cov.area_m2 <= 1e-6 * site_cov.area_m2 {
        return Ok(None);
    }
    let ds: Vec<&DetectionResult> = used
        .iter()
        .copied()
        .filter(|d| d.zones.is_empty())
        .collect();
    let (r, e) = zone_result(
        layers,
        (OUTSIDE_ZONE_ID, "outside zones", ZoneEffect::Own),
        &rest_cov,
        &ds,
        params,
    )?;
    computed.evidence.push(e);
    Ok(Some(r))
}

/// The zones in clearance order (by `rank_by`), numbered from 1.
fn ranked(results: Vec<ZoneResult>, rank_by: RankBy) -> Vec<ZoneResult> {
    let figures: Vec<_> = results
        .iter()
        .filter_map(|r| r.estimate.remaining.clone())
        .collect();
    let order = rank(&figures, rank_by);
    // Moved into their places, not copied: each holds its draws.
    let mut slots: Vec<Option<ZoneResult>> = results.into_iter().map(Some).collect();
    let mut ranked: Vec<ZoneResult> = order.iter().filter_map(|&i| slots[i].take()).collect();
    for (k, r) in ranked.iter_mut().enumerate() {
        r.rank = k + 1;
    }
    ranked
}

/// How the figures of what remains were made: the calibration, the density fitted.
fn remaining_model(
    layers: &Layers,
    params: &SiteParams,
    fitted: &SiteRemaining,
    evidence: &[ZoneEvidence],
) -> RemainingModel {
    RemainingModel {
        calibration: match layers.field {
            Some(_) => params.calibration,
            None => CalibrationSource::MapAsIs,
        },
        detectability: if layers.field.is_some() {
            "calibrated"
        } else {
            "map"
        },
        density_source: fitted.source,
        density: fitted.density,
        density_mean_per_ha: fitted.density.mean_per_ha(),
        draws: fitted.draws,
        false_positives_modelled: layers
            .field
            .is_some_and(|f| f.calibration.precision.is_some()),
        rank_by: params.rank_by.name(),
        evidence: EvidenceRecord::of(evidence),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::items::grid_zones;
    use crate::model::RecallCurve;
    use ndarray::Array2;

    fn grid() -> Grid {
        Grid {
            width: 4,
            height: 2,
            geotransform: [0.0, 1.0, 0.0, 2.0, 0.0, -1.0],
            crs_wkt: String::new(),
            partial_px: None,
            metres_per_unit: 1.0,
        }
    }

    fn item(id: &str, class: &str, score: f64, x: f64, y: f64) -> Item {
        Item {
            id: id.into(),
            class: Some(class.into()),
            score: Some(score),
            footprint: Footprint::Point { x, y },
            feature: 1,
        }
    }

    #[test]
    fn detections_are_sampled_joined_and_zones_ranked() {
        // Left half well seen (0.9), right half poorly (0.1 and 0.5).
        let det =
            Array2::from_shape_vec((2, 4), vec![0.9f32, 0.9, 0.1, 0.1, 0.9, 0.9, 0.5, f32::NAN])
                .unwrap();
        let other = Array2::from_elem((2, 4), 0.7f32);
        let g = grid();
        let class = |name: &str| ObjectClass {
            name: name.into(),
            height_m: 0.02,
            curve: RecallCurve::PAPER,
        };
        let layers = Layers {
            grid: &g,
            classes: vec![
                ClassLayer {
                    class: class("A"),
                    detectability: det.view(),
                    fcover: None,
                },
                ClassLayer {
                    class: class("B"),
                    detectability: other.view(),
                    fcover: None,
                },
            ],
            reference: 0,
            hv: None,
            hv_around: None,
            field: None,
        };
        let zones = grid_zones((0.0, 0.0, 4.0, 2.0), 2.0);
        let dets = vec![
            item("1", "A", 0.9, 2.5, 1.5), // right zone, p = 0.1
            item("2", "B", 0.9, 0.5, 0.5), // left zone, class B: p = 0.7
            item("3", "X", 0.9, 0.5, 1.5), // unknown class: sampled on A, p = 0.9
            item("4", "A", 0.1, 2.5, 0.5), // below the score threshold
            item("5", "A", 0.9, 9.0, 9.0), // outside
        ];
        let params = SiteParams {
            min_score: 0.25,
            estimate: EstimateParams::default(),
            rank_by: RankBy::RemainingPerHa,
            density: Hyper::EmpiricalBayes(Default::default()),
            calibration: CalibrationSource::MapAsIs,
        };
        let a = analyse(&layers, &dets, &zones, &params).unwrap();
        assert_eq!(
            (
                a.counts.used,
                a.counts.below_min_score,
                a.counts.outside_raster
            ),
            (3, 1, 1)
        );
        assert_eq!(a.counts.unknown_classes.get("X"), Some(&1));
        assert_eq!(a.detections[1].detectability_centre, Some(0.7f32 as f64));
        assert_eq!(a.detections[0].zones, vec!["A2".to_string()]);
        // Right zone A2: D̄ over its 4 cells, the nodata one counted as unseen (0):
        // (0.1 + 0.1 + 0.5 + 0) / 4, one found at p = 0.1.
        let right = a.zones.iter().find(|z| z.id == "A2").unwrap();
        let d = (0.1f32 as f64 + 0.1f32 as f64 + 0.5f32 as f64) / 4.0;
        assert!((right.estimate.mean_detectability.unwrap() - d).abs() < 1e-9);
        assert_eq!(right.estimate.imaged_fraction, Some(0.75));
        assert!(
            (right.estimate.horvitz_thompson.expected_total - 1.0 / 0.1f32 as f64).abs() < 1e-6
        );
        assert!((right.estimate.per_area_expected_total.unwrap() - 1.0 / d).abs() < 1e-9);
        // The poorly seen zone with a find ranks first.
        assert_eq!(a.zones[0].id, "A2");
        assert_eq!(a.zones[0].rank, 1);
        assert_eq!(a.site.estimate.n_found, 3);
    }

    #[test]
    fn all_outside_and_no_overlap_are_errors() {
        let det = Array2::from_elem((2, 4), 0.5f32);
        let g = grid();
        let layers = Layers {
            grid: &g,
            classes: vec![ClassLayer {
                class: ObjectClass {
                    name: "A".into(),
                    height_m: 0.02,
                    curve: RecallCurve::PAPER,
                },
                detectability: det.view(),
                fcover: None,
            }],
            reference: 0,
            hv: None,
            hv_around: None,
            field: None,
        };
        let params = SiteParams {
            min_score: 0.25,
            estimate: EstimateParams::default(),
            rank_by: RankBy::RemainingPerHa,
            density: Hyper::EmpiricalBayes(Default::default()),
            calibration: CalibrationSource::MapAsIs,
        };
        let zones = grid_zones((0.0, 0.0, 4.0, 2.0), 2.0);
        let far = vec![item("1", "A", 0.9, 50.0, 50.0)];
        assert_eq!(
            analyse(&layers, &far, &zones, &params),
            Err(SiteError::AllOutside(1))
        );
        let away = grid_zones((100.0, 100.0, 104.0, 102.0), 2.0);
        assert_eq!(
            analyse(&layers, &[], &away, &params),
            Err(SiteError::NoZoneOverlaps(2))
        );
        // Empty detections are valid: zero found, every zone still gets its bound.
        let a = analyse(&layers, &[], &zones, &params).unwrap();
        assert!(a
            .zones
            .iter()
            .all(|z| z.estimate.n_found == 0 && z.estimate.upper_bound.unwrap().count == 4));
    }
}
