//! Growth rates measured from two surveys of one site, per zone.
//!
//! The rate used is the one with which the forecast, made from the first survey,
//! reproduces the second survey's mean detectability of the reference class after the
//! days between them ([`fit_rate`]): it is fitted to what the forecast predicts, so the
//! growth of the DSM's vegetation is measured as the high-pass sees it (a tuft grown
//! among grown tufts gains less above its smoothed surroundings than it grew).
//! The change of Hv (the cells' 99th percentile of vegetation height) over the cells
//! vegetated at the first survey is reported beside it ([`measured_rates`]).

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

/// What the two surveys say of one zone's additive growth.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "fit", rename_all = "snake_case")]
pub enum RateFit {
    /// The rate, metres per day, with which the first survey's forecast reaches the
    /// second's mean detectability.
    Fitted {
        /// Metres per day.
        m_per_day: f64,
    },
    /// Detectability did not fall (or rose: vegetation cut or grazed): no growth.
    NoLoss,
    /// Detectability fell below what any growth within the fitted range gives: at least
    /// this rate.
    AtLeast {
        /// Metres per day.
        m_per_day: f64,
    },
    /// The zone's detectability does not depend on growth (no vegetation near the
    /// object's height), or a survey did not image it.
    Undetermined,
}

/// Fits a zone's rate: `forecast[k]` is the mean detectability the first survey's
/// forecast gives after growth `k · step_m` (non-increasing in `k`), `later` the second
/// survey's, `days` apart. Between two steps the rate is interpolated linearly.
pub fn fit_rate(forecast: &[Option<f64>], later: Option<f64>, step_m: f64, days: f64) -> RateFit {
    let (Some(later), Some(Some(first))) = (later, forecast.first()) else {
        return RateFit::Undetermined;
    };
    let last = forecast.iter().rev().find_map(|v| *v).unwrap_or(*first);
    // A change smaller than this (probability) is no change.
    const FLAT: f64 = 1e-4;
    if first - last < FLAT {
        return RateFit::Undetermined;
    }
    if later >= *first {
        return RateFit::NoLoss;
    }
    let rate = |k: f64| k * step_m / days;
    let mut prev = (0usize, *first);
    for (k, v) in forecast.iter().enumerate().skip(1) {
        let Some(v) = *v else { continue };
        if v <= later {
            let span = prev.1 - v;
            let frac = if span > 0.0 {
                (prev.1 - later) / span
            } else {
                1.0
            };
            let k = prev.0 as f64 + frac * (k - prev.0) as f64;
            return RateFit::Fitted { m_per_day: rate(k) };
        }
        prev = (k, v);
    }
    RateFit::AtLeast {
        m_per_day: rate((forecast.len() - 1) as f64),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::grid::Grid;
    use crate::survey::coverage::Polygon;
    use ndarray::Array2;

    #[test]
    fn fitted_rates_invert_the_forecast() {
        // D̄ falls by 0.01 per 1 mm step: 0.9, 0.89, … 0.80.
        let f: Vec<Option<f64>> = (0..=10).map(|k| Some(0.9 - 0.01 * k as f64)).collect();
        match fit_rate(&f, Some(0.855), 0.001, 10.0) {
            RateFit::Fitted { m_per_day } => assert!((m_per_day - 0.00045).abs() < 1e-9),
            other => panic!("{other:?}"),
        }
        assert_eq!(fit_rate(&f, Some(0.95), 0.001, 10.0), RateFit::NoLoss);
        assert_eq!(
            fit_rate(&f, Some(0.5), 0.001, 10.0),
            RateFit::AtLeast { m_per_day: 0.001 }
        );
        let flat = vec![Some(0.99); 11];
        assert_eq!(
            fit_rate(&flat, Some(0.5), 0.001, 10.0),
            RateFit::Undetermined
        );
        assert_eq!(fit_rate(&f, None, 0.001, 10.0), RateFit::Undetermined);
    }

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
