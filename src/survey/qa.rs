//! Field recall versus predicted detectability (Baur et al. 2024 §3.2, Fig. 12;
//! DOMAIN.md, "Field recall versus prediction"): sort the truth items by predicted
//! detectability, take the rolling mean over 30 items of both the prediction and the
//! 0/1 outcome, fit observed against predicted by least squares (the paper's nine
//! minefields give y = 0.83x + 7.14 in percent), and score the calibration.

use serde::Serialize;

pub use crate::survey::calibration::QaItem;
use crate::survey::calibration::{calibration, Calibration};

/// Slope of the paper's pooled fit of observed against predicted rolling recall.
pub const PAPER_FIT_SLOPE: f64 = 0.83;
/// Intercept of the paper's pooled fit, percent.
pub const PAPER_FIT_INTERCEPT_PCT: f64 = 7.14;

/// Parameters of the field-recall QA, with the report's defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QaParams {
    /// Items per rolling window (30, as in the paper).
    pub window: usize,
    /// Reliability bins over [0, 1] (10).
    pub n_bins: usize,
}

impl Default for QaParams {
    fn default() -> Self {
        QaParams {
            window: 30,
            n_bins: 10,
        }
    }
}

/// The rolling curves, one point per window position, in percent.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RollingRecall {
    /// Items per window.
    pub window: usize,
    /// Rolling mean of the predicted detectability, percent, ascending.
    pub predicted_pct: Vec<f64>,
    /// Rolling share found, percent.
    pub observed_pct: Vec<f64>,
}

/// A least-squares line `y = slope · x + intercept`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearFit {
    /// Slope.
    pub slope: f64,
    /// Intercept, in the units of y.
    pub intercept: f64,
    /// Coefficient of determination `1 − SS_res / SS_tot`; `None` when y is constant.
    pub r_squared: Option<f64>,
    /// Points fitted.
    pub n: usize,
}

/// Everything the QA section reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FieldRecallQa {
    /// Items with a usable (finite) prediction.
    pub n_items: usize,
    /// Items left out for a NaN or infinite prediction.
    pub n_invalid: usize,
    /// Items whose prediction was outside [0, 1] and was clamped into it.
    pub n_clamped: usize,
    /// The rolling curves; `None` when there are fewer items than the window.
    pub rolling: Option<RollingRecall>,
    /// Observed against predicted rolling recall, percent; `None` without two distinct
    /// rolling predictions.
    pub fit_pct: Option<LinearFit>,
    /// The paper's fit `(slope, intercept %)` for comparison.
    pub paper_fit_pct: (f64, f64),
    /// Mean squared difference of rolling observed and rolling predicted recall, in
    /// squared proportions (0–1 scale); `None` when there is no rolling curve.
    pub rolling_mse: Option<f64>,
    /// Reliability bins, ECE and Brier score over all usable items.
    pub calibration: Calibration,
}

/// Rolling means of `values` over `window` consecutive entries: `n − window + 1` values,
/// the k-th the mean of `values[k .. k + window]`. `None` when `window` is 0 or larger
/// than `values.len()`.
///
/// # Runtime
/// O(n), one running sum.
pub fn rolling_mean(values: &[f64], window: usize) -> Option<Vec<f64>> {
    if window == 0 || window > values.len() {
        return None;
    }
    let mut sum: f64 = values[..window].iter().sum();
    let mut out = Vec::with_capacity(values.len() - window + 1);
    out.push(sum / window as f64);
    for k in window..values.len() {
        sum += values[k] - values[k - window];
        out.push(sum / window as f64);
    }
    Some(out)
}

/// Ordinary least squares of `y` on `x` (pairs up to the shorter slice). `None` with
/// fewer than two points, a non-finite value, or all x equal.
pub fn linear_fit(x: &[f64], y: &[f64]) -> Option<LinearFit> {
    let n = x.len().min(y.len());
    let (x, y) = (&x[..n], &y[..n]);
    if n < 2 || !x.iter().chain(y).all(|v| v.is_finite()) {
        return None;
    }
    let mx = x.iter().sum::<f64>() / n as f64;
    let my = y.iter().sum::<f64>() / n as f64;
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let ss_tot: f64 = y.iter().map(|b| (b - my).powi(2)).sum();
    let ss_res: f64 = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - slope * a - intercept).powi(2))
        .sum();
    Some(LinearFit {
        slope,
        intercept,
        r_squared: (ss_tot > 0.0).then(|| 1.0 - ss_res / ss_tot),
        n,
    })
}

/// The usable items sorted by predicted detectability (stable: ties keep their input
/// order), predictions clamped to [0, 1]; with the counts of invalid and clamped items.
pub fn sorted_by_predicted(items: &[QaItem]) -> (Vec<QaItem>, usize, usize) {
    let mut clamped = 0;
    let mut sorted: Vec<QaItem> = items
        .iter()
        .filter(|i| i.predicted.is_finite())
        .map(|i| {
            let p = i.predicted.clamp(0.0, 1.0);
            clamped += (p != i.predicted) as usize;
            QaItem {
                predicted: p,
                found: i.found,
            }
        })
        .collect();
    sorted.sort_by(|a, b| a.predicted.total_cmp(&b.predicted));
    let invalid = items.len() - sorted.len();
    (sorted, invalid, clamped)
}

/// The whole field-recall QA of the truth items (paper Fig. 12).
///
/// # Runtime
/// O(n log n) for the sort.
pub fn field_recall(items: &[QaItem], params: &QaParams) -> FieldRecallQa {
    let (sorted, n_invalid, n_clamped) = sorted_by_predicted(items);
    let predicted: Vec<f64> = sorted.iter().map(|i| i.predicted).collect();
    let found: Vec<f64> = sorted.iter().map(|i| i.found as u8 as f64).collect();
    let rolling = rolling_mean(&predicted, params.window)
        .zip(rolling_mean(&found, params.window))
        .map(|(p, o)| RollingRecall {
            window: params.window,
            predicted_pct: p.iter().map(|v| v * 100.0).collect(),
            observed_pct: o.iter().map(|v| v * 100.0).collect(),
        });
    let fit_pct = rolling
        .as_ref()
        .and_then(|r| linear_fit(&r.predicted_pct, &r.observed_pct));
    let rolling_mse = rolling.as_ref().map(|r| {
        let sq: f64 = r
            .predicted_pct
            .iter()
            .zip(&r.observed_pct)
            .map(|(p, o)| ((o - p) / 100.0).powi(2))
            .sum();
        sq / r.predicted_pct.len() as f64
    });
    FieldRecallQa {
        n_items: sorted.len(),
        n_invalid,
        n_clamped,
        rolling,
        fit_pct,
        paper_fit_pct: (PAPER_FIT_SLOPE, PAPER_FIT_INTERCEPT_PCT),
        rolling_mse,
        calibration: calibration(&sorted, params.n_bins),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn naive_rolling(v: &[f64], w: usize) -> Vec<f64> {
        let mut out = Vec::new();
        for start in 0..=(v.len() - w) {
            let mut s = 0.0;
            for x in &v[start..start + w] {
                s += x;
            }
            out.push(s / w as f64);
        }
        out
    }

    #[test]
    fn rolling_mean_against_direct_sums() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let v: Vec<f64> = (0..200).map(|_| rng.random_range(0.0..1.0)).collect();
        for w in [1, 2, 7, 30, 200] {
            let got = rolling_mean(&v, w).unwrap();
            let want = naive_rolling(&v, w);
            assert_eq!(got.len(), v.len() - w + 1);
            assert!(
                got.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-12),
                "w = {w}"
            );
        }
        assert_eq!(rolling_mean(&v, 201), None);
        assert_eq!(rolling_mean(&v, 0), None);
        assert_eq!(rolling_mean(&[], 1), None);
    }

    #[test]
    fn linear_fit_against_the_textbook_sums() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let x: Vec<f64> = (0..50).map(|_| rng.random_range(0.0..100.0)).collect();
        let y: Vec<f64> = x
            .iter()
            .map(|a| 0.8 * a + 7.0 + rng.random_range(-10.0..10.0))
            .collect();
        let n = x.len() as f64;
        let (sx, sy) = (x.iter().sum::<f64>(), y.iter().sum::<f64>());
        let sxx: f64 = x.iter().map(|a| a * a).sum();
        let syy: f64 = y.iter().map(|b| b * b).sum();
        let sxy: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        let slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
        let intercept = (sy - slope * sx) / n;
        // For one predictor R² is the squared Pearson correlation.
        let r = (n * sxy - sx * sy) / ((n * sxx - sx * sx).sqrt() * (n * syy - sy * sy).sqrt());
        let fit = linear_fit(&x, &y).unwrap();
        assert!((fit.slope - slope).abs() < 1e-9 && (fit.intercept - intercept).abs() < 1e-9);
        assert!((fit.r_squared.unwrap() - r * r).abs() < 1e-9);
        assert_eq!(fit.n, 50);
        let exact = linear_fit(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]).unwrap();
        assert!((exact.slope - 2.0).abs() < 1e-12 && (exact.intercept - 1.0).abs() < 1e-12);
        assert!((exact.r_squared.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(linear_fit(&[1.0, 1.0], &[0.0, 1.0]), None);
        assert_eq!(linear_fit(&[1.0], &[0.0]), None);
        assert_eq!(linear_fit(&[1.0, f64::NAN], &[0.0, 1.0]), None);
        assert_eq!(
            linear_fit(&[0.0, 1.0], &[4.0, 4.0]).unwrap().r_squared,
            None
        );
    }

    #[test]
    fn field_recall_against_a_direct_computation() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let items: Vec<QaItem> = (0..120)
            .map(|_| {
                let p: f64 = rng.random_range(0.0..1.0);
                QaItem {
                    predicted: p,
                    found: rng.random_bool(p),
                }
            })
            .collect();
        let qa = field_recall(&items, &QaParams::default());
        let mut sorted = items.clone();
        sorted.sort_by(|a, b| a.predicted.partial_cmp(&b.predicted).unwrap());
        let p: Vec<f64> = sorted.iter().map(|i| i.predicted * 100.0).collect();
        let o: Vec<f64> = sorted
            .iter()
            .map(|i| if i.found { 100.0 } else { 0.0 })
            .collect();
        let (rp, ro) = (naive_rolling(&p, 30), naive_rolling(&o, 30));
        let rolling = qa.rolling.as_ref().unwrap();
        assert_eq!(rolling.predicted_pct.len(), 91);
        assert!(rolling
            .predicted_pct
            .iter()
            .zip(&rp)
            .all(|(a, b)| (a - b).abs() < 1e-9));
        assert!(rolling
            .observed_pct
            .iter()
            .zip(&ro)
            .all(|(a, b)| (a - b).abs() < 1e-9));
        let mse = rp
            .iter()
            .zip(&ro)
            .map(|(a, b)| ((a - b) / 100.0).powi(2))
            .sum::<f64>()
            / 91.0;
        assert!((qa.rolling_mse.unwrap() - mse).abs() < 1e-12);
        let fit = qa.fit_pct.unwrap();
        let direct = linear_fit(&rp, &ro).unwrap();
        assert!((fit.slope - direct.slope).abs() < 1e-9);
        assert_eq!(qa.paper_fit_pct, (0.83, 7.14));
        assert_eq!((qa.n_items, qa.n_invalid, qa.n_clamped), (120, 0, 0));
    }

    #[test]
    fn ties_keep_input_order_and_bad_predictions_are_counted() {
        let items = [
            QaItem {
                predicted: 0.5,
                found: true,
            },
            QaItem {
                predicted: f64::NAN,
                found: true,
            },
            QaItem {
                predicted: 0.5,
                found: false,
            },
            QaItem {
                predicted: 1.2,
                found: true,
            },
            QaItem {
                predicted: 0.1,
                found: false,
            },
        ];
        let params = QaParams {
            window: 1,
            n_bins: 10,
        };
        let qa = field_recall(&items, &params);
        assert_eq!((qa.n_items, qa.n_invalid, qa.n_clamped), (4, 1, 1));
        let r = qa.rolling.unwrap();
        assert_eq!(r.observed_pct, [0.0, 100.0, 0.0, 100.0]);
        assert_eq!(r.predicted_pct, [10.0, 50.0, 50.0, 100.0]);
    }

    #[test]
    fn a_window_larger_than_the_items_gives_no_curve() {
        let items = [QaItem {
            predicted: 0.9,
            found: true,
        }; 5];
        let qa = field_recall(&items, &QaParams::default());
        assert_eq!((qa.rolling, qa.fit_pct, qa.rolling_mse), (None, None, None));
        assert_eq!(qa.calibration.bins[9].count, 5);
        let none = field_recall(&[], &QaParams::default());
        assert_eq!((none.n_items, none.rolling), (0, None));
    }
}
