//! Growth measured from two surveys of one site: Hv of both on the later survey's cell
//! grid, their misregistration checked by cross-correlation, and each zone's rate
//! ([`clearsight::forecast::rates`]).

use std::path::Path;

use anyhow::bail;
use clearsight::forecast::growth::{Growth, MAX_ADDITIVE_M_PER_DAY};
use clearsight::forecast::rates::{measured_rates, MeasuredRate};
use clearsight::forecast::registration::{misregistration, Shift};
use clearsight::forecast::zones::ZoneWeights;
use clearsight::geometry::grid::Grid;
use clearsight::geometry::items::Zone;
use clearsight::io::raster::DsmReader;
use clearsight::io::vector::spatial_ref;
use clearsight::terrain::{self, CellSink, DetectabilityParams};
use ndarray::{s, Array2};
use serde::Serialize;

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
    /// Each zone's rate.
    pub zones: Vec<MeasuredRate>,
    /// The site's rate.
    pub site: MeasuredRate,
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
    /// The method's parameters.
    pub params: &'a DetectabilityParams,
    /// Days between the surveys (> 0).
    pub between_days: f64,
    /// Bare-ground height, metres.
    pub vegetated_above_m: f64,
}

/// Collects Hv (band 0) of a run into one array.
struct HvSink(Array2<f32>);

impl CellSink for HvSink {
    fn write_cells(
        &mut self,
        row0: usize,
        col0: usize,
        bands: &[Array2<f32>],
    ) -> clearsight::Result<()> {
        let b = &bands[0];
        self.0
            .slice_mut(s![row0..row0 + b.nrows(), col0..col0 + b.ncols()])
            .assign(b);
        Ok(())
    }
}

/// Hv per cell of a DSM, with its pixel and cell grids.
fn hv_map(
    dsm: &Path,
    band: usize,
    params: &DetectabilityParams,
) -> anyhow::Result<(Grid, Grid, Array2<f32>)> {
    let mut reader = DsmReader::open(dsm, band)?;
    let grid = reader.grid().clone();
    let plan = params
        .plan(grid.pixel_size_m())
        .map_err(|e| anyhow::anyhow!("{}: {e}", dsm.display()))?;
    let cells = grid.coarsen(plan.rule.block_px);
    let mut sink = HvSink(Array2::from_elem((cells.height, cells.width), f32::NAN));
    terrain::run(
        &mut reader,
        &mut sink,
        &plan,
        plan.default_tile_cells(),
        &mut |_, _| {},
    )?;
    Ok((grid, cells, sink.0))
}

/// The earlier Hv moved onto the later cell grid: the two grids must share their CRS
/// and cell size and have origins a whole number of cells apart.
fn on_later_grid(
    s: &Surveys,
    (eg, hv): (&Grid, &Array2<f32>),
    lg: &Grid,
    later_dsm: &Grid,
) -> anyhow::Result<Array2<f32>> {
    let (e, l) = (s.earlier.display(), s.later.display());
    let se = spatial_ref(&eg.crs_wkt, &format!("{e}: CRS"))?;
    let sl = spatial_ref(&lg.crs_wkt, &format!("{l}: CRS"))?;
    if se != sl {
        bail!("--earlier {e} is not in the CRS of {l}; reproject it onto the later survey's grid (gdalwarp -t_srs …) or check that both are of the same site");
    }
    let (ge, gl) = (eg.geotransform, lg.geotransform);
    let same = |a: f64, b: f64| (a - b).abs() <= 1e-6 * b.abs();
    let fix = {
        let (a, b, c, d) = later_dsm.bounds();
        let px = later_dsm.pixel_size();
        format!("gdalwarp -te {a} {b} {c} {d} -tr {px} {px} -r bilinear {e} earlier_on_later.tif")
    };
    if !(same(ge[1], gl[1]) && same(ge[5], gl[5])) || ge[2] != 0.0 || ge[4] != 0.0 {
        bail!("--earlier {e}: its cells ({} m) are not those of {l} ({} m); resample it onto the later survey's pixel grid first, e.g. {fix}", ge[1].abs(), gl[1].abs());
    }
    let ox = (ge[0] - gl[0]) / gl[1];
    let oy = (ge[3] - gl[3]) / gl[5];
    if (ox - ox.round()).abs() > 0.05 || (oy - oy.round()).abs() > 0.05 {
        bail!("--earlier {e}: its cell grid is offset from that of {l} by ({ox:.2}, {oy:.2}) cells, not a whole number; resample it onto the later survey's grid first, e.g. {fix}");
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

/// Measures each zone's growth from the two surveys.
///
/// # Errors
/// Surveys of other sites, CRS or grids; misregistration beyond a cell.
pub fn measure(
    s: &Surveys,
    weights: &ZoneWeights,
    zones: &[Zone],
    quiet: bool,
    warnings: &mut Vec<String>,
) -> anyhow::Result<GrowthSource> {
    if !quiet {
        eprintln!(
            "measuring growth from {} to {}",
            s.earlier.display(),
            s.later.display()
        );
    }
    let (_, eg, ehv) = hv_map(s.earlier, s.band, s.params)?;
    let (later_dsm, lg, lhv) = hv_map(s.later, s.band, s.params)?;
    let earlier = on_later_grid(s, (&eg, &ehv), &lg, &later_dsm)?;
    let both = earlier
        .iter()
        .zip(&lhv)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .count();
    let later_valid = lhv.iter().filter(|v| v.is_finite()).count();
    if both == 0 {
        bail!(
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
    let cell = lg.pixel_size_m();
    let registration = misregistration(earlier.view(), lhv.view(), 3);
    match &registration {
        Some(r) if r.magnitude_cells() > 1.0 => bail!(
            "the surveys are misregistered: {} is shifted {:.2} m east and {:.2} m south of --earlier {} (more than one {cell} m cell; correlation {:.2}); co-register them first, e.g. on ground control points",
            s.later.display(),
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
    let (rates, site) = measured_rates(
        earlier.view(),
        lhv.view(),
        weights,
        s.between_days,
        s.vegetated_above_m,
        cell * cell,
    );
    let rate = |m: &MeasuredRate| {
        m.m_per_day
            .unwrap_or(0.0)
            .clamp(0.0, MAX_ADDITIVE_M_PER_DAY)
    };
    let Some(site_rate) = site.m_per_day else {
        bail!(
            "no cell is vegetated (Hv above --vegetated-above {} m) in --earlier {} and valid in both: there is no growth to measure; give --growth instead",
            s.vegetated_above_m,
            s.earlier.display()
        );
    };
    let mut groups = vec![Growth::Additive {
        m_per_day: rate(&site),
    }];
    let mut zone_group = Vec::with_capacity(zones.len());
    let (mut fell, mut fast) = (Vec::new(), Vec::new());
    for (z, zone) in zones.iter().enumerate() {
        let m = &rates[z];
        match m.m_per_day {
            Some(r) => {
                if r < 0.0 {
                    fell.push(zone.name.clone());
                }
                if r > MAX_ADDITIVE_M_PER_DAY {
                    fast.push(zone.name.clone());
                }
                groups.push(Growth::Additive { m_per_day: rate(m) });
                zone_group.push(groups.len() - 1);
            }
            None => zone_group.push(0),
        }
    }
    if site_rate < 0.0 || !fell.is_empty() {
        warnings.push(format!(
            "vegetation fell between the surveys (cut or grazed?) in {}; those zones are forecast with no growth",
            super::outputs::first_few(&fell, if site_rate < 0.0 { "the site" } else { "" })
        ));
    }
    if !fast.is_empty() {
        warnings.push(format!(
            "a measured rate above {} cm/day in {} was capped: check the surveys' registration and dates",
            MAX_ADDITIVE_M_PER_DAY * 100.0,
            super::outputs::first_few(&fast, "")
        ));
    }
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
            shift_m: registration.map(|r| (r.dx_cells * cell, r.dy_cells * cell)),
            registration,
            zones: rates,
            site,
        }),
    })
}
