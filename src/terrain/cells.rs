//! Per-cell statistics of vegetation height: Hv (a high quantile) and foliar cover
//! Fcover(Ho) (paper §2.3, DOMAIN.md).
//!
//! A cell is a block of `b × b` pixels counted from the raster's top-left corner; cells
//! at the right and bottom edge may be partial. A cell is nodata when fewer than
//! `min_valid_frac · b²` of its pixels are valid (so a partial edge cell must still hold
//! that share of a full cell).

use ndarray::ArrayView2;
use rayon::prelude::*;

use super::window::row_slice;
use crate::timings::{time, Stage};

/// How cells are summarised.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRule {
    /// Cell side in pixels (`b`).
    pub block_px: usize,
    /// Quantile of `veg` taken as Hv, in 0–1 (0.99 by default).
    pub quantile: f64,
    /// Least share of a full cell's `b²` pixels that must be valid, in 0–1.
    pub min_valid_frac: f64,
    /// Object heights Ho in metres, one Fcover per height.
    pub heights_m: Vec<f64>,
}

/// Statistics of one row of cells; NaN marks a nodata cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRow {
    /// Hv per cell, metres.
    pub hv_m: Vec<f32>,
    /// Fcover per object height (outer) and cell (inner), percent 0–100.
    pub fcover_pct: Vec<Vec<f32>>,
}

/// The quantile `q` of `values` by linear interpolation between order statistics
/// (Hyndman–Fan type 7, numpy's default), in `f32::total_cmp` order. Reorders
/// `values`; `None` when empty.
pub fn quantile_type7(values: &mut [f32], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let (lo, frac) = type7_rank(values.len(), q);
    Some(order_statistics(values, lo, frac))
}

/// The `f32` `t` with `v > t ⇔ (v as f64) > h` for every `f32` `v`: `h` rounded down to
/// an `f32`. Comparing in `f32` keeps the count of pixels above `h` exact and cheap.
pub fn above_threshold(h: f64) -> f32 {
    let t = h as f32;
    if (t as f64) <= h {
        t
    } else if t > 0.0 {
        f32::from_bits(t.to_bits() - 1)
    } else if t == 0.0 {
        -f32::from_bits(1)
    } else {
        f32::from_bits(t.to_bits() + 1)
    }
}

/// Least number of valid pixels a cell needs: `min_valid_frac · b²`, at least one.
pub fn min_valid_pixels(rule: &CellRule) -> usize {
    let b = rule.block_px;
    (rule.min_valid_frac * (b * b) as f64).ceil().max(1.0) as usize
}

/// The valid (not NaN) pixels of columns `cols.0..cols.1` of `veg`, row by row, into
/// `buf` (cleared first).
pub fn valid_pixels(veg: ArrayView2<f32>, cols: (usize, usize), buf: &mut Vec<f32>) {
    buf.clear();
    for row in veg.rows() {
        let part = row.slice(ndarray::s![cols.0..cols.1]);
        match part.as_slice() {
            Some(p) => buf.extend(p.iter().filter(|v| !v.is_nan())),
            None => buf.extend(part.iter().filter(|v| !v.is_nan())),
        }
    }
}

/// Summarises one row of cells. `veg` holds the cell row's pixel rows (at most
/// `block_px`, fewer at the bottom edge), full raster width, NaN for nodata.
pub fn cell_row(veg: ArrayView2<f32>, rule: &CellRule) -> CellRow {
    let b = rule.block_px;
    let n_cells = veg.ncols().div_ceil(b);
    let need = min_valid_pixels(rule);
    let thresholds: Vec<f32> = rule.heights_m.iter().map(|&h| above_threshold(h)).collect();
    let per_cell: Vec<(f32, Vec<f32>)> = (0..n_cells)
        .into_par_iter()
        .map_init(Vec::new, |buf: &mut Vec<f32>, c| {
            let cell = veg.slice(ndarray::s![.., c * b..((c + 1) * b).min(veg.ncols())]);
            // Valid pixels and those above each height, counted along the rows (NaN
            // is above nothing).
            let (valid, above) = time(Stage::Cover, || counts_above(cell, &thresholds));
            let nodata = (f32::NAN, vec![f32::NAN; rule.heights_m.len()]);
            if valid < need {
                return nodata;
            }
            let n = valid as f64;
            let cover = above
                .iter()
                .map(|&k| (100.0 * k as f64 / n) as f32)
                .collect();
            let hv = time(Stage::Quantile, || {
                cell_quantile(cell, valid, rule.quantile, buf).map_or(f32::NAN, |q| q as f32)
            });
            (hv, cover)
        })
        .collect();
    let mut out = CellRow {
        hv_m: Vec::with_capacity(n_cells),
        fcover_pct: vec![Vec::with_capacity(n_cells); rule.heights_m.len()],
    };
    for (hv, cover) in per_cell {
        out.hv_m.push(hv);
        for (band, c) in out.fcover_pct.iter_mut().zip(cover) {
            band.push(c);
        }
    }
    out
}

/// The valid pixels of `cell` and, per threshold, those above it.
fn counts_above(cell: ArrayView2<f32>, thresholds: &[f32]) -> (usize, Vec<usize>) {
    let mut valid = 0;
    let mut above = vec![0; thresholds.len()];
    for row in cell.rows() {
        let row = row_slice(row);
        // Folds of 0/1 rather than filters, so that the loops vectorise.
        valid += row.iter().fold(0u32, |a, v| a + u32::from(!v.is_nan())) as usize;
        for (k, &t) in above.iter_mut().zip(thresholds) {
            *k += row.iter().fold(0u32, |a, &v| a + u32::from(v > t)) as usize;
        }
    }
    (valid, above)
}

/// Every how many pixels of a row [`cell_quantile`] samples.
const SAMPLE_STEP: usize = 8;

/// [`quantile_type7`] of the `valid` valid pixels of `cell`, without ordering them all.
///
/// The type-7 quantile needs the order statistics at ranks `lo` and `lo + 1`. A sample
/// of every [`SAMPLE_STEP`]th pixel gives a height `t` that, with a margin, has more
/// than the `valid − lo` pixels the ranks need at or above it; only the pixels at or
/// above `t` are then copied and ordered. They are the top ones in the total order, so
/// the two order statistics, and hence the result, are those of all the pixels, bit for
/// bit. When the sample's `t` leaves too few, all valid pixels are ordered.
fn cell_quantile(cell: ArrayView2<f32>, valid: usize, q: f64, buf: &mut Vec<f32>) -> Option<f64> {
    if valid == 0 {
        return None;
    }
    let (lo, frac) = type7_rank(valid, q);
    let wanted = valid - lo;
    let rows = || cell.rows().into_iter().map(row_slice);
    buf.clear();
    for row in rows() {
        buf.extend(row.iter().step_by(SAMPLE_STEP).filter(|v| !v.is_nan()));
    }
    let m = buf.len();
    // The sample's expected count above the quantile, plus a wide margin.
    let expect = wanted as f64 * m as f64 / valid as f64;
    let keep = (2.0 * expect + 4.0 * expect.sqrt() + 16.0).ceil() as usize;
    if keep < m {
        let (_, &mut t, _) = buf.select_nth_unstable_by(m - keep, f32::total_cmp);
        buf.clear();
        for row in rows() {
            // `v >= t` is false for NaN, and takes −0 with +0 (next to each other in
            // the total order), so the pixels kept are still the top ones.
            buf.extend(row.iter().filter(|&&v| v >= t));
        }
        if buf.len() >= wanted {
            let skipped = valid - buf.len();
            return Some(order_statistics(buf, lo - skipped, frac));
        }
    }
    valid_pixels(cell, (0, cell.ncols()), buf);
    Some(order_statistics(buf, lo, frac))
}

/// The type-7 position `q · (n − 1)` as its whole part and fraction.
fn type7_rank(n: usize, q: f64) -> (usize, f64) {
    let pos = q.clamp(0.0, 1.0) * (n - 1) as f64;
    let lo = pos.floor() as usize;
    (lo, pos - lo as f64)
}

/// `s_lo + frac · (s_hi − s_lo)` for the order statistics at ranks `lo` and `lo + 1` of
/// `values` (reordered), in `f32::total_cmp` order.
fn order_statistics(values: &mut [f32], lo: usize, frac: f64) -> f64 {
    let (_, &mut below, above) = values.select_nth_unstable_by(lo, f32::total_cmp);
    let s_lo = below as f64;
    if frac == 0.0 || above.is_empty() {
        return s_lo;
    }
    let s_hi = above.iter().copied().fold(f32::INFINITY, f32::min) as f64;
    s_lo + frac * (s_hi - s_lo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Sort-based reference for the type-7 quantile.
    fn sorted_quantile(values: &[f32], q: f64) -> f64 {
        let mut s: Vec<f64> = values.iter().map(|&v| v as f64).collect();
        s.sort_by(f64::total_cmp);
        let p = q * (s.len() - 1) as f64;
        let i = p.floor() as usize;
        if i + 1 < s.len() && p > i as f64 {
            s[i] + (p - i as f64) * (s[i + 1] - s[i])
        } else {
            s[i]
        }
    }

    #[test]
    fn f32_threshold_counts_as_the_f64_comparison() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for h in [
            0.02,
            0.04,
            0.054,
            0.061,
            0.08,
            0.1,
            0.25,
            1.0 / 3.0,
            -0.0,
            7.0,
        ] {
            let t = above_threshold(h);
            // Values around h to the last bit, and random ones.
            let near = h as f32;
            let mut probes = vec![near, near.next_up(), near.next_down(), t, t.next_up()];
            probes.extend((0..1000).map(|_| rng.random::<f32>() * 0.3 - 0.05));
            for v in probes {
                assert_eq!(v > t, v as f64 > h, "h {h} v {v}");
            }
        }
    }

    #[test]
    fn quantile_against_sort() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [1, 2, 3, 10, 17, 101, 2500, 40_000] {
            let mut v: Vec<f32> = (0..n).map(|_| rng.random::<f32>() * 0.3 - 0.05).collect();
            // Ties, and both zeros (total order: −0 before +0).
            if n > 10 {
                v[1] = v[0];
                v[2] = -0.0;
                v[3] = 0.0;
            }
            for q in [0.0, 0.5, 0.9, 0.94, 0.95, 0.99, 0.999, 1.0] {
                let mut w = v.clone();
                let got = quantile_type7(&mut w, q).unwrap();
                let want = sorted_quantile(&v, q);
                // The same order statistics and the same arithmetic: the same bits.
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "n={n} q={q}: {got} vs {want}"
                );
            }
        }
        assert_eq!(quantile_type7(&mut [], 0.5), None);
        // numpy.quantile([1, 2, 3, 4], 0.99) = 3.97
        assert!((quantile_type7(&mut [4.0, 1.0, 3.0, 2.0], 0.99).unwrap() - 3.97).abs() < 1e-6);
    }

    #[test]
    fn cells_against_reference() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (h, w, b) = (4, 11, 4); // three cells, the last 3 px wide
        let veg = Array2::from_shape_fn((h, w), |_| {
            if rng.random::<f64>() < 0.1 {
                f32::NAN
            } else {
                rng.random::<f32>() * 0.1
            }
        });
        let rule = CellRule {
            block_px: b,
            quantile: 0.99,
            min_valid_frac: 0.5,
            heights_m: vec![0.02, 0.06],
        };
        let row = cell_row(veg.view(), &rule);
        assert_eq!(row.hv_m.len(), 3);
        for c in 0..3 {
            let vals: Vec<f32> = (0..h)
                .flat_map(|y| (c * b..((c + 1) * b).min(w)).map(move |x| (y, x)))
                .map(|(y, x)| veg[[y, x]])
                .filter(|v| !v.is_nan())
                .collect();
            if vals.len() < 8 {
                assert!(
                    row.hv_m[c].is_nan(),
                    "cell {c} has {} valid of 16",
                    vals.len()
                );
                continue;
            }
            let want = sorted_quantile(&vals, 0.99) as f32;
            assert!((row.hv_m[c] - want).abs() < 1e-7);
            for (k, &ho) in rule.heights_m.iter().enumerate() {
                let above = vals.iter().filter(|&&v| v as f64 > ho).count();
                let want = 100.0 * above as f64 / vals.len() as f64;
                assert!((row.fcover_pct[k][c] as f64 - want).abs() < 1e-4);
            }
        }
    }

    #[test]
    fn partial_and_sparse_cells_follow_the_valid_rule() {
        // 2 x 5 pixels, b = 2: cells of 4, 4 and 2 pixels.
        let veg = ndarray::arr2(&[
            [0.1, f32::NAN, 0.0, 0.0, 0.05],
            [f32::NAN, f32::NAN, 0.0, 0.03, 0.01],
        ]);
        let rule = CellRule {
            block_px: 2,
            quantile: 1.0,
            min_valid_frac: 0.5,
            heights_m: vec![0.02],
        };
        let row = cell_row(veg.view(), &rule);
        assert!(row.hv_m[0].is_nan()); // 1 of 4 valid
        assert_eq!(row.hv_m[1], 0.03);
        assert_eq!(row.fcover_pct[0][1], 25.0);
        assert_eq!(row.hv_m[2], 0.05); // partial: 2 valid = 50 % of a full cell
        assert_eq!(row.fcover_pct[0][2], 50.0);
    }

    #[test]
    fn sampled_quantile_gives_the_full_orders_bits() {
        // Cells of every shape the sample may mislead: smooth, tied, bimodal (a few tall
        // stems the sample misses), mostly nodata, and tiny; every quantile.
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for (h, w, kind) in [
            (200, 200, 0),
            (200, 200, 1),
            (200, 200, 2),
            (200, 200, 3),
            (37, 23, 0),
            (5, 5, 2),
            (1, 3, 0),
        ] {
            let veg = Array2::from_shape_fn((h, w), |(y, x)| match kind {
                0 => rng.random::<f32>() * 0.4 - 0.05,
                1 => (rng.random::<f32>() * 8.0).floor() / 100.0,
                // Tall stems at columns the sample skips.
                2 if x % SAMPLE_STEP == 3 && y % 3 == 0 => 0.3 + rng.random::<f32>(),
                2 => rng.random::<f32>() * 0.02,
                _ if rng.random::<f64>() < 0.8 => f32::NAN,
                _ => rng.random::<f32>() * 0.4,
            });
            let mut all: Vec<f32> = veg.iter().copied().filter(|v| !v.is_nan()).collect();
            let mut buf = Vec::new();
            for q in [0.0, 0.5, 0.9, 0.95, 0.99, 0.999, 1.0] {
                let want = quantile_type7(&mut all, q);
                let got = cell_quantile(veg.view(), all.len(), q, &mut buf);
                assert_eq!(
                    got.map(f64::to_bits),
                    want.map(f64::to_bits),
                    "{h}×{w} kind {kind} q {q}"
                );
            }
        }
    }
}
