//! How many ground metres one unit of a raster's CRS is at the site, so that σ, cells,
//! areas and distances are ground metres whatever the CRS (issue 12, "units that are
//! never silently wrong").
//!
//! The scale is measured, not looked up: two points a short step apart at the raster's
//! centre (east and north) are taken to longitude/latitude by PROJ, and their distance
//! on the WGS84 ellipsoid (meridional and prime-vertical radii of curvature at that
//! latitude, exact to first order over a short step) is divided by the step. A CRS in
//! feet gives about 0.3048, Web Mercator cos φ (0.64 at 50.5° N), a UTM zone 1/k, from
//! 1.0004 on its central meridian to 0.999 at its edges.
//!
//! Rule: a CRS in metres whose scale at the site is within [`NEAR_ONE`] of 1 is taken as
//! ground metres (UTM and national grids, by the convention GIS users expect); any other
//! is corrected by the measured scale when it is the same, to [`UNIFORM`], in both
//! directions and at every corner of the raster; otherwise (a large Web Mercator raster
//! spanning latitudes, a non-conformal projection) the raster is refused with the
//! `gdalwarp` fix.

use gdal::spatial_ref::{CoordTransform, SpatialRef};

use crate::error::{Error, Result};
use crate::geometry::grid::Grid;

/// A metre-based CRS within this relative distance of scale 1 is taken as ground metres.
pub const NEAR_ONE: f64 = 0.005;
/// The largest relative spread of the scale (across directions and the raster's corners)
/// that one correction factor may cover.
pub const UNIFORM: f64 = 0.005;

/// WGS84 semi-major axis, metres.
const A: f64 = 6_378_137.0;
/// WGS84 first eccentricity squared.
const E2: f64 = 6.694_379_990_141_3e-3;

/// The measured scale of a grid's CRS at the site.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundScale {
    /// Ground metres per CRS unit, as the analysis uses it (1 for metre CRSs near 1).
    pub metres_per_unit: f64,
    /// The scale measured at the centre, east and north averaged.
    pub measured: f64,
    /// Whether a correction was applied.
    pub corrected: bool,
}

/// Ground metres of a small step (dλ, dφ in degrees) at latitude φ (degrees).
fn ground_step(lat_deg: f64, dlon_deg: f64, dlat_deg: f64) -> f64 {
    let phi = lat_deg.to_radians();
    let w = (1.0 - E2 * phi.sin().powi(2)).sqrt();
    let m = A * (1.0 - E2) / (w * w * w); // meridional radius
    let n = A / w; // prime vertical radius
    let dy = m * dlat_deg.to_radians();
    let dx = n * phi.cos() * dlon_deg.to_radians();
    dx.hypot(dy)
}

/// The scale (ground metres per CRS unit) at CRS point (x, y) east and north, over a
/// step of `step` CRS units.
fn scale_at(ct: &CoordTransform, x: f64, y: f64, step: f64) -> Option<(f64, f64)> {
    let mut xs = [x, x + step, x];
    let mut ys = [y, y, y + step];
    ct.transform_coords(&mut xs, &mut ys, &mut []).ok()?;
    // Traditional GIS order: x = longitude, y = latitude.
    let east = ground_step(ys[0], xs[1] - xs[0], ys[1] - ys[0]) / step;
    let north = ground_step(ys[0], xs[2] - xs[0], ys[2] - ys[0]) / step;
    (east.is_finite() && north.is_finite() && east > 0.0 && north > 0.0).then_some((east, north))
}

/// Measures the ground scale of `grid` in CRS `srs` (projected), and decides it.
///
/// # Errors
/// [`Error::Crs`] when PROJ cannot take the raster's points to longitude/latitude, or
/// [`Error::NonUniformScale`] when one factor cannot stand for the whole raster.
pub fn ground_scale(path: &std::path::Path, srs: &SpatialRef, grid: &Grid) -> Result<GroundScale> {
    let crs_err = |message: String| Error::Crs {
        what: path.display().to_string(),
        message,
    };
    let mut geo = SpatialRef::from_epsg(4326).map_err(|e| crs_err(e.to_string()))?;
    geo.set_axis_mapping_strategy(gdal::spatial_ref::AxisMappingStrategy::TraditionalGisOrder);
    let ct = CoordTransform::new(srs, &geo).map_err(|e| {
        crs_err(format!(
            "cannot take its coordinates to longitude/latitude: {e}"
        ))
    })?;
    let (w, h) = grid.extent_px();
    let step = grid.pixel_size().abs().max(1e-9) * 10.0;
    let at = |c: f64, r: f64| {
        let (x, y) = grid.to_world(c, r);
        scale_at(&ct, x, y, step)
    };
    let (ce, cn) = at(0.5 * w, 0.5 * h).ok_or_else(|| {
        crs_err("PROJ cannot take the raster's centre to longitude/latitude".into())
    })?;
    let measured = 0.5 * (ce + cn);
    let linear = srs.linear_units();
    let metric = (linear - 1.0).abs() < 1e-9;
    if metric && (measured - 1.0).abs() <= NEAR_ONE {
        return Ok(GroundScale {
            metres_per_unit: 1.0,
            measured,
            corrected: false,
        });
    }
    let mut lo = ce.min(cn);
    let mut hi = ce.max(cn);
    for (c, r) in [(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)] {
        if let Some((e, n)) = at(c, r) {
            lo = lo.min(e).min(n);
            hi = hi.max(e).max(n);
        }
    }
    if hi / lo - 1.0 > UNIFORM {
        let (mut xs, mut ys) = {
            let (x, y) = grid.to_world(0.5 * w, 0.5 * h);
            ([x], [y])
        };
        let centre = ct
            .transform_coords(&mut xs, &mut ys, &mut [])
            .ok()
            .map(|()| (xs[0], ys[0]));
        return Err(Error::NonUniformScale {
            path: path.to_path_buf(),
            crs: srs.name().unwrap_or_else(|| "unnamed".into()),
            lo,
            hi,
            fix: crate::error::reproject_fix(path, centre),
        });
    }
    Ok(GroundScale {
        metres_per_unit: measured,
        measured,
        corrected: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_degree_on_the_ellipsoid() {
        // One degree of latitude at the equator is 110 574 m, at the pole 111 694 m; one
        // of longitude at the equator 111 320 m (WGS84).
        assert!((ground_step(0.0, 0.0, 1.0) / 110_574.0 - 1.0).abs() < 2e-4);
        assert!((ground_step(89.999, 0.0, 1.0) / 111_694.0 - 1.0).abs() < 2e-4);
        assert!((ground_step(0.0, 1.0, 0.0) / 111_320.0 - 1.0).abs() < 2e-4);
    }

    fn grid(epsg: u32, x0: f64, y0: f64, pixel: f64, n: usize) -> (SpatialRef, Grid) {
        let mut srs = SpatialRef::from_epsg(epsg).unwrap();
        srs.set_axis_mapping_strategy(gdal::spatial_ref::AxisMappingStrategy::TraditionalGisOrder);
        let wkt = srs.to_wkt().unwrap();
        (srs, Grid::new(n, n, [x0, pixel, 0.0, y0, 0.0, -pixel], wkt))
    }

    #[test]
    fn utm_is_metres_web_mercator_is_cos_latitude_feet_are_feet() {
        let p = std::path::Path::new("t.tif");
        // UTM 36N on its central meridian: a grid metre is 1 / 0.9996 ground metres,
        // taken as a metre.
        let (s, g) = grid(32636, 500_000.0, 5_600_000.0, 0.01, 1000);
        let u = ground_scale(p, &s, &g).unwrap();
        assert_eq!((u.metres_per_unit, u.corrected), (1.0, false));
        assert!((u.measured - 1.0 / 0.9996).abs() < 2e-5, "{}", u.measured);
        // Web Mercator at 50.5° N (y ≈ 6 535 000): scale cos 50.5° ≈ 0.636.
        let (s, g) = grid(3857, 3_500_000.0, 6_535_000.0, 0.02, 2000);
        let m = ground_scale(p, &s, &g).unwrap();
        assert!(m.corrected);
        let lat =
            (2.0 * (6_535_000.0f64 / A).exp().atan() - std::f64::consts::FRAC_PI_2).to_degrees();
        // Web Mercator is spherical on the ellipsoid: ground metres per unit are
        // N cos φ / a east and M cos φ / a north (it is not conformal there); the
        // analysis takes their mean.
        let phi = lat.to_radians();
        let w2 = 1.0 - E2 * phi.sin().powi(2);
        let east = phi.cos() / w2.sqrt();
        let north = (1.0 - E2) * phi.cos() / w2.powf(1.5);
        let want = 0.5 * (east + north);
        assert!(
            (m.metres_per_unit - want).abs() < 1e-4,
            "{} vs {want} at {lat}°",
            m.metres_per_unit
        );
        // A State Plane CRS in US survey feet: about 0.3048 ground metres per unit.
        let (s, g) = grid(2263, 1_000_000.0, 200_000.0, 0.1, 500);
        let f = ground_scale(p, &s, &g).unwrap();
        assert!(
            f.corrected && (f.metres_per_unit / 0.304_800_609_6 - 1.0).abs() < 1e-3,
            "{}",
            f.metres_per_unit
        );
        // A Web Mercator raster spanning many degrees of latitude: refused.
        let (s, g) = grid(3857, 3_500_000.0, 7_000_000.0, 100.0, 10_000);
        assert!(matches!(
            ground_scale(p, &s, &g),
            Err(Error::NonUniformScale { .. })
        ));
    }
}
