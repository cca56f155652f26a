//! Exact fractional pixel coverage of polygons over a north-up raster, and the
//! area-weighted statistics of a band over a zone (DOMAIN.md, "What was missed": the
//! zone's mean detectability D̄ is area-weighted; issue 3: "pixel coverage of the
//! polygon done properly, not just centre inside").
//!
//! Every pixel touched by a zone gets the area of (zone ∩ pixel square), in m². The zone
//! is clipped to each pixel row by Sutherland–Hodgman (each ring against the row strip,
//! a convex window), and the clipped rings are then integrated edge by edge across the
//! columns: the area of a closed ring inside column `[c, c + 1]` is `−∫ y dx` over the
//! ring's edges restricted to that column (Green's theorem), which is exact for straight
//! edges. Rings are oriented so that exteriors add and holes subtract, so holes and
//! multipolygons need no special case.

use ndarray::ArrayView2;
use serde::Serialize;

use crate::geometry::grid::Grid;
use crate::survey::describe::{describe_weighted, Summary};

mod scan;
#[cfg(test)]
mod tests;

use scan::{for_each_pixel, oriented_pixel_rings, ring_area};

/// One polygon in the raster's CRS: an exterior ring and any holes. Rings are lists of
/// `[x, y]` vertices, in either orientation, closed or not (a repeated first vertex is
/// harmless). A multipolygon is a slice of these; its parts must not overlap.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Polygon {
    /// The outer boundary.
    pub exterior: Vec<[f64; 2]>,
    /// Holes, each inside the exterior.
    pub holes: Vec<Vec<[f64; 2]>>,
}

impl Polygon {
    /// A polygon from its exterior ring and holes.
    pub fn new(exterior: Vec<[f64; 2]>, holes: Vec<Vec<[f64; 2]>>) -> Self {
        Polygon { exterior, holes }
    }

    /// The axis-aligned rectangle `[xmin, xmax] × [ymin, ymax]`.
    pub fn rect(xmin: f64, ymin: f64, xmax: f64, ymax: f64) -> Self {
        let ring = vec![[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]];
        Polygon::new(ring, Vec::new())
    }

    /// Area in CRS units squared (m²): |exterior| − Σ |hole|, by the shoelace formula.
    pub fn area_m2(&self) -> f64 {
        ring_area(&self.exterior).abs() - self.holes.iter().map(|h| ring_area(h).abs()).sum::<f64>()
    }
}

/// Why a coverage could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoverageError {
    /// A vertex has a NaN or infinite coordinate.
    #[error("polygon part {part}, ring {ring} (0 = exterior), vertex {vertex} is not finite")]
    NonFinite {
        /// Index of the polygon in the multipolygon.
        part: usize,
        /// Ring index: 0 the exterior, 1.. the holes.
        ring: usize,
        /// Vertex index in the ring.
        vertex: usize,
    },
    /// The grid is rotated, or its pixel size is zero or not finite.
    #[error(
        "grid geotransform {geotransform:?} is not north-up with a finite, non-zero pixel size"
    )]
    Grid {
        /// The offending geotransform.
        geotransform: [f64; 6],
    },
}

/// The part of a zone inside one pixel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PixelWeight {
    /// Pixel row (0 at the top).
    pub row: usize,
    /// Pixel column (0 at the left).
    pub col: usize,
    /// Area of (zone ∩ pixel square), m²; in `(0, pixel area]`.
    pub area_m2: f64,
}

/// The pixels a zone covers, with the area covered in each.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PixelCoverage {
    /// Covered pixels, row by row, left to right.
    pub weights: Vec<PixelWeight>,
    /// The zone's whole area, m² (also the part outside the grid).
    pub area_m2: f64,
    /// The zone's area inside the grid, m²: the sum of the weights.
    pub in_grid_area_m2: f64,
}

/// Area-weighted statistics of one band over one zone.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneRasterStats {
    /// Weighted mean, std, p05, p95 of the valid pixels; `None` when the zone covers no
    /// valid pixel.
    pub summary: Option<Summary>,
    /// The zone's whole area, m².
    pub area_m2: f64,
    /// Area of the zone on valid (non-NaN) pixels, m².
    pub valid_area_m2: f64,
    /// `valid_area_m2 / area_m2`; `None` for a zone of zero area.
    pub valid_fraction: Option<f64>,
}

/// The pixels of `grid` covered by the multipolygon `parts`, each with its covered area.
///
/// Pixels outside the grid are not listed; the weights sum to the zone's area inside the
/// grid. Weights below 1e-12 of a pixel are dropped, and each is capped at one pixel
/// (parts that overlap are not unioned).
///
/// # Errors
/// [`CoverageError::NonFinite`] for a NaN or infinite vertex, [`CoverageError::Grid`] for
/// a rotated or degenerate grid.
///
/// # Runtime
/// O(R·V + P): each of the R pixel rows the zone spans clips all V vertices to the row
/// strip, then every pixel of the zone's bounding box in that row (P in all, clamped to
/// the grid) is visited once. A zone of 10⁶ pixels with a few hundred vertices takes
/// milliseconds. Memory: one row of the bounding box plus the weights.
pub fn pixel_coverage(grid: &Grid, parts: &[Polygon]) -> Result<PixelCoverage, CoverageError> {
    let g = grid.geotransform;
    let ok = g.iter().all(|v| v.is_finite()) && g[1] != 0.0 && g[5] != 0.0;
    if !ok || g[2] != 0.0 || g[4] != 0.0 {
        return Err(CoverageError::Grid { geotransform: g });
    }
    let pixel_area_m2 = (g[1] * g[5]).abs() * grid.metres_per_unit.powi(2);
    let rings = oriented_pixel_rings(grid, parts)?;
    let area_px: f64 = rings.iter().map(|r| ring_area(r)).sum();
    let mut weights = Vec::new();
    for_each_pixel(grid, &rings, |row, col, a| {
        weights.push(PixelWeight {
            row,
            col,
            area_m2: a * pixel_area_m2,
        })
    });
    let in_grid_area_m2 = weights.iter().map(|w| w.area_m2).sum();
    Ok(PixelCoverage {
        weights,
        area_m2: area_px * pixel_area_m2,
        in_grid_area_m2,
    })
}

/// Area-weighted statistics of `band` (rows × cols, NaN = nodata) over a coverage.
/// Pixels outside the band's shape count as nodata.
///
/// # Runtime
/// O(P log P) for the P covered pixels (the sort behind the percentiles).
pub fn raster_stats(band: ArrayView2<f32>, coverage: &PixelCoverage) -> ZoneRasterStats {
    let pairs: Vec<(f32, f64)> = coverage
        .weights
        .iter()
        .filter_map(|w| {
            let v = *band.get((w.row, w.col))?;
            v.is_finite().then_some((v, w.area_m2))
        })
        .collect();
    let valid_area_m2: f64 = pairs.iter().map(|p| p.1).sum();
    let area_m2 = coverage.area_m2;
    ZoneRasterStats {
        summary: describe_weighted(&pairs),
        area_m2,
        valid_area_m2,
        valid_fraction: (area_m2 > 0.0).then(|| valid_area_m2 / area_m2),
    }
}

/// The mean of `band` (0–1 detectability, NaN = nodata) over the zone's *whole* area,
/// every part without a value (outside the grid, nodata, masked) counted as 0: ground
/// that was not imaged is ground where nothing could be seen (issue 10, item 1).
/// `None` for a zone of zero area.
///
/// # Runtime
/// O(P) for the P covered pixels.
pub fn area_mean(band: ArrayView2<f32>, coverage: &PixelCoverage) -> Option<f64> {
    if coverage.area_m2.is_nan() || coverage.area_m2 <= 0.0 {
        return None;
    }
    let sum: f64 = coverage
        .weights
        .iter()
        .filter_map(|w| {
            let v = *band.get((w.row, w.col))?;
            v.is_finite().then_some(v as f64 * w.area_m2)
        })
        .sum();
    Some((sum / coverage.area_m2).clamp(0.0, 1.0))
}

/// [`pixel_coverage`] then [`raster_stats`]: the zone statistics of one band. To
/// summarise several bands over one zone, compute the coverage once instead.
///
/// # Errors
/// As [`pixel_coverage`].
pub fn zone_stats(
    grid: &Grid,
    band: ArrayView2<f32>,
    parts: &[Polygon],
) -> Result<ZoneRasterStats, CoverageError> {
    Ok(raster_stats(band, &pixel_coverage(grid, parts)?))
}
