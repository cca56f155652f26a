//! What a forecast computes per cell: one detectability per *entry* (a scenario, an
//! object class and a day), each from one threshold on today's vegetation height
//! ([`super::growth`]), all counted in one pass over the cell's pixels
//! ([`super::counts`]).
//!
//! The reference class is forecast for every day up to the horizon, so that the day its
//! zone mean falls below the flying threshold is found to the day; the other classes
//! only on the days asked for. Entries on the days asked for are the raster's bands.
//! A forecast may hold several growth rates (*groups*: two surveys give each zone its
//! own); every cell is counted against the thresholds of its own group.

use ndarray::ArrayView2;
use rayon::prelude::*;
use serde::Serialize;

use super::counts::Thresholds;
use super::growth::{Growth, Scenario};
use crate::model::ObjectClass;
use crate::terrain::cells::{min_valid_pixels, valid_pixels, CellRule};
use crate::units::cm_label;

/// One figure per cell: a scenario, a class and a day.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Entry {
    /// 0: growth from today; 1: growth after the cut (`--cut-to`).
    pub scenario: usize,
    /// Index in [`ForecastPlan::classes`].
    pub class: usize,
    /// Days from today.
    pub day: u32,
    /// Whether the entry is a band of the forecast raster (a day asked for).
    pub in_raster: bool,
}

/// A validated forecast: classes, days, scenarios and the thresholds of every group.
#[derive(Debug, Clone)]
pub struct ForecastPlan {
    /// The object classes (height and recall curve each).
    pub classes: Vec<ObjectClass>,
    /// Index of the reference class (zone series, flying day).
    pub reference: usize,
    /// Days asked for, ascending, 0 (today) first.
    pub days: Vec<u32>,
    /// Pixels at or below this `veg` (metres) do not grow.
    pub vegetated_above_m: f64,
    /// The cut scenario's height (metres), if any.
    pub cut_to_m: Option<f64>,
    /// Growth of each group (group 0 is the site's).
    pub groups: Vec<Growth>,
    /// Every entry, scenario by scenario, class by class, day by day.
    pub entries: Vec<Entry>,
    /// Thresholds of every entry, per group.
    thresholds: Vec<Thresholds>,
}

impl ForecastPlan {
    /// A plan for these classes (`reference` among them), days (any order, 0 added),
    /// growth groups, bare-ground height and optional cut.
    pub fn new(
        classes: Vec<ObjectClass>,
        reference: usize,
        days: &[u32],
        groups: Vec<Growth>,
        vegetated_above_m: f64,
        cut_to_m: Option<f64>,
    ) -> Self {
        let mut asked: Vec<u32> = std::iter::once(0).chain(days.iter().copied()).collect();
        asked.sort_unstable();
        asked.dedup();
        let horizon = *asked.last().unwrap_or(&0);
        let n_scenarios = 1 + cut_to_m.is_some() as usize;
        let mut entries = Vec::new();
        for scenario in 0..n_scenarios {
            for class in 0..classes.len() {
                let days: Vec<u32> = match class == reference {
                    true => (0..=horizon).collect(),
                    false => asked.clone(),
                };
                entries.extend(days.into_iter().map(|day| Entry {
                    scenario,
                    class,
                    day,
                    in_raster: asked.binary_search(&day).is_ok(),
                }));
            }
        }
        let thresholds = groups
            .iter()
            .map(|&growth| {
                let t: Vec<f64> = entries
                    .iter()
                    .map(|e| {
                        let sc = Scenario {
                            growth,
                            vegetated_above_m,
                            cut_to_m: (e.scenario == 1).then_some(cut_to_m).flatten(),
                        };
                        sc.threshold(classes[e.class].height_m, e.day as f64)
                    })
                    .collect();
                Thresholds::new(&t)
            })
            .collect();
        ForecastPlan {
            classes,
            reference,
            days: asked,
            vegetated_above_m,
            cut_to_m,
            groups,
            entries,
            thresholds,
        }
    }

    /// Index of the entry for (scenario, class, day), if it is computed.
    pub fn entry(&self, scenario: usize, class: usize, day: u32) -> Option<usize> {
        // Entries are made in (scenario, class, day) order.
        self.entries
            .binary_search_by_key(&(scenario, class, day), |e| (e.scenario, e.class, e.day))
            .ok()
    }

    /// Indices of the entries that are raster bands, in band order.
    pub fn raster_entries(&self) -> Vec<usize> {
        (0..self.entries.len())
            .filter(|&i| self.entries[i].in_raster)
            .collect()
    }

    /// The band name of an entry: `detectability_<H>cm_d<N>`, or
    /// `detectability_<H>cm_cut<C>cm_d<N>` after the cut.
    pub fn band_name(&self, entry: &Entry) -> String {
        let h = cm_label(self.classes[entry.class].height_m);
        match (entry.scenario, self.cut_to_m) {
            (1, Some(c)) => format!("detectability_{h}_cut{}_d{}", cm_label(c), entry.day),
            _ => format!("detectability_{h}_d{}", entry.day),
        }
    }

    /// Detectability of every entry for every cell of a tile of vegetation height
    /// (`veg`, its top-left pixel starting a cell), cell rows in parallel: for each
    /// cell, row by row, `(cell row, cell column, detectability per entry per group)`
    /// with NaN for a cell without enough valid pixels. `groups(cell_row, cell_col)`
    /// gives the groups a cell is counted for (tile-relative indices; a cell on the
    /// border of zones of different rates is counted at each), in the order of the
    /// result.
    pub fn tile_cells(
        &self,
        veg: ArrayView2<f32>,
        rule: &CellRule,
        groups: &(dyn Fn(usize, usize) -> Vec<usize> + Sync),
    ) -> Vec<(usize, usize, Vec<Vec<f32>>)> {
        let b = rule.block_px;
        let need = min_valid_pixels(rule);
        let (rows, cols) = (veg.nrows().div_ceil(b), veg.ncols().div_ceil(b));
        let n = self.entries.len();
        (0..rows * cols)
            .into_par_iter()
            .map_init(
                || (Vec::new(), Vec::new(), Vec::new()),
                |(buf, hist, counts), i| {
                    let (r, c) = (i / cols, i % cols);
                    let rows_px = veg.slice(ndarray::s![r * b..((r + 1) * b).min(veg.nrows()), ..]);
                    valid_pixels(rows_px, (c * b, ((c + 1) * b).min(veg.ncols())), buf);
                    let gs = groups(r, c);
                    if buf.len() < need {
                        return (r, c, vec![vec![f32::NAN; n]; gs.len()]);
                    }
                    let total = buf.len() as f64;
                    let dets = gs
                        .iter()
                        .map(|&g| {
                            let g = g.min(self.thresholds.len() - 1);
                            self.thresholds[g].count_above(buf, hist, counts);
                            self.entries
                                .iter()
                                .zip(counts.iter())
                                .map(|(e, &k)| {
                                    let cover = (100.0 * k as f64 / total) as f32;
                                    self.classes[e.class].curve.recall_cell(cover)
                                })
                                .collect()
                        })
                        .collect();
                    (r, c, dets)
                },
            )
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RecallModel;
    use crate::terrain::cells::cell_row;
    use ndarray::Array2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn plan(cut: Option<f64>) -> ForecastPlan {
        let classes = RecallModel::paper_at_heights(&[0.02, 0.06]).classes;
        ForecastPlan::new(
            classes,
            0,
            &[14, 3],
            vec![Growth::Additive { m_per_day: 0.004 }],
            0.01,
            cut,
        )
    }

    #[test]
    fn entries_cover_every_day_of_the_reference_class() {
        let p = plan(Some(0.03));
        assert_eq!(p.days, vec![0, 3, 14]);
        // Reference: days 0..=14 (15); the other class: 3 days; two scenarios.
        assert_eq!(p.entries.len(), 2 * (15 + 3));
        let bands: Vec<String> = p
            .raster_entries()
            .iter()
            .map(|&i| p.band_name(&p.entries[i]))
            .collect();
        assert_eq!(bands.len(), 2 * 2 * 3);
        assert_eq!(bands[0], "detectability_2cm_d0");
        assert_eq!(bands[5], "detectability_6cm_d14");
        assert_eq!(bands[6], "detectability_2cm_cut3cm_d0");
        assert!(p.entry(0, 1, 7).is_none());
        assert!(p.entry(0, 0, 7).is_some());
    }

    /// Day 0 of the growth scenario is the detectability map's own cell computation,
    /// bit for bit; later days match growing the pixels directly.
    #[test]
    fn cells_match_the_map_today_and_direct_growth_later() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let veg = Array2::from_shape_fn((10, 23), |_| {
            if rng.random::<f64>() < 0.15 {
                f32::NAN
            } else {
                rng.random::<f32>() * 0.09 - 0.01
            }
        });
        let p = plan(Some(0.03));
        let rule = CellRule {
            block_px: 5,
            quantile: 0.99,
            min_valid_frac: 0.5,
            heights_m: p.classes.iter().map(|c| c.height_m).collect(),
        };
        let cells = p.tile_cells(veg.view(), &rule, &|_, _| vec![0]);
        assert_eq!(cells.len(), 2 * 5);
        let growth = p.groups[0];
        for (r, c, dets) in &cells {
            assert_eq!(dets.len(), 1);
            let det = &dets[0];
            let today = cell_row(veg.slice(ndarray::s![r * 5..(r + 1) * 5, ..]), &rule);
            for k in 0..2 {
                let want = p.classes[k].curve.recall_cell(today.fcover_pct[k][*c]);
                let got = det[p.entry(0, k, 0).unwrap()];
                assert_eq!(got.to_bits(), want.to_bits(), "cell {r},{c} class {k}");
            }
            let px: Vec<f64> = (r * 5..(r + 1) * 5)
                .flat_map(|y| (c * 5..((c + 1) * 5).min(23)).map(move |x| (y, x)))
                .map(|(y, x)| veg[[y, x]] as f64)
                .filter(|v| !v.is_nan())
                .collect();
            if px.len() < 13 {
                assert!(det.iter().all(|d| d.is_nan()));
                continue;
            }
            for (i, e) in p.entries.iter().enumerate() {
                let sc = Scenario {
                    growth,
                    vegetated_above_m: 0.01,
                    cut_to_m: (e.scenario == 1).then_some(0.03),
                };
                let ho = p.classes[e.class].height_m;
                let above = px
                    .iter()
                    .filter(|&&v| sc.grown(v, e.day as f64) > ho)
                    .count();
                let cover = (100.0 * above as f64 / px.len() as f64) as f32;
                let want = p.classes[e.class].curve.recall_cell(cover);
                assert_eq!(det[i].to_bits(), want.to_bits(), "{e:?}");
            }
        }
    }
}
