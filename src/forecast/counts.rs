//! Exact counts of the values above many thresholds in one pass: each value is placed
//! among the sorted thresholds by binary search, and the counts are the histogram's
//! suffix sums. A forecast asks for hundreds of thresholds per cell (every day of every
//! class and scenario); counting each one separately would cost that many passes.
//!
//! Thresholds are compared in `f32` through [`above_threshold`], as the detectability
//! map's foliar cover is, so a forecast's day 0 is bit for bit that map's count.

use crate::terrain::cells::above_threshold;

/// A set of thresholds (metres), sorted once, to count cells against.
#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
    /// Distinct `f32` thresholds, ascending.
    sorted: Vec<f32>,
    /// For each threshold as given, its index in `sorted`.
    index: Vec<usize>,
}

impl Thresholds {
    /// Thresholds in the order given (any order, repeats allowed, `+∞` for "none").
    pub fn new(thresholds_m: &[f64]) -> Self {
        let as_f32: Vec<f32> = thresholds_m.iter().map(|&h| above_threshold(h)).collect();
        let mut sorted = as_f32.clone();
        sorted.sort_by(f32::total_cmp);
        sorted.dedup_by(|a, b| a.to_bits() == b.to_bits());
        let index = as_f32
            .iter()
            .map(|t| sorted.partition_point(|s| s.total_cmp(t).is_lt()))
            .collect();
        Thresholds { sorted, index }
    }

    /// How many thresholds were given.
    pub fn len(&self) -> usize {
        self.index.len()
    }

    /// Whether none was given.
    pub fn is_empty(&self) -> bool {
        self.index.is_empty()
    }

    /// For each threshold as given, how many of `values` (none NaN) are above it.
    /// `hist` is scratch space, reused between calls.
    ///
    /// # Runtime
    /// O(n log k + k) for n values and k distinct thresholds.
    pub fn count_above(&self, values: &[f32], hist: &mut Vec<u32>, out: &mut Vec<u32>) {
        hist.clear();
        hist.resize(self.sorted.len() + 1, 0);
        for &v in values {
            // How many thresholds lie below v: v is above exactly those.
            hist[self.sorted.partition_point(|&t| t < v)] += 1;
        }
        // above[j] = values with more than j thresholds below them.
        let mut above = 0u32;
        for j in (0..self.sorted.len()).rev() {
            above += hist[j + 1];
            hist[j + 1] = above;
        }
        out.clear();
        out.extend(self.index.iter().map(|&j| hist[j + 1]));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn counts_match_one_pass_per_threshold() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for n in [0, 1, 7, 400, 40_000] {
            let mut values: Vec<f32> = (0..n).map(|_| rng.random::<f32>() * 0.2 - 0.02).collect();
            if n > 10 {
                // Values on a threshold exactly: not above it.
                values[0] = 0.02;
                values[1] = above_threshold(0.04);
                values[2] = -0.0;
            }
            let mut ts: Vec<f64> = (0..300).map(|_| rng.random::<f64>() * 0.15).collect();
            ts.extend([0.02, 0.02, 0.04, 0.0, -1.0, f64::INFINITY, 0.5]);
            let th = Thresholds::new(&ts);
            assert_eq!(th.len(), ts.len());
            let (mut hist, mut out) = (Vec::new(), Vec::new());
            th.count_above(&values, &mut hist, &mut out);
            for (k, &t) in ts.iter().enumerate() {
                let want = values.iter().filter(|&&v| v as f64 > t).count() as u32;
                assert_eq!(out[k], want, "n {n} threshold {t}");
            }
        }
    }
}
