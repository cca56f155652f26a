//! What a zone brings to the model: its area, its detectability (one value or one per
//! calibration draw) and its true finds, which detections that may be false only estimate.

use super::*;

/// The true finds of a zone: what the detections say about how many of the items present
/// were found. Built by [`Finds::count`], [`Finds::expected`], [`Finds::distribution`],
/// [`Finds::thinned`], [`Finds::poisson_binomial`] or [`Finds::with_false_rate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finds {
    /// `(weight, count)` pairs, weights summing to 1, counts ascending.
    pub(super) components: Vec<(f64, f64)>,
    /// The weights are a likelihood of the count (false detections at a rate per area),
    /// to be weighed by the model's own distribution of finds, not a distribution.
    pub(super) likelihood: bool,
}

impl Finds {
    /// Exactly `n` true finds (every detection a real item).
    pub fn count(n: u64) -> Finds {
        Finds {
            components: vec![(1.0, n as f64)],
            likelihood: false,
        }
    }

    /// An expected count of true finds, e.g. detections × precision: taken as the count
    /// itself (the Gamma posterior's shape `α + n` needs no integer).
    ///
    /// # Errors
    /// [`RemainingError::BadFinds`] unless `n` is finite and ≥ 0.
    pub fn expected(n: f64) -> Result<Finds, RemainingError> {
        if n.is_finite() && n >= 0.0 {
            Ok(Finds {
                components: vec![(1.0, n)],
                likelihood: false,
            })
        } else {
            Err(RemainingError::BadFinds(format!(
                "an expected count must be finite and ≥ 0, not {n}"
            )))
        }
    }

    /// A distribution of the number of true finds: `pmf[k]` = P(k true finds), k = 0, 1, …
    /// (normalised here).
    ///
    /// # Errors
    /// [`RemainingError::BadFinds`] for a negative or non-finite weight, or all zero.
    pub fn distribution(pmf: &[f64]) -> Result<Finds, RemainingError> {
        if pmf.iter().any(|w| !w.is_finite() || *w < 0.0) {
            return Err(RemainingError::BadFinds(
                "probabilities must be finite and ≥ 0".into(),
            ));
        }
        let total: f64 = pmf.iter().sum();
        if total <= 0.0 {
            return Err(RemainingError::BadFinds("probabilities sum to 0".into()));
        }
        Ok(Finds {
            components: pmf
                .iter()
                .enumerate()
                .filter(|(_, w)| **w / total > MIN_WEIGHT)
                .map(|(k, w)| (w / total, k as f64))
                .collect(),
            likelihood: false,
        })
    }

    /// `detections` detections each real with probability `precision`:
    /// `Binomial(detections, precision)` true finds.
    ///
    /// # Errors
    /// [`RemainingError::BadFinds`] unless `precision` is in [0, 1].
    pub fn thinned(detections: u64, precision: f64) -> Result<Finds, RemainingError> {
        Finds::poisson_binomial(&vec![precision; detections as usize])
    }

    /// Detections each real with its own probability `p_real[i]`: the Poisson–binomial
    /// distribution of the number real (exact, by the product of the `(1 − p) + p·s`).
    ///
    /// # Errors
    /// [`RemainingError::BadFinds`] unless every probability is in [0, 1].
    pub fn poisson_binomial(p_real: &[f64]) -> Result<Finds, RemainingError> {
        if p_real.iter().any(|p| !(0.0..=1.0).contains(p)) {
            return Err(RemainingError::BadFinds(
                "a detection's probability of being real must lie in [0, 1]".into(),
            ));
        }
        let mut pmf = vec![1.0];
        for &p in p_real {
            let mut next = vec![0.0; pmf.len() + 1];
            for (k, w) in pmf.iter().enumerate() {
                next[k] += w * (1.0 - p);
                next[k + 1] += w * p;
            }
            pmf = next;
        }
        Finds::distribution(&pmf)
    }

    /// `detections` detections of which the false ones arise at `false_per_m2` per m²
    /// whatever the items (clutter: a Poisson count over the zone's `area_m2`): the true
    /// finds are n with likelihood `Poisson(detections − n; false_per_m2 · area_m2)`,
    /// which the model weighs by its own distribution of the finds in the zone. A lone
    /// detection in ground where items are rare is then most likely false, as it is.
    ///
    /// # Errors
    /// [`RemainingError::BadFinds`] unless the rate and the area are finite and ≥ 0.
    pub fn with_false_rate(
        detections: u64,
        false_per_m2: f64,
        area_m2: f64,
    ) -> Result<Finds, RemainingError> {
        let mean = false_per_m2 * area_m2;
        if !(mean.is_finite() && false_per_m2 >= 0.0 && area_m2 >= 0.0) {
            return Err(RemainingError::BadFinds(format!(
                "a false-detection rate and an area must be finite and ≥ 0, not {false_per_m2} and {area_m2}"
            )));
        }
        if mean == 0.0 {
            return Ok(Finds::count(detections));
        }
        // Poisson(j; mean) for j = detections − n false ones.
        let ln_pois = |j: u64| j as f64 * mean.ln() - mean - ln_gamma(j as f64 + 1.0);
        let ln_w: Vec<f64> = (0..=detections).map(|n| ln_pois(detections - n)).collect();
        let top = ln_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = ln_w.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        Ok(Finds {
            components: w
                .iter()
                .enumerate()
                .map(|(n, x)| (x / total, n as f64))
                .collect(),
            likelihood: true,
        })
    }

    /// The expected number of true finds (for [`Finds::with_false_rate`], under its
    /// likelihood's weights alone).
    pub fn mean(&self) -> f64 {
        self.components.iter().map(|(w, n)| w * n).sum()
    }

    /// `(weight, count)` pairs, weights summing to 1.
    pub fn components(&self) -> &[(f64, f64)] {
        &self.components
    }
}

/// What one zone brings: its area, how well it could be seen, what was truly found.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneEvidence {
    /// Area, m².
    pub area_m2: f64,
    /// The zone's mean detectability p̄ (0–1, area-weighted over the whole zone, unimaged
    /// ground counted as 0): one value, or one per shared calibration draw (the same
    /// number in every zone of a site; a single value stands for every draw). NaN is
    /// taken as 0, values above 1 as 1.
    pub detectability: Vec<f64>,
    /// The true finds.
    pub finds: Finds,
}

impl ZoneEvidence {
    /// p̄ under draw b (a single value stands for every draw), taken in [0, 1].
    pub fn p(&self, b: usize) -> f64 {
        let v = if self.detectability.len() == 1 {
            self.detectability[0]
        } else {
            self.detectability[b]
        };
        if v.is_nan() {
            0.0
        } else {
            v.clamp(0.0, 1.0)
        }
    }

    /// Whether nothing of the zone was seen: no area, or p̄ = 0 in every draw.
    pub fn not_imaged(&self) -> bool {
        !(self.area_m2.is_finite() && self.area_m2 > 0.0)
            || (0..self.detectability.len()).all(|b| self.p(b) <= 0.0)
    }
}
