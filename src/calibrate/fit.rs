//! Fitting the recall curve `Recall(F) = 1 − 1/(1 + exp(k (F − X0)))` (paper Eq. 5) to
//! detection outcomes: the paper's binned least squares ([`binned`](super::binned)) and
//! the maximum-likelihood logistic fit ([`mle`](super::mle)), run together by
//! [`calibrate`].

use crate::calibrate::binned::{binned_fit, Bin, LsqFit};
use crate::calibrate::mle::{fit_logistic, MleFit};
use crate::calibrate::outcome::check_outcomes;
pub use crate::calibrate::outcome::{FitError, Outcome};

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
}
