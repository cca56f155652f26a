//! Is predicted detectability a calibrated probability of detection? Reliability bins
//! with Wilson 95 % intervals, expected calibration error and Brier score over the truth
//! items (issue 3, "QA when --truth is given").

use serde::Serialize;

/// One truth item: its predicted detectability and whether the detector found it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct QaItem {
    /// Predicted detectability at the item, for its height (0–1).
    pub predicted: f64,
    /// Whether a detection matched it.
    pub found: bool,
}

/// The standard normal quantile for a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// A closed interval of proportions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Interval {
    /// Lower end, 0–1.
    pub lower: f64,
    /// Upper end, 0–1.
    pub upper: f64,
}

/// The Wilson score interval for `successes` out of `n` at normal quantile `z`
/// (`Z_95` for 95 %): centre `(p̂ + z²/2n) / (1 + z²/n)`, half-width
/// `z / (1 + z²/n) · √(p̂(1 − p̂)/n + z²/4n²)`. `None` when `n = 0`, `successes > n`
/// or `z` is not finite and positive.
///
/// ```
/// use clearsight::survey::calibration::{wilson_interval, Z_95};
/// let w = wilson_interval(8, 10, Z_95).unwrap();
/// assert!((w.lower - 0.4902).abs() < 1e-4 && (w.upper - 0.9433).abs() < 1e-4);
/// ```
pub fn wilson_interval(successes: usize, n: usize, z: f64) -> Option<Interval> {
    if n == 0 || successes > n || !(z.is_finite() && z > 0.0) {
        return None;
    }
    let (k, n) = (successes as f64, n as f64);
    let p = k / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denom;
    let half = z / denom * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    Some(Interval {
        lower: (centre - half).max(0.0),
        upper: (centre + half).min(1.0),
    })
}

/// One bin of a reliability diagram.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReliabilityBin {
    /// Lower edge of predicted detectability, 0–1 (inclusive).
    pub lower: f64,
    /// Upper edge (exclusive, but the last bin includes 1).
    pub upper: f64,
    /// Items in the bin.
    pub count: usize,
    /// Items found.
    pub found: usize,
    /// Mean predicted detectability; `None` for an empty bin.
    pub mean_predicted: Option<f64>,
    /// Share found; `None` for an empty bin.
    pub observed_rate: Option<f64>,
    /// Wilson 95 % interval of the share found; `None` for an empty bin.
    pub wilson_95: Option<Interval>,
}

/// Reliability bins, the expected calibration error and the Brier score together.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Calibration {
    /// Equal-width bins of predicted detectability over [0, 1].
    pub bins: Vec<ReliabilityBin>,
    /// `Σ_b (n_b / N) · |observed_b − mean predicted_b|`; `None` with no items.
    pub expected_calibration_error: Option<f64>,
    /// `mean (p − found)²`; `None` with no items.
    pub brier_score: Option<f64>,
}

/// Items with a usable prediction: finite, clamped to [0, 1].
fn usable(items: &[QaItem]) -> impl Iterator<Item = (f64, bool)> + '_ {
    items
        .iter()
        .filter(|i| i.predicted.is_finite())
        .map(|i| (i.predicted.clamp(0.0, 1.0), i.found))
}

/// `n_bins` equal-width bins over [0, 1] (at least 1); item with prediction p goes to bin
/// `min(⌊p·n_bins⌋, n_bins − 1)`. Non-finite predictions are skipped, others clamped to
/// [0, 1].
pub fn reliability_bins(items: &[QaItem], n_bins: usize) -> Vec<ReliabilityBin> {
    let nb = n_bins.max(1);
    let mut sums = vec![(0usize, 0usize, 0.0f64); nb];
    for (p, found) in usable(items) {
        let b = ((p * nb as f64).floor() as usize).min(nb - 1);
        sums[b].0 += 1;
        sums[b].1 += found as usize;
        sums[b].2 += p;
    }
    sums.iter()
        .enumerate()
        .map(|(b, &(count, found, sum_p))| {
            let filled = count > 0;
            ReliabilityBin {
                lower: b as f64 / nb as f64,
                upper: (b + 1) as f64 / nb as f64,
                count,
                found,
                mean_predicted: filled.then(|| sum_p / count as f64),
                observed_rate: filled.then(|| found as f64 / count as f64),
                wilson_95: wilson_interval(found, count, Z_95),
            }
        })
        .collect()
}

/// The expected calibration error of a set of bins: the count-weighted mean of
/// `|observed rate − mean predicted|`. `None` when the bins hold no item.
pub fn expected_calibration_error(bins: &[ReliabilityBin]) -> Option<f64> {
    let total: usize = bins.iter().map(|b| b.count).sum();
    if total == 0 {
        return None;
    }
    let gap: f64 = bins
        .iter()
        .filter_map(|b| Some(b.count as f64 * (b.observed_rate? - b.mean_predicted?).abs()))
        .sum();
    Some(gap / total as f64)
}

/// The Brier score `mean (p − found)²` over the items with a finite prediction (clamped
/// to [0, 1]); `None` when there is none.
pub fn brier_score(items: &[QaItem]) -> Option<f64> {
    let (n, sum) = usable(items).fold((0usize, 0.0), |(n, s), (p, found)| {
        (n + 1, s + (p - found as u8 as f64).powi(2))
    });
    (n > 0).then(|| sum / n as f64)
}

/// Reliability bins (`n_bins`, 10 in the report), ECE and Brier score of the items.
pub fn calibration(items: &[QaItem], n_bins: usize) -> Calibration {
    let bins = reliability_bins(items, n_bins);
    Calibration {
        expected_calibration_error: expected_calibration_error(&bins),
        brier_score: brier_score(items),
        bins,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(predicted: f64, found: bool) -> QaItem {
        QaItem { predicted, found }
    }

    #[test]
    fn wilson_by_hand() {
        // 8/10: z² = 3.841459, centre 9.920729 / 13.841459 = 0.716736,
        // half-width 1.959964 · √(1.6 + 0.960365) / 13.841459 = 0.226579.
        let w = wilson_interval(8, 10, Z_95).unwrap();
        assert!((w.lower - 0.490157).abs() < 1e-5, "{w:?}");
        assert!((w.upper - 0.943315).abs() < 1e-5, "{w:?}");
        // 0/10: lower 0, upper z² / (n + z²) = 3.841459 / 13.841459.
        let w = wilson_interval(0, 10, Z_95).unwrap();
        assert_eq!(w.lower, 0.0);
        assert!((w.upper - 0.277533).abs() < 1e-5, "{w:?}");
        assert_eq!(wilson_interval(0, 0, Z_95), None);
        assert_eq!(wilson_interval(3, 2, Z_95), None);
    }

    #[test]
    fn ece_and_brier_by_hand() {
        // Bin [0.9, 1]: two items at 0.95, one found → gap 0.45; bin [0.1, 0.2): one
        // missed item at 0.15 → gap 0.15. ECE = (2·0.45 + 1·0.15) / 3 = 0.35.
        // Brier = (0.05² + 0.95² + 0.15²) / 3 = 0.9275 / 3.
        let items = [
            item(0.95, true),
            item(0.95, false),
            item(0.15, false),
            item(f64::NAN, true),
        ];
        let c = calibration(&items, 10);
        assert!((c.expected_calibration_error.unwrap() - 0.35).abs() < 1e-12);
        assert!((c.brier_score.unwrap() - 0.9275 / 3.0).abs() < 1e-12);
        assert_eq!(c.bins.len(), 10);
        let top = c.bins[9];
        assert_eq!((top.count, top.found, top.observed_rate), (2, 1, Some(0.5)));
        assert!((top.mean_predicted.unwrap() - 0.95).abs() < 1e-12);
        assert_eq!(top.wilson_95, wilson_interval(1, 2, Z_95));
        assert_eq!(
            (
                c.bins[0].count,
                c.bins[0].mean_predicted,
                c.bins[0].wilson_95
            ),
            (0, None, None)
        );
    }

    #[test]
    fn edges_of_the_bins() {
        let bins = reliability_bins(
            &[
                item(1.0, true),
                item(0.0, false),
                item(1.7, true),
                item(0.1, true),
            ],
            10,
        );
        assert_eq!(bins[9].count, 2, "1 and 1.7 (clamped) fall in the last bin");
        assert_eq!((bins[0].count, bins[1].count), (1, 1));
        assert_eq!(reliability_bins(&[item(0.5, true)], 0).len(), 1);
        let empty = calibration(&[], 10);
        assert_eq!(
            (empty.expected_calibration_error, empty.brier_score),
            (None, None)
        );
    }

    #[test]
    fn perfect_predictions_score_zero() {
        let items = [item(1.0, true), item(0.0, false), item(1.0, true)];
        let c = calibration(&items, 10);
        assert_eq!(
            (c.expected_calibration_error, c.brier_score),
            (Some(0.0), Some(0.0))
        );
    }
}
