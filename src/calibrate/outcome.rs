//! What the recall-curve fits take and refuse: one detection outcome per image, the
//! check that outcomes can be fitted, the fits' errors, and the logistic function both
//! fits use. Shared by [`fit`](super::fit), [`binned`](super::binned) and
//! [`mle`](super::mle), which import it and not each other.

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

    #[test]
    fn sigmoid_is_stable() {
        assert_eq!(sigmoid(0.0), 0.5);
        assert_eq!(sigmoid(-1e4), 0.0);
        assert_eq!(sigmoid(1e4), 1.0);
    }
}
