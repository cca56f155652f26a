//! Growth rates measured from two surveys of one site: the change of Hv (the cells'
//! 99th percentile of vegetation height) per day, per zone, over the cells that were
//! vegetated at the first survey. Under additive growth every vegetated pixel gains
//! `r·t`, so a vegetated cell's Hv gains the same; bare cells, which do not grow, are left
//! out so that they do not dilute the rate.

use ndarray::ArrayView2;
use serde::Serialize;

use super::zones::ZoneWeights;

/// One zone's measured growth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeasuredRate {
    /// Area-weighted mean change of Hv per day over the vegetated cells, metres per
    /// day; `None` when the zone has no cell vegetated at the first survey and valid at
    /// both.
    pub m_per_day: Option<f64>,
    /// Mean Hv at the first survey over those cells, metres.
    pub hv_earlier_m: Option<f64>,
    /// Mean Hv at the second survey over those cells, metres.
    pub hv_later_m: Option<f64>,
    /// Area of those cells in the zone, m².
    pub area_m2: f64,
}

/// Accumulates area-weighted Hv before and after.
#[derive(Default, Clone, Copy)]
struct Acc {
    w: f64,
    before: f64,
    after: f64,
}

impl Acc {
    fn rate(&self, days: f64) -> MeasuredRate {
        let ok = self.w > 0.0;
        MeasuredRate {
            m_per_day: ok.then(|| (self.after - self.before) / self.w / days),
            hv_earlier_m: ok.then(|| self.before / self.w),
            hv_later_m: ok.then(|| self.after / self.w),
            area_m2: self.w,
        }
    }
}

/// Each zone's rate and the site's (every cell, each of weight its full area
/// `cell_area_m2`), from Hv on the same cells `days` apart. Cells count when both are
/// valid and the first is above `vegetated_above_m`.
pub fn measured_rates(
    earlier: ArrayView2<f32>,
    later: ArrayView2<f32>,
    weights: &ZoneWeights,
    days: f64,
    vegetated_above_m: f64,
    cell_area_m2: f64,
) -> (Vec<MeasuredRate>, MeasuredRate) {
    let mut zones = vec![Acc::default(); weights.areas_m2.len()];
    let mut site = Acc::default();
    for ((r, c), &a) in earlier.indexed_iter() {
        let b = later[[r, c]];
        if !(a.is_finite() && b.is_finite() && a as f64 > vegetated_above_m) {
            continue;
        }
        let add = |acc: &mut Acc, w: f64| {
            acc.w += w;
            acc.before += w * a as f64;
            acc.after += w * b as f64;
        };
        add(&mut site, cell_area_m2);
        for &(z, w) in weights.of(r, c) {
            add(&mut zones[z as usize], w);
        }
    }
    (
        zones.iter().map(|z| z.rate(days)).collect(),
        site.rate(days),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::grid::Grid;
    use crate::survey::coverage::Polygon;
    use ndarray::Array2;

    #[test]
    fn rates_are_the_hv_change_of_vegetated_cells() {
        let grid = Grid::new(4, 2, [0.0, 1.0, 0.0, 2.0, 0.0, -1.0], String::new());
        // Left half: vegetated, grows 2 cm in 10 days; right half: bare, one cell nodata.
        let before = Array2::from_shape_fn((2, 4), |(r, c)| match (r, c) {
            (0, 3) => f32::NAN,
            (_, 0 | 1) => 0.05,
            _ => 0.004,
        });
        let after = before.mapv(|v| if v > 0.01 { v + 0.02 } else { v });
        let zones = vec![
            vec![Polygon::rect(0.0, 0.0, 4.0, 2.0)],
            vec![Polygon::rect(2.0, 0.0, 4.0, 2.0)],
        ];
        let w = ZoneWeights::new(&grid, &zones).unwrap();
        let (rates, site) = measured_rates(before.view(), after.view(), &w, 10.0, 0.01, 1.0);
        let r = rates[0].m_per_day.unwrap();
        assert!((r - 0.002).abs() < 1e-9, "{r}");
        assert_eq!(rates[0].area_m2, 4.0);
        assert!((rates[0].hv_earlier_m.unwrap() - 0.05).abs() < 1e-7);
        assert_eq!(rates[1].m_per_day, None);
        assert!((site.m_per_day.unwrap() - 0.002).abs() < 1e-9);
    }
}
