//! Growth measured from two surveys of one site: Hv of both on the later survey's cell
//! grid, their misregistration checked by cross-correlation, and each zone's rate
//! ([`crate::forecast::rates`]).

use std::path::Path;

use crate::error::{refuse, Context, Error, Result};
use crate::forecast::growth::{Growth, MAX_ADDITIVE_M_PER_DAY};
use crate::forecast::plan::ForecastPlan;
use crate::forecast::rates::{fit_rate, measured_rates, MeasuredRate, RateFit};
use crate::forecast::registration::{misregistration, Shift};
use crate::forecast::zones::{ZoneSums, ZoneWeights};
use crate::geometry::grid::Grid;
use crate::geometry::items::Zone;
use crate::io::raster::DsmReader;
use crate::io::vector::spatial_ref;
use crate::model::ObjectClass;
use crate::survey::coverage::Polygon;
use crate::terrain::{self, DetectabilityParams};
use crate::text::some_of;
use ndarray::Array2;
use serde::Serialize;

use super::sink::ForecastSink;
use crate::progress::Progress;
use crate::terrain::job::check_heights;

/// Where the forecast's growth comes from.
#[derive(Debug, Clone, Serialize)]
pub struct GrowthSource {
    /// Growth of each group; group 0 is the site's.
    pub groups: Vec<Growth>,
    /// Each zone's group (empty: every zone is in group 0).
    pub zone_group: Vec<usize>,
    /// The growth as shown.
    pub label: String,
    /// The measurement, with --earlier.
    pub measured: Option<Measured>,
}

/// What two surveys measured of one zone.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ZoneMeasure {
    /// The rate fitted to the change of mean detectability.
    pub fit: RateFit,
    /// Mean detectability of the reference class at the first survey.
    pub detectability_earlier: Option<f64>,
    /// The same at the second survey.
    pub detectability_later: Option<f64>,
    /// The change of Hv over the cells vegetated at the first survey.
    pub hv_change: MeasuredRate,
}

/// What two surveys measured.
#[derive(Debug, Clone, Serialize)]
pub struct Measured {
    /// The earlier DSM's file name.
    pub earlier: String,
    /// Days between the surveys.
    pub between_days: f64,
    /// The later survey's shift against the earlier one, metres east and south; `None`
    /// when it could not be measured.
    pub shift_m: Option<(f64, f64)>,
    /// The cross-correlation's result, in cells.
    pub registration: Option<Shift>,
    /// Each zone's measurement.
    pub zones: Vec<ZoneMeasure>,
    /// The site's.
    pub site: ZoneMeasure,
    /// The site's rate used, metres per day.
    pub site_m_per_day: f64,
}

impl GrowthSource {
    /// One rate given on the command line.
    pub fn given(growth: Growth) -> Self {
        GrowthSource {
            groups: vec![growth],
            zone_group: vec![],
            label: growth.to_string(),
            measured: None,
        }
    }
}

/// The two surveys and how to read them.
pub struct Surveys<'a> {
    /// The earlier DSM.
    pub earlier: &'a Path,
    /// The later (today's) DSM.
    pub later: &'a Path,
    /// Band of both.
    pub band: usize,
    /// The unit of both DSMs' heights, when `--z-unit` gives it.
    pub z_unit: Option<crate::units::ZUnit>,
    /// The method's parameters.
    pub params: &'a DetectabilityParams,
    /// Days between the surveys (> 0).
    pub between_days: f64,
    /// Bare-ground height, metres.
    pub vegetated_above_m: f64,
    /// The reference class (its detectability is what the rate is fitted to).
    pub reference: &'a ObjectClass,
}

/// One counting pass over a DSM: its pixel and cell grids, the zones' weights on its
/// cells, their sums for `plan`'s entries, and Hv per cell.
struct Pass {
    dsm_grid: Grid,
    cells: Grid,
    weights: ZoneWeights,
    sums: ZoneSums,
    hv: Array2<f32>,
}

fn count_pass(
    dsm: &Path,
    (band, z_unit): (usize, Option<crate::units::ZUnit>),
    params: &DetectabilityParams,
    plan: &ForecastPlan,
    parts: &[Vec<Polygon>],
) -> Result<Pass> {
    let mut reader = DsmReader::open_as(dsm, band, z_unit)?;
    let dsm_grid = reader.grid().clone();
    let tplan = params
        .plan(dsm_grid.pixel_size_m())
        .map_err(|e| Error::Refused(format!("{}: {e}", dsm.display())))?;
    let cells = dsm_grid.coarsen(tplan.rule.block_px);
    let weights = ZoneWeights::new(&cells, parts)
        .map_err(|(z, e)| Error::Refused(format!("zone {}: {e}", z + 1)))?;
    let mut sink = ForecastSink::counting(plan, &tplan.rule, &cells, &weights);
    let tile = tplan.default_tile_cells();
    let stats = terrain::run(&mut reader, &mut sink, &tplan, tile, &mut |_, _| {})?;
    let unit = reader.vertical_unit().to_string();
    check_heights(dsm, &unit, z_unit, &stats, &dsm_grid)?;
    let (sums, hv) = sink.into_counts();
    Ok(Pass {
        hv: hv.context("Hv of a counting pass")?,
        dsm_grid,
        sums,
        cells,
        weights,
    })
}

/// The earlier Hv moved onto the later cell grid: the two grids must share their CRS
/// and cell size and have origins a whole number of cells apart.
fn on_later_grid(
    s: &Surveys,
    (eg, hv): (&Grid, &Array2<f32>),
    lg: &Grid,
    (earlier_dsm, later_dsm): (&Grid, &Grid),
) -> Result<Array2<f32>> {
    let (e, l) = (s.earlier.display(), s.later.display());
    let se = spatial_ref(&eg.crs_wkt, &format!("{e}: CRS"))?;
    let sl = spatial_ref(&lg.crs_wkt, &format!("{l}: CRS"))?;
    if se != sl {
        refuse!("--earlier {e} is not in the CRS of {l}; reproject it onto the later survey's grid (gdalwarp -t_srs …) or check that both are of the same site");
    }
    let (ge, gl) = (eg.geotransform, lg.geotransform);
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs();
    let fix = {
        let (a, b, c, d) = later_dsm.bounds();
        let px = later_dsm.pixel_size();
        format!("gdalwarp -te {a} {b} {c} {d} -tr {px} {px} -r bilinear {e} earlier_on_later.tif")
    };
    let (pe, pl) = (earlier_dsm.geotransform, later_dsm.geotransform);
    if !(same(pe[1], pl[1]) && same(pe[5], pl[5])) {
        refuse!("--earlier {e}: its pixels ({} m) are not those of {l} ({} m), and vegetation height depends on the pixel size (a coarser DSM smooths the canopy); resample it onto the later survey's pixel grid first, e.g. {fix}", pe[1].abs(), pl[1].abs());
    }
    if !(same(ge[1], gl[1]) && same(ge[5], gl[5])) || ge[2] != 0.0 || ge[4] != 0.0 {
        refuse!("--earlier {e}: its cells ({} m) are not those of {l} ({} m); resample it onto the later survey's pixel grid first, e.g. {fix}", ge[1].abs(), gl[1].abs());
    }
    let ox = (ge[0] - gl[0]) / gl[1];
    let oy = (ge[3] - gl[3]) / gl[5];
    if (ox - ox.round()).abs() > 0.05 || (oy - oy.round()).abs() > 0.05 {
        refuse!("--earlier {e}: its cell grid is offset from that of {l} by ({ox:.2}, {oy:.2}) cells, not a whole number; resample it onto the later survey's grid first, e.g. {fix}");
    }
    let (ox, oy) = (ox.round() as i64, oy.round() as i64);
    let out = Array2::from_shape_fn((lg.height, lg.width), |(r, c)| {
        let (er, ec) = (r as i64 - oy, c as i64 - ox);
        if er < 0 || ec < 0 {
            return f32::NAN;
        }
        hv.get((er as usize, ec as usize))
            .copied()
            .unwrap_or(f32::NAN)
    });
    Ok(out)
}

/// Shifts searched for misregistration, cells each way.
const MAX_SHIFT_CELLS: usize = 3;

/// Steps of growth the first survey's forecast is counted at, to fit the rate.
const FIT_STEPS: u32 = 400;

/// The two surveys' Hv on the later cell grid, counted for the rate's fit.
struct Compared {
    earlier: Pass,
    later: Pass,
    /// The earlier Hv on the later grid.
    ehv: Array2<f32>,
    /// The misregistration found.
    registration: Option<Shift>,
    /// Growth per fitting step, metres.
    step: f64,
    /// The largest growth the fit looks at, metres.
    span: f64,
}

/// Measures each zone's growth from the two surveys: the rate with which the first
/// survey's forecast of the reference class reaches the second survey's mean
/// detectability ([`fit_rate`]). `parts` are the zones' polygons, the site last.
///
/// # Errors
/// Surveys of other sites, CRS or grids; misregistration beyond a cell; a reference
/// class whose detectability growth cannot change.
pub fn measure(
    s: &Surveys,
    (parts, zones): (&[Vec<Polygon>], &[Zone]),
    progress: &mut dyn Progress,
    warnings: &mut Vec<String>,
) -> Result<GrowthSource> {
    progress.note(&format!(
        "measuring growth from {} to {}",
        s.earlier.display(),
        s.later.display()
    ));
    let c = compare(s, parts, warnings)?;
    let cell = c.later.cells.pixel_size_m();
    let (hv_rates, hv_site) = measured_rates(
        c.ehv.view(),
        c.later.hv.view(),
        &c.later.weights,
        s.between_days,
        s.vegetated_above_m,
        cell * cell,
    );
    let measure_zone = |z: usize, hv_change: MeasuredRate| {
        let e = c.earlier.sums.means(z, c.earlier.weights.areas_m2[z]).means;
        let l = c.later.sums.means(z, c.later.weights.areas_m2[z]).means[0];
        ZoneMeasure {
            fit: fit_rate(&e, l, c.step, s.between_days),
            detectability_earlier: e[0],
            detectability_later: l,
            hv_change,
        }
    };
    let site = measure_zone(zones.len(), hv_site);
    let measures: Vec<ZoneMeasure> = (0..zones.len())
        .map(|z| measure_zone(z, hv_rates[z]))
        .collect();
    let site_rate = match site.fit {
        RateFit::Fitted { m_per_day } | RateFit::AtLeast { m_per_day } => m_per_day,
        RateFit::NoLoss => 0.0,
        RateFit::Undetermined => refuse!(
            "the site's detectability of {} does not change with growth in either survey (no vegetation near the object's height, or no valid cell in common): the surveys cannot measure a rate; give --growth",
            s.reference.name
        ),
    };
    let (groups, zone_group) = zone_groups(s, (zones, &measures), site_rate, c.span, warnings);
    let name = |p: &Path| {
        p.file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned())
    };
    Ok(GrowthSource {
        label: format!(
            "measured per zone from {} ({} days earlier); site {:.3} cm/day",
            name(s.earlier),
            s.between_days,
            site_rate * 100.0
        ),
        groups,
        zone_group,
        measured: Some(Measured {
            earlier: name(s.earlier),
            between_days: s.between_days,
            shift_m: c
                .registration
                .map(|r| (r.dx_cells * cell, r.dy_cells * cell)),
            registration: c.registration,
            zones: measures,
            site,
            site_m_per_day: site_rate,
        }),
    })
}

/// Counts both surveys, moves the earlier Hv onto the later grid and checks their
/// overlap and registration.
fn compare(s: &Surveys, parts: &[Vec<Polygon>], warnings: &mut Vec<String>) -> Result<Compared> {
    let class = s.reference.clone();
    let (h, v0) = (class.height_m, s.vegetated_above_m);
    let span = (h - v0).min(MAX_ADDITIVE_M_PER_DAY * s.between_days);
    if span <= 0.0 {
        refuse!(
            "the reference class {} is {} m high, not above --vegetated-above {v0} m: growth cannot change its detectability, so the surveys cannot measure it; give --growth, or a lower --vegetated-above",
            class.name,
            h
        );
    }
    let step = span / FIT_STEPS as f64;
    let none = Growth::Additive { m_per_day: 0.0 };
    let today = ForecastPlan::new(vec![class.clone()], 0, &[], vec![none], v0, None);
    let stepped = ForecastPlan::new(
        vec![class],
        0,
        &[FIT_STEPS],
        vec![Growth::Additive { m_per_day: step }],
        v0,
        None,
    );
    let earlier = count_pass(s.earlier, (s.band, s.z_unit), s.params, &stepped, parts)?;
    let later = count_pass(s.later, (s.band, s.z_unit), s.params, &today, parts)?;
    let ehv = on_later_grid(
        s,
        (&earlier.cells, &earlier.hv),
        &later.cells,
        (&earlier.dsm_grid, &later.dsm_grid),
    )?;
    check_overlap(s, &ehv, &later.hv, warnings)?;
    let registration = check_registration(s, &ehv, &later, warnings)?;
    Ok(Compared {
        earlier,
        later,
        ehv,
        registration,
        step,
        span,
    })
}

/// Refuses surveys with no valid cell in common; warns when they share little.
fn check_overlap(
    s: &Surveys,
    ehv: &Array2<f32>,
    lhv: &Array2<f32>,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let both = ehv
        .iter()
        .zip(lhv)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .count();
    let later_valid = lhv.iter().filter(|v| v.is_finite()).count();
    if both == 0 {
        refuse!(
            "--earlier {} and {} have no valid cell in common: are they surveys of the same site?",
            s.earlier.display(),
            s.later.display()
        );
    }
    if (both as f64) < 0.25 * later_valid as f64 {
        warnings.push(format!(
            "the earlier survey covers only {:.0} % of this one's valid cells; rates rest on that part",
            100.0 * both as f64 / later_valid.max(1) as f64
        ));
    }
    Ok(())
}

/// The surveys' misregistration by cross-correlation of their Hv: refused beyond a
/// cell, warned about when it cannot be checked well.
fn check_registration(
    s: &Surveys,
    ehv: &Array2<f32>,
    later: &Pass,
    warnings: &mut Vec<String>,
) -> Result<Option<Shift>> {
    let cell = later.cells.pixel_size_m();
    let registration = misregistration(ehv.view(), later.hv.view(), MAX_SHIFT_CELLS);
    match &registration {
        Some(r) if r.magnitude_cells() > 1.0 => refuse!(
            "the surveys are misregistered: {} is shifted {}{:.2} m east and {:.2} m south of --earlier {} (more than one {cell} m cell; correlation {:.2}); co-register them first, e.g. on ground control points",
            s.later.display(),
            // At the edge of the search, the shift may be larger still.
            if r.dx_cells.abs().max(r.dy_cells.abs()) >= MAX_SHIFT_CELLS as f64 - 0.5 { "at least " } else { "" },
            r.dx_cells * cell,
            r.dy_cells * cell,
            s.earlier.display(),
            r.peak_correlation
        ),
        Some(r) if r.peak_correlation < 0.3 => warnings.push(format!(
            "misregistration could not be checked well: the two Hv maps correlate at most {:.2}",
            r.peak_correlation
        )),
        Some(_) => {}
        None => warnings.push("misregistration could not be checked: the two Hv maps have too few cells in common or no variation".into()),
    }
    Ok(registration)
}

/// Each zone's growth group from its measure (group 0 is the site's rate), with
/// warnings naming the zones whose rate is none, a bound or not measurable.
fn zone_groups(
    s: &Surveys,
    (zones, measures): (&[Zone], &[ZoneMeasure]),
    site_rate: f64,
    span: f64,
    warnings: &mut Vec<String>,
) -> (Vec<Growth>, Vec<usize>) {
    let mut groups = vec![Growth::Additive {
        m_per_day: site_rate,
    }];
    let mut zone_group = Vec::with_capacity(zones.len());
    let (mut fell, mut beyond, mut undetermined) = (Vec::new(), Vec::new(), Vec::new());
    for (zone, m) in zones.iter().zip(measures) {
        let rate = match m.fit {
            RateFit::Fitted { m_per_day } => Some(m_per_day),
            RateFit::AtLeast { m_per_day } => {
                beyond.push(zone.name.clone());
                Some(m_per_day)
            }
            RateFit::NoLoss => {
                fell.push(zone.name.clone());
                Some(0.0)
            }
            RateFit::Undetermined => {
                undetermined.push(zone.name.clone());
                None
            }
        };
        match rate {
            Some(r) => {
                groups.push(Growth::Additive { m_per_day: r });
                zone_group.push(groups.len() - 1);
            }
            None => zone_group.push(0),
        }
    }
    if !fell.is_empty() {
        warnings.push(format!(
            "detectability did not fall between the surveys (vegetation cut, grazed or not growing) in {}; those zones are forecast with no growth",
            some_of(&fell, 3, ", ")
        ));
    }
    if !beyond.is_empty() {
        warnings.push(format!(
            "detectability fell further than growth of {:.2} cm/day explains in {}: their rate is a lower bound, check the surveys' dates and registration",
            span / s.between_days * 100.0,
            some_of(&beyond, 3, ", ")
        ));
    }
    if !undetermined.is_empty() {
        warnings.push(format!(
            "growth does not change the detectability of {} in {} (no vegetation near its height there); they are forecast at the site's rate",
            s.reference.name,
            some_of(&undetermined, 3, ", ")
        ));
    }
    (groups, zone_group)
}
