//! Fitting the recall curve `Recall(F) = 1 − 1/(1 + exp(k (F − X0)))` (paper Eq. 5) to
//! detection outcomes: the paper's binned least squares ([`binned`](super::binned)) and
//! the maximum-likelihood logistic fit ([`mle`](super::mle)), run together by
//! [`calibrate`].

use crate::calibrate::binned::{binned_fit, Bin, LsqFit};
use crate::calibrate::mle::{fit_logistic, MleFit};

/// One image: its occlusion and whether the detector found the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outcome {
    /// Percentage (0–100) of the object covered.
    pub occlusion_pct: f64,
    /// Whether the detector found it.
    pub detected: bool,
}

/// Why no curve could be fitted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FitError {
    /// No outcome at all.
    #[error("no outcomes: the results hold no row to fit")]
    Empty,
    /// An occlusion value outside 0–100.
    #[error("outcome {index}: occlusion {value} % is outside 0–100")]
    OutOfRange {
        /// 0-based position among the outcomes.
        index: usize,
        /// The value.
        value: f64,
    },
    /// Every outcome is the same.
    #[error("all {n} outcomes are {}: no curve can be fitted; include images the detector {}", if *detected { "detected" } else { "missed" }, if *detected { "misses (more occlusion)" } else { "finds (less occlusion)" })]
    AllSame {
        /// The common outcome.
        detected: bool,
        /// How many.
        n: usize,
    },
    /// Detections and misses are split by occlusion with no overlap: the likelihood
    /// grows without bound as the curve steepens.
    #[error("the outcomes are perfectly separated: every image with occlusion ≤ {below_pct} % was {}, every one ≥ {above_pct} % {}; the maximum-likelihood slope is infinite. Add images with occlusion between those values", if *detected_below { "detected" } else { "missed" }, if *detected_below { "missed" } else { "detected" })]
    Separated {
        /// Highest occlusion of the lower group.
        below_pct: f64,
        /// Lowest occlusion of the upper group.
        above_pct: f64,
        /// Whether the lower group was detected.
        detected_below: bool,
    },
    /// Fewer than 3 bins with data, or bin means without spread, for the binned fit.
    #[error("only {bins} occlusion bin(s) with data: the binned fit needs at least 3 (spread the occlusion wider)")]
    TooFewBins {
        /// How many bins hold data.
        bins: usize,
    },
    /// An iteration did not converge.
    #[error("the {method} did not converge")]
    NoConvergence {
        /// Which fit.
        method: &'static str,
    },
}

/// Both fits of one data set.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Number of outcomes.
    pub n: usize,
    /// Number detected.
    pub n_detected: usize,
    /// 1 % occlusion bins with data, in order.
    pub bins: Vec<Bin>,
    /// The paper's fit: least squares on bin means.
    pub binned: LsqFit,
    /// Maximum-likelihood logistic fit on the raw outcomes, with 95 % profile intervals.
    pub mle: MleFit,
}

/// Checks the outcomes: at least one, occlusion in 0–100, not all alike.
///
/// # Errors
/// [`FitError::Empty`], [`FitError::OutOfRange`], [`FitError::AllSame`].
pub fn check_outcomes(outcomes: &[Outcome]) -> Result<(), FitError> {
    if outcomes.is_empty() {
        return Err(FitError::Empty);
    }
    if let Some((index, o)) = outcomes
        .iter()
        .enumerate()
        .find(|(_, o)| !(0.0..=100.0).contains(&o.occlusion_pct))
    {
        return Err(FitError::OutOfRange {
            index,
            value: o.occlusion_pct,
        });
    }
    let detected = outcomes.iter().filter(|o| o.detected).count();
    if detected == 0 || detected == outcomes.len() {
        return Err(FitError::AllSame {
            detected: detected > 0,
            n: outcomes.len(),
        });
    }
    Ok(())
}

/// Runs both fits.
///
/// # Errors
/// Any [`FitError`] from checking the outcomes or from either fit.
pub fn calibrate(outcomes: &[Outcome]) -> Result<Calibration, FitError> {
    check_outcomes(outcomes)?;
    let mle = fit_logistic(outcomes)?;
    let (bins, binned) = binned_fit(outcomes)?;
    Ok(Calibration {
        n: outcomes.len(),
        n_detected: outcomes.iter().filter(|o| o.detected).count(),
        bins,
        binned,
        mle,
    })
}

/// Logistic function `1 / (1 + e^−z)`, without overflow.
pub(crate) fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(f: f64, d: bool) -> Outcome {
        Outcome {
            occlusion_pct: f,
            detected: d,
        }
    }

    #[test]
    fn bad_outcome_sets_are_refused() {
        assert_eq!(calibrate(&[]).unwrap_err(), FitError::Empty);
        let same = [o(1.0, true), o(50.0, true)];
        let e = calibrate(&same).unwrap_err();
        assert_eq!(
            e,
            FitError::AllSame {
                detected: true,
                n: 2
            }
        );
        assert!(e.to_string().contains("no curve can be fitted"));
        assert!(matches!(
            calibrate(&[o(101.0, true), o(2.0, false)]),
            Err(FitError::OutOfRange { index: 0, .. })
        ));
        let split = [o(1.0, true), o(10.0, true), o(20.0, false), o(30.0, false)];
        assert!(matches!(
            calibrate(&split),
            Err(FitError::Separated {
                detected_below: true,
                ..
            })
        ));
    }

    #[test]
    fn sigmoid_is_stable() {
        assert_eq!(sigmoid(0.0), 0.5);
        assert_eq!(sigmoid(-1e4), 0.0);
        assert_eq!(sigmoid(1e4), 1.0);
    }
}
