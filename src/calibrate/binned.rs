//! The paper's fit (Baur et al. 2024, §2.2 and §3.1): outcomes binned at 1 % occlusion,
//! the mean detection per bin, and the sigmoid of Eq. 5 fitted to the bin means by
//! unweighted least squares (Levenberg–Marquardt).
//!
//! Every bin counts alike, whether it holds 3 images or 300, and the binomial variance
//! of a bin mean is ignored; [`mle`](super::mle) is the sounder estimator.

use crate::calibrate::outcome::{sigmoid, FitError, Outcome};
use crate::model::RecallCurve;

/// Width of the occlusion bins, percent (paper §3.1: "0–1%, 1–2%, etc.").
pub const BIN_WIDTH_PCT: f64 = 1.0;

/// One occlusion bin with data.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bin {
    /// Lower edge, percent: the bin is `[lo, lo + 1)`, the last one `[99, 100]`.
    pub lo_pct: f64,
    /// Mean occlusion of the bin's outcomes (the x of its point), percent.
    pub occlusion_pct: f64,
    /// Outcomes in the bin.
    pub n: usize,
    /// Share detected (the bin's recall), 0–1.
    pub recall: f64,
}

/// A least-squares sigmoid fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LsqFit {
    /// The fitted curve.
    pub curve: RecallCurve,
    /// Least-squares error: the sum of squared residuals `Σ (yᵢ − Recall(xᵢ))²`.
    pub sse: f64,
    /// Root mean squared residual.
    pub rmse: f64,
    /// Coefficient of determination `1 − SSE / Σ (yᵢ − ȳ)²`.
    pub r2: f64,
    /// Points fitted.
    pub points: usize,
}

/// Bins outcomes at [`BIN_WIDTH_PCT`]; only bins with data are returned, in order.
/// Outcomes outside 0–100 % are ignored.
pub fn bins(outcomes: &[Outcome]) -> Vec<Bin> {
    let n_bins = (100.0 / BIN_WIDTH_PCT) as usize;
    let mut acc = vec![(0usize, 0usize, 0.0f64); n_bins];
    for o in outcomes
        .iter()
        .filter(|o| (0.0..=100.0).contains(&o.occlusion_pct))
    {
        let i = ((o.occlusion_pct / BIN_WIDTH_PCT) as usize).min(n_bins - 1);
        acc[i].0 += 1;
        acc[i].1 += o.detected as usize;
        acc[i].2 += o.occlusion_pct;
    }
    acc.iter()
        .enumerate()
        .filter(|(_, a)| a.0 > 0)
        .map(|(i, &(n, det, sum))| Bin {
            lo_pct: i as f64 * BIN_WIDTH_PCT,
            occlusion_pct: sum / n as f64,
            n,
            recall: det as f64 / n as f64,
        })
        .collect()
}

/// The paper's procedure: [`bins`], then [`fit_sigmoid_lsq`] on (mean occlusion, recall)
/// per bin.
///
/// # Errors
/// [`FitError::TooFewBins`] or [`FitError::NoConvergence`].
pub fn binned_fit(outcomes: &[Outcome]) -> Result<(Vec<Bin>, LsqFit), FitError> {
    let b = bins(outcomes);
    let points: Vec<(f64, f64)> = b.iter().map(|b| (b.occlusion_pct, b.recall)).collect();
    let fit = fit_sigmoid_lsq(&points)?;
    Ok((b, fit))
}

fn sse(points: &[(f64, f64)], k: f64, x0: f64) -> f64 {
    points
        .iter()
        .map(|&(x, y)| (y - sigmoid(k * (x - x0))).powi(2))
        .sum()
}

/// Least-squares fit of Eq. 5 to points `(cover %, recall)`: a coarse grid for the start,
/// then Levenberg–Marquardt with the analytic Jacobian
/// `∂R/∂k = R(1−R)(x − X0)`, `∂R/∂X0 = −k R(1−R)`.
///
/// # Errors
/// [`FitError::TooFewBins`] for fewer than 3 points or points without spread in x or y,
/// [`FitError::NoConvergence`] if the fit ends on a non-finite value or a flat curve.
pub fn fit_sigmoid_lsq(points: &[(f64, f64)]) -> Result<LsqFit, FitError> {
    let spread = |f: fn(&(f64, f64)) -> f64| {
        let v: Vec<f64> = points.iter().map(f).collect();
        v.iter().cloned().fold(f64::MIN, f64::max) > v.iter().cloned().fold(f64::MAX, f64::min)
    };
    if points.len() < 3 || !spread(|p| p.0) || !spread(|p| p.1) {
        return Err(FitError::TooFewBins { bins: points.len() });
    }
    let (mut k, mut x0) = start(points);
    let mut cost = sse(points, k, x0);
    let mut lambda = 1e-3;
    for _ in 0..1000 {
        let (mut a, mut b, mut c, mut gk, mut gx) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &(x, y) in points {
            let r = sigmoid(k * (x - x0));
            let d = r * (1.0 - r);
            let (jk, jx) = (d * (x - x0), -k * d);
            a += jk * jk;
            b += jk * jx;
            c += jx * jx;
            gk += jk * (y - r);
            gx += jx * (y - r);
        }
        let mut improved = false;
        while lambda < 1e12 {
            let (a2, c2) = (a * (1.0 + lambda), c * (1.0 + lambda));
            let det = a2 * c2 - b * b;
            let (dk, dx) = ((c2 * gk - b * gx) / det, (a2 * gx - b * gk) / det);
            let trial = sse(points, k + dk, x0 + dx);
            if det.is_finite() && det > 0.0 && trial.is_finite() && trial <= cost {
                let small =
                    (dk.abs() <= 1e-13 * (1.0 + k.abs())) && (dx.abs() <= 1e-11 * (1.0 + x0.abs()));
                (k, x0) = (k + dk, x0 + dx);
                let converged = small || cost - trial <= 1e-16 * cost.max(1e-300);
                cost = trial;
                lambda = (lambda / 10.0).max(1e-12);
                improved = !converged;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    if !(k.is_finite() && x0.is_finite()) || k == 0.0 {
        return Err(FitError::NoConvergence {
            method: "binned least-squares fit",
        });
    }
    let mean = points.iter().map(|p| p.1).sum::<f64>() / points.len() as f64;
    let sst: f64 = points.iter().map(|p| (p.1 - mean).powi(2)).sum();
    Ok(LsqFit {
        curve: RecallCurve { k, x0 },
        sse: cost,
        rmse: (cost / points.len() as f64).sqrt(),
        r2: 1.0 - cost / sst,
        points: points.len(),
    })
}

/// Best (k, X0) on a coarse grid: both signs of k, X0 across the points' range.
fn start(points: &[(f64, f64)]) -> (f64, f64) {
    let lo = points.iter().map(|p| p.0).fold(f64::MAX, f64::min);
    let hi = points.iter().map(|p| p.0).fold(f64::MIN, f64::max);
    let mut best = (f64::INFINITY, -0.1, 0.5 * (lo + hi));
    for &mag in &[0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0] {
        for sign in [-1.0, 1.0] {
            for i in 0..=40 {
                let x0 = lo + (hi - lo) * i as f64 / 40.0;
                let c = sse(points, sign * mag, x0);
                if c < best.0 {
                    best = (c, sign * mag, x0);
                }
            }
        }
    }
    (best.1, best.2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{PAPER_K, PAPER_X0};

    #[test]
    fn points_on_the_paper_curve_give_the_paper_coefficients() {
        let paper = RecallCurve::PAPER;
        let points: Vec<(f64, f64)> = (0..80)
            .map(|i| i as f64 + 0.5)
            .map(|x| (x, paper.recall(x)))
            .collect();
        let fit = fit_sigmoid_lsq(&points).unwrap();
        assert!((fit.curve.k - PAPER_K).abs() < 1e-3, "{:?}", fit.curve);
        assert!((fit.curve.x0 - PAPER_X0).abs() < 1e-3, "{:?}", fit.curve);
        assert!(fit.sse < 1e-12 && fit.r2 > 1.0 - 1e-9, "{fit:?}");
    }

    #[test]
    fn rising_and_other_curves_are_recovered() {
        for truth in [
            RecallCurve { k: -0.3, x0: 60.0 },
            RecallCurve { k: 0.08, x0: 20.0 },
        ] {
            let points: Vec<(f64, f64)> = (0..=100)
                .map(|i| i as f64)
                .map(|x| (x, truth.recall(x)))
                .collect();
            let fit = fit_sigmoid_lsq(&points).unwrap();
            assert!((fit.curve.k - truth.k).abs() < 1e-6, "{fit:?}");
            assert!((fit.curve.x0 - truth.x0).abs() < 1e-4, "{fit:?}");
        }
    }

    #[test]
    fn bins_are_one_percent_wide() {
        let o = |f: f64, d: bool| Outcome {
            occlusion_pct: f,
            detected: d,
        };
        let b = bins(&[o(0.2, true), o(0.8, false), o(5.5, true), o(100.0, false)]);
        assert_eq!(b.len(), 3);
        assert_eq!((b[0].lo_pct, b[0].n, b[0].recall), (0.0, 2, 0.5));
        assert!((b[0].occlusion_pct - 0.5).abs() < 1e-12);
        assert_eq!((b[1].lo_pct, b[1].n, b[1].recall), (5.0, 1, 1.0));
        assert_eq!((b[2].lo_pct, b[2].recall), (99.0, 0.0));
        assert!(matches!(
            fit_sigmoid_lsq(&[(1.0, 1.0), (2.0, 0.0)]),
            Err(FitError::TooFewBins { bins: 2 })
        ));
    }
}
