//! Summary statistics of a set of values: mean, standard deviation, 5th and 95th
//! percentiles — the columns of the paper's Table 1 (Baur et al. 2024; DOMAIN.md,
//! "Table 1") — unweighted or weighted by area.

use serde::Serialize;

use crate::terrain::cells::quantile_type7;

/// Mean, standard deviation and the 5th / 95th percentiles of the valid values of a set.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Number of valid (finite) values summarised.
    pub count: usize,
    /// Arithmetic mean (area-weighted for [`describe_weighted`]).
    pub mean: f64,
    /// Population standard deviation, `sqrt(Σ w (x − mean)² / Σ w)` (numpy's `ddof = 0`).
    pub std: f64,
    /// 5th percentile (Hyndman–Fan type 7 for equal weights).
    pub p05: f64,
    /// 95th percentile (Hyndman–Fan type 7 for equal weights).
    pub p95: f64,
}

/// Summarises the finite values of `values`; NaN and infinities are skipped.
/// `None` when no value is finite.
///
/// The percentiles are [`quantile_type7`] (numpy's default), the standard deviation is
/// the population one.
///
/// # Runtime
/// O(n): one copy of the finite values and two selections.
///
/// ```
/// use clearsight::survey::describe::describe;
/// let s = describe(&[1.0, 2.0, 3.0, f32::NAN]).unwrap();
/// assert_eq!((s.count, s.mean), (3, 2.0));
/// ```
pub fn describe(values: &[f32]) -> Option<Summary> {
    let mut finite: Vec<f32> = values.iter().copied().filter(|v| v.is_finite()).collect();
    let count = finite.len();
    if count == 0 {
        return None;
    }
    let mean = finite.iter().map(|&v| v as f64).sum::<f64>() / count as f64;
    let var = finite
        .iter()
        .map(|&v| (v as f64 - mean).powi(2))
        .sum::<f64>()
        / count as f64;
    let p05 = quantile_type7(&mut finite, 0.05)?;
    let p95 = quantile_type7(&mut finite, 0.95)?;
    Some(Summary {
        count,
        mean,
        std: var.sqrt(),
        p05,
        p95,
    })
}

/// Summarises `(value, weight)` pairs, e.g. pixel values weighted by the area of the
/// zone inside each pixel. Pairs with a non-finite value or a weight that is not finite
/// and positive are skipped. `None` when nothing is left.
///
/// Mean and standard deviation are weighted; the percentiles are [`weighted_quantile`].
///
/// # Runtime
/// O(n log n) for the sort.
pub fn describe_weighted(pairs: &[(f32, f64)]) -> Option<Summary> {
    let mut valid: Vec<(f64, f64)> = pairs
        .iter()
        .filter(|(v, w)| v.is_finite() && w.is_finite() && *w > 0.0)
        .map(|&(v, w)| (v as f64, w))
        .collect();
    if valid.is_empty() {
        return None;
    }
    let total_w: f64 = valid.iter().map(|p| p.1).sum();
    let mean = valid.iter().map(|(v, w)| v * w).sum::<f64>() / total_w;
    let var = valid
        .iter()
        .map(|(v, w)| w * (v - mean).powi(2))
        .sum::<f64>()
        / total_w;
    valid.sort_by(|a, b| a.0.total_cmp(&b.0));
    Some(Summary {
        count: valid.len(),
        mean,
        std: var.sqrt(),
        p05: weighted_quantile_sorted(&valid, 0.05)?,
        p95: weighted_quantile_sorted(&valid, 0.95)?,
    })
}

/// The quantile `q` (0–1) of weighted values, interpolating linearly between order
/// statistics. Pairs are `(value, weight)`; invalid pairs are skipped as in
/// [`describe_weighted`]. `None` when nothing is left.
///
/// With the values sorted and `C_k` the cumulative weight up to and including value
/// `k`, value `k` sits at position `u_k = (C_k − w_k/2 − w_1/2) / (W − w_1/2 − w_n/2)`:
/// the smallest value at 0, the largest at 1, and, for equal weights,
/// `u_k = (k − 1)/(n − 1)`, so the result equals Hyndman–Fan type 7
/// ([`quantile_type7`]).
///
/// # Runtime
/// O(n log n) for the sort.
pub fn weighted_quantile(pairs: &[(f32, f64)], q: f64) -> Option<f64> {
    let mut valid: Vec<(f64, f64)> = pairs
        .iter()
        .filter(|(v, w)| v.is_finite() && w.is_finite() && *w > 0.0)
        .map(|&(v, w)| (v as f64, w))
        .collect();
    valid.sort_by(|a, b| a.0.total_cmp(&b.0));
    weighted_quantile_sorted(&valid, q)
}

/// [`weighted_quantile`] on valid pairs already sorted by value.
fn weighted_quantile_sorted(sorted: &[(f64, f64)], q: f64) -> Option<f64> {
    let (first, last) = (sorted.first()?, sorted.last()?);
    if sorted.len() == 1 {
        return Some(first.0);
    }
    let q = if q.is_nan() { 0.5 } else { q.clamp(0.0, 1.0) };
    let total: f64 = sorted.iter().map(|p| p.1).sum();
    let span = total - first.1 / 2.0 - last.1 / 2.0;
    let target = q * span;
    let mut cum = 0.0;
    let mut prev = (first.0, 0.0);
    for (i, &(v, w)) in sorted.iter().enumerate() {
        let u = if i == 0 {
            0.0
        } else {
            cum + w / 2.0 - first.1 / 2.0
        };
        cum += w;
        if u >= target {
            if i == 0 || u <= prev.1 {
                return Some(v);
            }
            let t = (target - prev.1) / (u - prev.1);
            return Some(prev.0 + t * (v - prev.0));
        }
        prev = (v, u);
    }
    Some(last.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// numpy.percentile (linear) written out from its definition on a sorted copy.
    fn numpy_percentile(values: &[f32], q: f64) -> f64 {
        let mut s: Vec<f64> = values.iter().map(|&v| v as f64).collect();
        s.sort_by(f64::total_cmp);
        let pos = q * (s.len() - 1) as f64;
        let lo = pos.floor() as usize;
        let hi = (lo + 1).min(s.len() - 1);
        s[lo] + (pos - lo as f64) * (s[hi] - s[lo])
    }

    #[test]
    fn describe_matches_hand_values() {
        // 1..=5: mean 3, population variance 2, p05 at position 0.2 → 1.2, p95 at 3.8 → 4.8.
        let s = describe(&[5.0, 1.0, 4.0, 2.0, 3.0]).unwrap();
        assert_eq!(s.count, 5);
        assert!((s.mean - 3.0).abs() < 1e-12);
        assert!((s.std - 2f64.sqrt()).abs() < 1e-12);
        assert!((s.p05 - 1.2).abs() < 1e-6);
        assert!((s.p95 - 4.8).abs() < 1e-6);
    }

    #[test]
    fn describe_skips_invalid_and_handles_empty() {
        assert_eq!(describe(&[]), None);
        assert_eq!(describe(&[f32::NAN, f32::INFINITY]), None);
        let s = describe(&[7.0, f32::NAN]).unwrap();
        assert_eq!(
            (s.count, s.mean, s.std, s.p05, s.p95),
            (1, 7.0, 0.0, 7.0, 7.0)
        );
    }

    #[test]
    fn equal_weights_give_type7() {
        let values: Vec<f32> = (0..37).map(|i| ((i * 7919) % 101) as f32 * 0.3).collect();
        let pairs: Vec<(f32, f64)> = values.iter().map(|&v| (v, 2.5)).collect();
        for q in [0.0, 0.05, 0.33, 0.5, 0.95, 1.0] {
            let w = weighted_quantile(&pairs, q).unwrap();
            assert!((w - numpy_percentile(&values, q)).abs() < 1e-9, "q = {q}");
        }
        let d = describe_weighted(&pairs).unwrap();
        let u = describe(&values).unwrap();
        assert!((d.mean - u.mean).abs() < 1e-9 && (d.std - u.std).abs() < 1e-9);
        assert!((d.p05 - u.p05).abs() < 1e-5 && (d.p95 - u.p95).abs() < 1e-5);
    }

    #[test]
    fn integer_weights_act_like_repeats_in_the_mean() {
        // Value 0 with weight 3 and value 1 with weight 1: mean 0.25, variance 0.1875.
        let d = describe_weighted(&[(0.0, 3.0), (1.0, 1.0), (f32::NAN, 5.0), (9.0, 0.0)]).unwrap();
        assert_eq!(d.count, 2);
        assert!((d.mean - 0.25).abs() < 1e-12);
        assert!((d.std - 0.1875f64.sqrt()).abs() < 1e-12);
        assert_eq!(describe_weighted(&[(1.0, -1.0)]), None);
    }

    #[test]
    fn weighted_quantile_is_monotone_and_bounded() {
        let pairs = [(3.0, 0.2), (1.0, 1.0), (2.0, 0.01), (10.0, 4.0)];
        let mut last = f64::NEG_INFINITY;
        for i in 0..=100 {
            let v = weighted_quantile(&pairs, i as f64 / 100.0).unwrap();
            assert!(v >= last && (1.0..=10.0).contains(&v));
            last = v;
        }
        assert_eq!(weighted_quantile(&pairs, 0.0), Some(1.0));
        assert_eq!(weighted_quantile(&pairs, 1.0), Some(10.0));
    }
}
