//! Zone means of a forecast, gathered while the cells stream past: each cell's
//! detectability is added to the zones it lies in, weighted by the area of the zone in
//! it. A zone's mean is over its imaged ground (the cells with a value), as the report's
//! detectability statistics are ([`crate::survey::coverage::raster_stats`]): a forecast
//! says how well the next flight would see the vegetation that was measured, and the
//! share of the zone that was measured is given beside it.

use serde::Serialize;

use crate::geometry::grid::Grid;
use crate::survey::coverage::{pixel_coverage, CoverageError, Polygon};

/// The zones each cell of a cell grid lies in, with the area of each in it.
#[derive(Debug, Clone)]
pub struct ZoneWeights {
    /// Cell columns of the grid.
    width: usize,
    /// For cell `i` (row-major), its entries are `items[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<usize>,
    /// `(zone, area m²)`.
    items: Vec<(u32, f64)>,
    /// Each zone's whole area, m².
    pub areas_m2: Vec<f64>,
}

impl ZoneWeights {
    /// The weights of `zones` (each a multipolygon in the grid's CRS) over `grid`.
    ///
    /// # Errors
    /// As [`pixel_coverage`], with the index of the zone.
    pub fn new(grid: &Grid, zones: &[Vec<Polygon>]) -> Result<Self, (usize, CoverageError)> {
        let mut triples: Vec<(usize, u32, f64)> = Vec::new();
        let mut areas_m2 = Vec::with_capacity(zones.len());
        for (z, parts) in zones.iter().enumerate() {
            let cov = pixel_coverage(grid, parts).map_err(|e| (z, e))?;
            areas_m2.push(cov.area_m2);
            triples.extend(
                cov.weights
                    .iter()
                    .map(|w| (w.row * grid.width + w.col, z as u32, w.area_m2)),
            );
        }
        triples.sort_by_key(|t| (t.0, t.1));
        let n = grid.width * grid.height;
        let mut offsets = vec![0; n + 1];
        for t in &triples {
            offsets[t.0 + 1] += 1;
        }
        for i in 0..n {
            offsets[i + 1] += offsets[i];
        }
        Ok(ZoneWeights {
            width: grid.width,
            offsets,
            items: triples.into_iter().map(|t| (t.1, t.2)).collect(),
            areas_m2,
        })
    }

    /// The zones of cell (`row`, `col`) with their areas in it.
    pub fn of(&self, row: usize, col: usize) -> &[(u32, f64)] {
        let i = row * self.width + col;
        match self.offsets.get(i..i + 2) {
            Some(&[a, b]) => &self.items[a..b],
            _ => &[],
        }
    }

    /// The zone among the first `among` holding most of cell (`row`, `col`), if any
    /// (the first of them on a tie).
    pub fn main_zone(&self, row: usize, col: usize, among: usize) -> Option<usize> {
        self.of(row, col)
            .iter()
            .filter(|&&(z, _)| (z as usize) < among)
            .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
            .map(|&(z, _)| z as usize)
    }
}

/// Running sums of each zone's area-weighted values, one per entry.
#[derive(Debug, Clone)]
pub struct ZoneSums {
    entries: usize,
    /// `zones × entries` sums of area × value.
    sums: Vec<f64>,
    /// Area of each zone on cells with a value, m².
    imaged_m2: Vec<f64>,
}

/// One zone's means.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneMeans {
    /// Mean of each entry over the zone's imaged ground, 0–1; `None` when none of it
    /// was imaged.
    pub means: Vec<Option<f64>>,
    /// Share of the zone's area on cells with a value, 0–1.
    pub imaged_fraction: Option<f64>,
}

impl ZoneSums {
    /// Empty sums for `zones` zones of `entries` values each.
    pub fn new(zones: usize, entries: usize) -> Self {
        ZoneSums {
            entries,
            sums: vec![0.0; zones * entries],
            imaged_m2: vec![0.0; zones],
        }
    }

    /// Adds a cell's values (NaN: no value) to the zones in `weights`.
    pub fn add(&mut self, weights: &[(u32, f64)], values: &[f32]) {
        for &(z, area) in weights {
            let z = z as usize;
            if values.first().is_some_and(|v| v.is_finite()) {
                self.imaged_m2[z] += area;
            }
            let row = &mut self.sums[z * self.entries..(z + 1) * self.entries];
            for (s, &v) in row.iter_mut().zip(values) {
                if v.is_finite() {
                    *s += v as f64 * area;
                }
            }
        }
    }

    /// Adds a cell's values (NaN: no value) to zone `z` alone, for `area_m2` of it.
    pub fn add_to(&mut self, z: usize, area_m2: f64, values: &[f32]) {
        self.add(&[(z as u32, area_m2)], values);
    }

    /// Zone `z`'s means; `area_m2` is its whole area (for the imaged share).
    pub fn means(&self, z: usize, area_m2: f64) -> ZoneMeans {
        let imaged = self.imaged_m2[z];
        let row = &self.sums[z * self.entries..(z + 1) * self.entries];
        ZoneMeans {
            means: row
                .iter()
                .map(|s| (imaged > 0.0).then(|| (s / imaged).clamp(0.0, 1.0)))
                .collect(),
            imaged_fraction: (area_m2.is_finite() && area_m2 > 0.0)
                .then(|| (imaged / area_m2).clamp(0.0, 1.0)),
        }
    }
}

/// The first day of a daily series (`series[d]` is day `d`) whose value is below
/// `threshold`; `None` when none is within the series.
pub fn first_day_below(series: &[Option<f64>], threshold: f64) -> Option<u32> {
    series
        .iter()
        .position(|v| v.is_some_and(|v| v < threshold))
        .map(|d| d as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::survey::coverage::raster_stats;
    use ndarray::Array2;

    #[test]
    fn streamed_means_are_the_reports_imaged_means() {
        // 6 × 4 cells of 0.5 m with a nodata cell; two zones, one partly off the grid.
        let grid = Grid::new(6, 4, [0.0, 0.5, 0.0, 2.0, 0.0, -0.5], String::new());
        let values = Array2::from_shape_fn((4, 6), |(r, c)| match (r, c) {
            (1, 2) => f32::NAN,
            _ => 0.1 + 0.03 * (r * 6 + c) as f32,
        });
        let zones = vec![
            vec![Polygon::rect(0.2, 0.3, 1.7, 1.9)],
            vec![Polygon::new(
                vec![[2.1, -0.5], [4.0, -0.5], [4.0, 1.2], [2.1, 1.0]],
                vec![],
            )],
        ];
        let w = ZoneWeights::new(&grid, &zones).unwrap();
        let mut sums = ZoneSums::new(2, 2);
        for r in 0..4 {
            for c in 0..6 {
                let v = values[[r, c]];
                sums.add(w.of(r, c), &[v, 1.0 - v]);
            }
        }
        for (z, parts) in zones.iter().enumerate() {
            let cov = pixel_coverage(&grid, parts).unwrap();
            let m = sums.means(z, w.areas_m2[z]);
            let stats = raster_stats(values.view(), &cov);
            let want = stats.summary.unwrap().mean;
            assert!((m.means[0].unwrap() - want).abs() < 1e-12, "zone {z}");
            let complement = values.mapv(|v| 1.0 - v);
            let want = raster_stats(complement.view(), &cov).summary.unwrap().mean;
            assert!((m.means[1].unwrap() - want).abs() < 1e-12, "zone {z}");
            let imaged = m.imaged_fraction.unwrap();
            assert!(
                (imaged - stats.valid_fraction.unwrap()).abs() < 1e-12,
                "zone {z}"
            );
        }
        // The second zone is partly off the grid: not all of it imaged.
        assert!(sums.means(1, w.areas_m2[1]).imaged_fraction.unwrap() < 0.9);
        assert_eq!(w.main_zone(0, 5, 2), None);
        assert_eq!(w.main_zone(3, 5, 2), Some(1));
        assert_eq!(w.main_zone(3, 5, 1), None);
        assert_eq!(w.main_zone(1, 1, 2), Some(0));
    }

    #[test]
    fn flying_day_is_the_first_below() {
        let s = [Some(0.9), Some(0.85), None, Some(0.79), Some(0.7)];
        assert_eq!(first_day_below(&s, 0.8), Some(3));
        assert_eq!(first_day_below(&s, 0.5), None);
        assert_eq!(first_day_below(&s, 0.95), Some(0));
    }
}
