//! What remains in each zone of a site, and how sure we are: "nothing found" weighed by
//! how well the ground could be seen (issue 30; DOMAIN.md, "What remains in a zone").
//!
//! # The model
//! For zone z of area `A_z` (m²), with mean detectability `p̄_z` (area-weighted over the
//! whole zone, unimaged ground counted as 0):
//! - items present `N_z ~ Poisson(λ_z A_z)`, the zone's density (items per m²) across the
//!   site's zones 0 with probability π (a zone with no item at all: most suspected ground
//!   is) and otherwise `λ_z ~ Gamma(α, β)` (shape α, rate β in m²);
//! - true finds `n_z ~ Binomial(N_z, p̄_z)`, so that, by Poisson thinning, the finds and the
//!   items remaining `R_z = N_z − n_z` are independent Poissons given λ_z:
//!   `n_z | λ_z ~ Poisson(λ_z A_z p̄_z)`, `R_z | λ_z ~ Poisson(λ_z A_z (1 − p̄_z))`;
//! - hence, for a zone that holds items, `λ_z | n_z ~ Gamma(α + n_z, β + A_z p̄_z)` and, in
//!   closed form, `R_z | n_z ~ NegativeBinomial(size α + n_z, q_z)`,
//!   `q_z = (β + A_z p̄_z) / (β + A_z)`: `E[R] = (α + n)(1 − q)/q`, `P(R ≥ 1) = 1 − q^(α+n)`,
//!   quantiles exact by summing the mass function; a zone with a find holds items, and
//!   one with none is empty with the posterior probability
//!   `π / (π + (1 − π) q₀^α)`, `q₀ = β / (β + A p̄)` (the chance of finding nothing there
//!   if it held items), so that `R_z | n_z = 0` is that mixture of 0 and
//!   `NB(α, q_z)`. An empty zone in bare ground (p̄ ≈ 1) is most likely clean, and if not,
//!   `q ≈ 1`: strong evidence of absence; the same empty zone under tall flowers
//!   (p̄ = 0.1) keeps most of the prior's contamination, and its expected remaining is
//!   well above 0.
//!
//! α and β come from one of:
//! - empirical Bayes over the site's zones ([`Hyper::EmpiricalBayes`]): the maximum of the
//!   zero-inflated negative-binomial marginal likelihood of the finds
//!   (`n_z = 0` with probability π, else `n_z ~ NB(α, β / (β + A_z p̄_z))`) times a weak
//!   hyperprior ([`Hyperprior`]: logit-normal on π, log-normal on α and on the mean
//!   density α/β), which keeps a site with few zones or no finds at all proper;
//! - the non-technical survey ([`Hyper::Given`], [`DensityGamma::from_range_per_ha`]: a
//!   range of items per ha as the central 90 % of the Gamma);
//! - a programme's sites pooled ([`fit_pooled`]: one fit over all their zones).
//!
//! # What goes in
//! - Detectability as draws ([`ZoneEvidence::detectability`]): one value for a map taken
//!   as it is, or one p̄ per shared draw of a field calibration (draw b is the same
//!   calibration draw in every zone, see [`crate::survey::calibrated`]). Each draw gets its
//!   own empirical-Bayes fit, and the zone's figures are those of the mixture of the
//!   draws' negative binomials, so the interval carries the calibration's uncertainty. A
//!   fit of its own per draw, rather than one shared fit, because a draw in which the
//!   detector sees half as well implies twice the items in the zones where nothing was
//!   found as much as in those with finds: a shared fit would scale only the latter.
//! - True finds, not detections ([`Finds`]): an integer count, an expected count (found ×
//!   precision), a distribution of the true finds (e.g. the Poisson–binomial of the
//!   per-detection probabilities that a detection is real), or the detections with false
//!   ones at a rate per area ([`Finds::with_false_rate`]). A distribution enters the
//!   empirical-Bayes likelihood as the expected log-likelihood over it and the figures as
//!   the mixture over it; a rate is a likelihood of the true finds, weighed by the
//!   model's own distribution of them. Prefer the rate where clutter is spread over the
//!   ground: a precision per detection takes a lone false detection in a clean zone as a
//!   find at that precision, and in the study (`bench/remaining`) that put P(at least one
//!   remains) 20 to 40 points above the share observed in most bins.
//!
//! # What comes out
//! Per zone ([`Remaining`]): expected remaining, its 95 % interval (the exact 2.5 and
//! 97.5 % points of the predictive distribution, widened to hold the expected value when
//! the distribution is so skewed that it lies outside them: see [`Remaining::interval_95`]),
//! P(at least one remains), and the same per hectare. E ≥ P(≥ 1) holds for any count; it
//! is kept exactly in floating point too. A zone with nothing imaged (p̄ = 0 in every draw,
//! or no area) has no finite figure: its figures are `None`, its status
//! [`Status::NotImaged`], and it ranks first ([`rank`]).
//!
//! # Where it builds on, and where it fails
//! The same reasoning as evidence-of-absence methods for wind-farm fatality monitoring
//! (Dalthorp, Huso & Dail 2017, *Evidence of Absence (v2.0) software user guide*, USGS
//! Data Series 1055; Dalthorp et al. 2018, *GenEst statistical models*, USGS Techniques and
//! Methods 7-A2): what was found is a thinned sample of what was there, thinned by a
//! detection probability estimated on trials. The Poisson (or negative-binomial) count
//! with binomial detection is the N-mixture model (Royle 2004, *Biometrics* 60:108–115);
//! the Gamma–Poisson prior fitted across areas by empirical Bayes is that of disease
//! mapping (Clayton & Kaldor 1987, *Biometrics* 43:671–681); zero inflation, for ground
//! with no item at all, is that of zero-inflated N-mixture and occupancy–abundance models
//! (Wenger & Freeman 2008, *Ecology* 89:2953–2959).
//!
//! It assumes zones independent given (α, β), items within a zone Poisson given the
//! density (a zone with clusters is more variable than that), and p̄ right for the items
//! actually there (items under the zone's worst cover are found less often than p̄
//! says). A map taken as it is, when field recall runs below it, makes every figure too
//! low; the simulation study (`bench/remaining`) measures how much.
//!
//! Pure computation: no I/O, deterministic (no random draws here at all).

use std::cmp::Ordering;

use serde::Serialize;
use statrs::function::gamma::{gamma_lr, ln_gamma};

/// Square metres per hectare.
pub const M2_PER_HA: f64 = 10_000.0;

/// Lower and upper probabilities of the 95 % interval.
const QUANTILES_95: [f64; 2] = [0.025, 0.975];

/// Mixture components lighter than this are left out of the figures.
const MIN_WEIGHT: f64 = 1e-12;

/// Beyond this many terms the quantile search stops (only inputs that are not numbers
/// get there).
const MAX_SCAN: u64 = 100_000_000;

/// Why figures cannot be made from the inputs.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RemainingError {
    /// A density range that is not `0 < low < high`, finite.
    #[error(
        "a density range needs 0 < low < high, both finite (got {low} to {high} items per ha)"
    )]
    BadRange {
        /// Low end, items per ha.
        low: f64,
        /// High end, items per ha.
        high: f64,
    },
    /// A density range too narrow or too wide for a Gamma with shape in [0.02, 10⁵].
    #[error("a density range of {low} to {high} items per ha is {what} for a Gamma prior; give a range whose ends differ by a factor between 1.02 and 10¹⁰")]
    RangeOutOfReach {
        /// Low end, items per ha.
        low: f64,
        /// High end, items per ha.
        high: f64,
        /// "too narrow" or "too wide".
        what: &'static str,
    },
    /// A Gamma with a shape or rate that is not positive and finite.
    #[error(
        "a density Gamma needs shape and rate > 0, finite (got shape {shape}, rate {rate_m2} m²)"
    )]
    BadDensity {
        /// Shape.
        shape: f64,
        /// Rate, m².
        rate_m2: f64,
    },
    /// Zones with different numbers of detectability draws.
    #[error("zone {zone} has {count} detectability draws where the others have {expected}: draws are shared across a site's zones")]
    DrawCount {
        /// Index of the zone.
        zone: usize,
        /// Its draws.
        count: usize,
        /// The others'.
        expected: usize,
    },
    /// A zone with no detectability value at all.
    #[error("zone {zone} has no detectability value (give one, or one per draw)")]
    NoDetectability {
        /// Index of the zone.
        zone: usize,
    },
    /// Finds that are not a count, an expected count or a distribution.
    #[error("finds: {0}")]
    BadFinds(String),
}

/// The distribution of densities across a site's zones: a share `empty` (π) of zones
/// holds no item at all (λ = 0); in the others `λ ~ Gamma(shape, rate_m2)`, λ in items per
/// m² (so `rate_m2` is in m²; their mean density is `shape / rate_m2`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DensityGamma {
    /// π, the share of zones with no item at all (0 for a plain Gamma).
    pub empty: f64,
    /// α, the shape: small when the contaminated zones differ widely in density.
    pub shape: f64,
    /// β, the rate, m².
    pub rate_m2: f64,
}

impl DensityGamma {
    /// A Gamma of the given shape and rate (m²), no zone empty for sure.
    ///
    /// # Errors
    /// [`RemainingError::BadDensity`] unless both are positive and finite.
    pub fn new(shape: f64, rate_m2: f64) -> Result<DensityGamma, RemainingError> {
        if shape.is_finite() && shape > 0.0 && rate_m2.is_finite() && rate_m2 > 0.0 {
            Ok(DensityGamma {
                empty: 0.0,
                shape,
                rate_m2,
            })
        } else {
            Err(RemainingError::BadDensity { shape, rate_m2 })
        }
    }

    /// The same with a share `empty` of zones holding no item at all.
    ///
    /// # Errors
    /// [`RemainingError::BadDensity`] unless `empty` is in [0, 1).
    pub fn with_empty(self, empty: f64) -> Result<DensityGamma, RemainingError> {
        if (0.0..1.0).contains(&empty) {
            Ok(DensityGamma { empty, ..self })
        } else {
            Err(RemainingError::BadDensity {
                shape: self.shape,
                rate_m2: self.rate_m2,
            })
        }
    }

    /// The Gamma with shape α and mean density `mean_per_m2`, no zone empty for sure.
    fn from_mean(shape: f64, mean_per_m2: f64) -> DensityGamma {
        DensityGamma {
            empty: 0.0,
            shape,
            rate_m2: shape / mean_per_m2,
        }
    }

    /// Mean density of the zones that hold items, per m² (the Gamma's mean).
    pub fn mean_per_m2(&self) -> f64 {
        self.shape / self.rate_m2
    }

    /// Mean density of the zones that hold items, per ha.
    pub fn mean_per_ha(&self) -> f64 {
        self.mean_per_m2() * M2_PER_HA
    }

    /// The density (items per ha) below which a share `p` of the zones that hold items
    /// lie.
    pub fn quantile_per_ha(&self, p: f64) -> f64 {
        gamma_quantile(self.shape, p) / self.rate_m2 * M2_PER_HA
    }

    /// The Gamma whose central 90 % runs from `low` to `high` items per ha (the
    /// non-technical survey's "between 50 and 2000 mines per hectare"): the shape makes
    /// the ratio of its 95 % and 5 % points `high / low`, the rate puts them in place.
    ///
    /// ```
    /// use clearsight::survey::remaining::DensityGamma;
    /// let g = DensityGamma::from_range_per_ha(50.0, 2000.0).unwrap();
    /// assert!((g.quantile_per_ha(0.05) - 50.0).abs() < 1e-6);
    /// assert!((g.quantile_per_ha(0.95) - 2000.0).abs() < 1e-4);
    /// ```
    ///
    /// # Errors
    /// [`RemainingError::BadRange`] unless `0 < low < high`, finite;
    /// [`RemainingError::RangeOutOfReach`] for a range no shape in [0.02, 10⁵] fits.
    pub fn from_range_per_ha(low: f64, high: f64) -> Result<DensityGamma, RemainingError> {
        if !(low.is_finite() && high.is_finite() && low > 0.0 && high > low) {
            return Err(RemainingError::BadRange { low, high });
        }
        let ratio = |a: f64| gamma_quantile(a, 0.95) / gamma_quantile(a, 0.05);
        let target = high / low;
        let (mut lo, mut hi) = (0.02f64.ln(), 1e5f64.ln());
        if ratio(lo.exp()) < target {
            return Err(RemainingError::RangeOutOfReach {
                low,
                high,
                what: "too wide",
            });
        }
        if ratio(hi.exp()) > target {
            return Err(RemainingError::RangeOutOfReach {
                low,
                high,
                what: "too narrow",
            });
        }
        // The ratio falls as the shape grows.
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if ratio(mid.exp()) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let shape = (0.5 * (lo + hi)).exp();
        let rate_m2 = gamma_quantile(shape, 0.05) / (low / M2_PER_HA);
        DensityGamma::new(shape, rate_m2)
    }
}

/// The `p` quantile of a Gamma(shape, rate 1): bisection on ln x of the regularised lower
/// incomplete gamma function.
fn gamma_quantile(shape: f64, p: f64) -> f64 {
    let (mut lo, mut hi) = (
        -800.0f64,
        10.0f64.max(2.0 * (shape + 10.0).ln() + shape.ln()),
    );
    while gamma_lr(shape, hi.exp()) < p {
        hi += 5.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gamma_lr(shape, mid.exp()) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-13 {
            break;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// The weak hyperprior of the empirical-Bayes fit: `logit π ~ N(logit_empty_mean,
/// logit_empty_sd²)`, `ln α ~ N(ln_shape_mean, ln_shape_sd²)` and
/// `ln(α/β) ~ N(ln_density_mean, ln_density_sd²)`, the mean density α/β in items per m².
/// It keeps the fit proper when the zones say little (few zones, or no finds: then the
/// density is as low as the area seen allows, and the share of empty zones as high, but
/// neither to the limit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Hyperprior {
    /// Mean of logit π, π the share of zones with no item at all.
    pub logit_empty_mean: f64,
    /// Standard deviation of logit π.
    pub logit_empty_sd: f64,
    /// Mean of ln α.
    pub ln_shape_mean: f64,
    /// Standard deviation of ln α.
    pub ln_shape_sd: f64,
    /// Mean of ln(mean density per m²).
    pub ln_density_mean: f64,
    /// Standard deviation of ln(mean density per m²).
    pub ln_density_sd: f64,
}

impl Default for Hyperprior {
    /// π centred on 1/2 within odds of e² = 7.4 at one standard deviation; α centred on 1
    /// (an exponential spread of densities) within a factor e² = 7.4 at one
    /// standard deviation; mean density centred on 0.01 per m² (100 per ha) within a
    /// factor e³ = 20 at one standard deviation (5 to 2000 per ha).
    fn default() -> Self {
        Hyperprior {
            logit_empty_mean: 0.0,
            logit_empty_sd: 2.0,
            ln_shape_mean: 0.0,
            ln_shape_sd: 2.0,
            ln_density_mean: 0.01f64.ln(),
            ln_density_sd: 3.0,
        }
    }
}

impl Hyperprior {
    /// The log density of the hyperprior at `[logit π, ln α, ln mean density]`, up to a
    /// constant.
    fn log_density(&self, theta: &[f64; 3]) -> f64 {
        let ze = (theta[0] - self.logit_empty_mean) / self.logit_empty_sd;
        let zs = (theta[1] - self.ln_shape_mean) / self.ln_shape_sd;
        let zd = (theta[2] - self.ln_density_mean) / self.ln_density_sd;
        -0.5 * (ze * ze + zs * zs + zd * zd)
    }
}

/// The true finds of a zone: what the detections say about how many of the items present
/// were found. Built by [`Finds::count`], [`Finds::expected`], [`Finds::distribution`],
/// [`Finds::thinned`], [`Finds::poisson_binomial`] or [`Finds::with_false_rate`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finds {
    /// `(weight, count)` pairs, weights summing to 1, counts ascending.
    components: Vec<(f64, f64)>,
    /// The weights are a likelihood of the count (false detections at a rate per area),
    /// to be weighed by the model's own distribution of finds, not a distribution.
    likelihood: bool,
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

/// Where the density distribution comes from.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Hyper {
    /// Empirical Bayes over the site's zones with this hyperprior.
    EmpiricalBayes(Hyperprior),
    /// Given: from the non-technical survey, or pooled over a programme's sites.
    Given(DensityGamma),
}

/// One zone's status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Figures made.
    Estimated,
    /// Nothing of the zone was imaged: no number remaining is ruled out.
    NotImaged,
}

/// What remains in one zone (issue 30: `zones[].estimate.remaining`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Remaining {
    /// Whether figures could be made.
    pub status: Status,
    /// Expected items remaining (present and not found); `None` when not imaged.
    pub expected: Option<f64>,
    /// 95 % interval of the number remaining: the exact 2.5 and 97.5 % points of its
    /// predictive distribution, `lo` lowered to ⌊expected⌋ or `hi` raised to
    /// ⌈expected⌉ when the expected value lies outside them (a count so skewed that its
    /// mean is beyond a quantile; in practice `hi` from 0 to 1 where nothing is likely to
    /// remain but something may): the interval then holds more than 95 %.
    pub interval_95: Option<[u64; 2]>,
    /// P(at least one item remains); never above `expected`.
    pub p_any: Option<f64>,
    /// `expected` per hectare.
    pub expected_per_ha: Option<f64>,
    /// `interval_95` per hectare.
    pub interval_95_per_ha: Option<[f64; 2]>,
    /// The exact 2.5 and 97.5 % points before any widening (diagnostic).
    #[serde(skip)]
    pub quantiles_95: Option<[u64; 2]>,
    /// The zone's area, m² (ranks zones not imaged among themselves).
    #[serde(skip)]
    pub area_m2: f64,
}

impl Remaining {
    /// The figures of ground with nothing imaged (of `area_m2`).
    pub fn not_imaged(area_m2: f64) -> Remaining {
        Remaining {
            status: Status::NotImaged,
            expected: None,
            interval_95: None,
            p_any: None,
            expected_per_ha: None,
            interval_95_per_ha: None,
            quantiles_95: None,
            area_m2,
        }
    }
}

/// A site's figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SiteRemaining {
    /// How the density distribution was found.
    pub source: DensitySource,
    /// The density distribution: the given one, or the fit at each zone's median p̄ over
    /// the draws (the fit of the one draw without a calibration).
    pub density: DensityGamma,
    /// Draws the figures mix.
    pub draws: usize,
    /// Per zone, in the order given.
    pub zones: Vec<Remaining>,
    /// The density distribution of each draw (one for every draw when given).
    #[serde(skip)]
    pub density_by_draw: Vec<DensityGamma>,
}

impl SiteRemaining {
    /// The sum of the zones' expected remaining; `None` when some zone is not imaged (no
    /// finite total exists).
    pub fn total_expected(&self) -> Option<f64> {
        self.zones.iter().map(|z| z.expected).sum()
    }
}

/// How the density distribution was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DensitySource {
    /// Empirical Bayes over the site's zones.
    EmpiricalBayes,
    /// Given by the caller (non-technical survey, or pooled over sites).
    Given,
}

/// A negative binomial on 0, 1, 2, …: `P(k) = Γ(k + size) / (Γ(size) k!) (1 − u)^size u^k`,
/// mean `size · u / (1 − u)`. `u = 1 − q` is the chance of "one more": `u = 0` is the
/// count 0 for sure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct NegBin {
    /// Size (real, > 0).
    pub size: f64,
    /// `1 − q` in [0, 1).
    pub u: f64,
}

impl NegBin {
    /// The mean, `size · u / (1 − u)`.
    pub fn mean(&self) -> f64 {
        self.size * self.u / (1.0 - self.u)
    }

    /// `P(count ≥ 1) = 1 − (1 − u)^size`.
    pub fn p_any(&self) -> f64 {
        -(self.size * (-self.u).ln_1p()).exp_m1()
    }
}

/// The posterior predictive of a zone's remaining items under one density distribution
/// and one p̄, for every component n of the finds, weighted as the finds are: with
/// `u = A(1 − p̄) / (β + A)`,
/// - n > 0: the zone holds items, `NB(size α + n, u)`;
/// - n = 0: the zone is empty with the posterior probability
///   `e = π / (π + (1 − π)(β / (β + A p̄))^α)` (nothing remains), else `NB(size α, u)`.
///
/// `p` is taken in [0, 1]. An expected count of finds above 0 counts as finds.
pub fn remaining_given(
    density: &DensityGamma,
    area_m2: f64,
    p: f64,
    finds: &Finds,
) -> Vec<(f64, NegBin)> {
    let p = p.clamp(0.0, 1.0);
    let u = area_m2 * (1.0 - p) / (density.rate_m2 + area_m2);
    let nothing = NegBin { size: 1.0, u: 0.0 };
    let weighted: Vec<(f64, f64)>;
    let components = if finds.likelihood {
        // The posterior of the true finds: the detections' likelihood times the model's
        // distribution of the finds.
        let (ln_empty, ln_full) = match density.empty {
            e if e > 0.0 => (e.ln(), (-e).ln_1p()),
            _ => (f64::NEG_INFINITY, 0.0),
        };
        let (alpha, m, lg) = (
            density.shape,
            density.mean_per_m2().ln(),
            ln_gamma(density.shape),
        );
        let e = area_m2 * p;
        let ln_w: Vec<f64> = finds
            .components
            .iter()
            .map(|&(w, n)| match e > 0.0 {
                true => w.ln() + ln_finds_pmf(ln_empty, ln_full, alpha, m, lg, e, n),
                false if n == 0.0 => 0.0,
                false => f64::NEG_INFINITY,
            })
            .collect();
        let top = ln_w.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let w: Vec<f64> = ln_w.iter().map(|l| (l - top).exp()).collect();
        let total: f64 = w.iter().sum();
        weighted = finds
            .components
            .iter()
            .zip(&w)
            .map(|(&(_, n), x)| (x / total, n))
            .collect();
        &weighted
    } else {
        &finds.components
    };
    let mut mix = Vec::with_capacity(components.len() + 1);
    for &(w, n) in components {
        let holds = NegBin {
            size: density.shape + n,
            u,
        };
        if n == 0.0 && density.empty > 0.0 {
            let none_if_full = (-density.shape * (area_m2 * p / density.rate_m2).ln_1p()).exp();
            let empty = density.empty / (density.empty + (1.0 - density.empty) * none_if_full);
            mix.push((w * empty, nothing));
            mix.push((w * (1.0 - empty), holds));
        } else {
            mix.push((w, holds));
        }
    }
    mix
}

/// Mean of a mixture `(weight, NB)`, weights summing to 1.
pub fn mixture_mean(mix: &[(f64, NegBin)]) -> f64 {
    mix.iter().map(|(w, c)| w * c.mean()).sum()
}

/// `P(count ≥ 1)` of a mixture.
pub fn mixture_p_any(mix: &[(f64, NegBin)]) -> f64 {
    mix.iter().map(|(w, c)| w * c.p_any()).sum()
}

/// The smallest k with `P(count ≤ k) ≥ q` for each q of `qs` (ascending, each in (0, 1)),
/// by summing the mixture's mass function from 0 in logarithms (exact to rounding; no
/// underflow of a first term that is tiny).
///
/// # Runtime
/// O(components × the largest quantile).
pub fn mixture_quantiles(mix: &[(f64, NegBin)], qs: &[f64]) -> Vec<u64> {
    let comps: Vec<&(f64, NegBin)> = mix.iter().filter(|(w, _)| *w > MIN_WEIGHT).collect();
    let total: f64 = comps.iter().map(|(w, _)| w).sum();
    let mut ln_pmf: Vec<f64> = comps.iter().map(|(_, c)| c.size * (-c.u).ln_1p()).collect();
    let ln_u: Vec<f64> = comps.iter().map(|(_, c)| c.u.ln()).collect();
    let mut out = Vec::with_capacity(qs.len());
    let mut cdf = 0.0;
    let mut k: u64 = 0;
    for &q in qs {
        loop {
            // P(count = k) summed in the mixture, then P(≤ k).
            let mass: f64 = comps
                .iter()
                .zip(&ln_pmf)
                .map(|((w, _), l)| w * l.exp())
                .sum::<f64>()
                / total;
            let next = cdf + mass;
            // Rounding can leave the total a hair below 1: a tail that can hold no more
            // mass ends the search.
            if next >= q || (mass == 0.0 && k > 0 && 1.0 - next < 1e-12) || k >= MAX_SCAN {
                out.push(k);
                break;
            }
            cdf = next;
            for ((l, lu), (_, c)) in ln_pmf.iter_mut().zip(&ln_u).zip(&comps) {
                *l += ((k as f64 + c.size) / (k as f64 + 1.0)).ln() + lu;
            }
            k += 1;
        }
    }
    out
}

/// The per-zone figures from a mixture of the zone's predictive distributions.
fn figures(mix: &[(f64, NegBin)], area_m2: f64) -> Remaining {
    let expected = mixture_mean(mix);
    // E ≥ P(≥ 1) for any count; the min only guards the last bit of rounding.
    let p_any = mixture_p_any(mix).min(expected);
    let q = mixture_quantiles(mix, &QUANTILES_95);
    let lo = q[0].min(expected.floor() as u64);
    let hi = q[1].max(expected.ceil() as u64);
    let ha = area_m2 / M2_PER_HA;
    Remaining {
        status: Status::Estimated,
        expected: Some(expected),
        interval_95: Some([lo, hi]),
        p_any: Some(p_any),
        expected_per_ha: Some(expected / ha),
        interval_95_per_ha: Some([lo as f64 / ha, hi as f64 / ha]),
        quantiles_95: Some([q[0], q[1]]),
        area_m2,
    }
}

/// A zone as the empirical-Bayes fit sees it: effective area `A p̄` and the finds.
#[derive(Debug, Clone, Copy)]
struct FitZone<'a> {
    effective_m2: f64,
    finds: &'a [(f64, f64)],
    likelihood: bool,
}

/// `ln(e^x + e^y)` without overflow.
fn log_add(x: f64, y: f64) -> f64 {
    let top = x.max(y);
    if top == f64::NEG_INFINITY {
        return top;
    }
    top + ((x - top).exp() + (y - top).exp()).ln()
}

/// The parameters of the fit on the unconstrained scale: `[logit π, ln α, ln μ]`.
type Theta = [f64; 3];

/// `ln π` and `ln(1 − π)` for `t = logit π`.
fn ln_shares(t: f64) -> (f64, f64) {
    // ln σ(t) = −ln(1 + e^(−t)), ln(1 − σ(t)) = −ln(1 + e^t).
    let ln_sigma = |x: f64| {
        if x > 0.0 {
            -(-x).exp().ln_1p()
        } else {
            x - x.exp().ln_1p()
        }
    };
    (ln_sigma(t), ln_sigma(-t))
}

/// `ln P(n finds)` in a zone of effective area E (the full zero-inflated negative
/// binomial), from `ln π`, `ln(1 − π)`, α, `ln μ`, `lnΓ(α)`.
fn ln_finds_pmf(
    ln_empty: f64,
    ln_full: f64,
    alpha: f64,
    m: f64,
    lg_alpha: f64,
    e: f64,
    n: f64,
) -> f64 {
    let x = m.exp() * e;
    let ln_none = -alpha * (x / alpha).ln_1p();
    if n == 0.0 {
        log_add(ln_empty, ln_full + ln_none)
    } else {
        ln_full + ln_gamma(alpha + n) - lg_alpha - ln_gamma(n + 1.0)
            + ln_none
            + n * (m + e.ln() - (alpha + x).ln())
    }
}

/// The log marginal likelihood of the zones at `[logit π, ln α, ln μ]`, up to a constant:
/// per zone the expected (over its finds) log of the zero-inflated negative binomial:
/// `ln(π + (1 − π)(1 + μE/α)^(−α))` for no find, and for n finds
/// `ln(1 − π) + lnΓ(α + n) − lnΓ(α) − α ln(1 + μE/α) + n ln μ − n ln(α + μE)`,
/// E = A p̄ (written to lose nothing when α is large).
fn log_marginal(zones: &[FitZone], theta: &Theta) -> f64 {
    let [t, a, m] = *theta;
    let (alpha, mu) = (a.exp(), m.exp());
    let (ln_empty, ln_full) = ln_shares(t);
    let lg_alpha = ln_gamma(alpha);
    zones
        .iter()
        .map(|z| {
            let x = mu * z.effective_m2;
            let ln_none = -alpha * (x / alpha).ln_1p();
            if z.likelihood {
                // ln Σ_n w_n P(n): the detections' likelihood.
                return z
                    .finds
                    .iter()
                    .map(|&(w, n)| {
                        w.ln()
                            + ln_finds_pmf(ln_empty, ln_full, alpha, m, lg_alpha, z.effective_m2, n)
                    })
                    .fold(f64::NEG_INFINITY, log_add);
            }
            z.finds
                .iter()
                .map(|&(w, n)| {
                    let l = if n == 0.0 {
                        log_add(ln_empty, ln_full + ln_none)
                    } else {
                        ln_full + ln_gamma(alpha + n) - lg_alpha
                            + ln_none
                            + n * (m - (alpha + x).ln())
                    };
                    w * l
                })
                .sum::<f64>()
        })
        .sum()
}

/// The objective of the fit: log marginal likelihood plus log hyperprior.
fn log_posterior(zones: &[FitZone], prior: &Hyperprior, theta: &Theta) -> f64 {
    log_marginal(zones, theta) + prior.log_density(theta)
}

/// Nelder–Mead maximisation of `f` from `start`, initial simplex steps `step`, until the
/// simplex's values agree to 10⁻¹¹ or 4000 evaluations.
fn nelder_mead(f: &dyn Fn(&Theta) -> f64, start: Theta, step: f64) -> Theta {
    let mut simplex: Vec<(Theta, f64)> = (0..4)
        .map(|i| {
            let mut p = start;
            if i > 0 {
                p[i - 1] += step;
            }
            (p, f(&p))
        })
        .collect();
    let mut evaluations = 4;
    let along = |a: &Theta, b: &Theta, k: f64| -> Theta {
        [
            a[0] + k * (b[0] - a[0]),
            a[1] + k * (b[1] - a[1]),
            a[2] + k * (b[2] - a[2]),
        ]
    };
    while evaluations < 4000 {
        // Best first.
        simplex.sort_by(|x, y| y.1.total_cmp(&x.1));
        if (simplex[0].1 - simplex[3].1).abs() < 1e-11 {
            break;
        }
        let mut centroid = [0.0; 3];
        for (p, _) in &simplex[..3] {
            for d in 0..3 {
                centroid[d] += p[d] / 3.0;
            }
        }
        let worst = simplex[3];
        let reflected = along(&centroid, &worst.0, -1.0);
        let fr = f(&reflected);
        evaluations += 1;
        if fr > simplex[0].1 {
            let expanded = along(&centroid, &worst.0, -2.0);
            let fe = f(&expanded);
            evaluations += 1;
            simplex[3] = if fe > fr {
                (expanded, fe)
            } else {
                (reflected, fr)
            };
        } else if fr > simplex[2].1 {
            simplex[3] = (reflected, fr);
        } else {
            let contracted = if fr > worst.1 {
                along(&centroid, &reflected, 0.5)
            } else {
                along(&centroid, &worst.0, 0.5)
            };
            let fc = f(&contracted);
            evaluations += 1;
            if fc > worst.1.max(fr) {
                simplex[3] = (contracted, fc);
            } else {
                let best = simplex[0].0;
                for v in simplex.iter_mut().skip(1) {
                    v.0 = along(&best, &v.0, 0.5);
                    v.1 = f(&v.0);
                }
                evaluations += 3;
            }
        }
    }
    simplex.sort_by(|x, y| y.1.total_cmp(&x.1));
    simplex[0].0
}

/// The density distribution at `[logit π, ln α, ln μ]`.
fn from_theta(theta: &Theta) -> DensityGamma {
    let mut g = DensityGamma::from_mean(theta[1].exp(), theta[2].exp());
    g.empty = ln_shares(theta[0]).0.exp();
    g
}

/// `[logit π, ln α, ln μ]` of a density distribution.
fn to_theta(g: &DensityGamma) -> Theta {
    let empty = g.empty.clamp(1e-12, 1.0 - 1e-12);
    [
        (empty / (1.0 - empty)).ln(),
        g.shape.ln(),
        g.mean_per_m2().ln(),
    ]
}

/// The empirical-Bayes fit of the density distribution to `zones` (imaged ones only):
/// the maximum over `[logit π, ln α, ln μ]` of the marginal likelihood times the
/// hyperprior. From `start`, Nelder–Mead (restarted once from where it stops); without
/// one, from the best point of a coarse grid (logit π and ln α in steps of 1.5 over
/// [−6, 6], ln μ in steps of 1 over ±9 about the hyperprior's centre). With no imaged
/// zone, the hyperprior's centre.
fn fit_draw(zones: &[FitZone], prior: &Hyperprior, start: Option<&DensityGamma>) -> DensityGamma {
    let f = |theta: &Theta| log_posterior(zones, prior, theta);
    let centre = [
        prior.logit_empty_mean,
        prior.ln_shape_mean,
        prior.ln_density_mean,
    ];
    if zones.is_empty() {
        return from_theta(&centre);
    }
    let (first, step) = match start {
        Some(g) => (to_theta(g), 0.25),
        None => {
            let mut best = (centre, f(&centre));
            for i in 0..=8 {
                for j in 0..=8 {
                    for k in 0..=18 {
                        let theta = [
                            -6.0 + 1.5 * i as f64,
                            -6.0 + 1.5 * j as f64,
                            prior.ln_density_mean - 9.0 + k as f64,
                        ];
                        let v = f(&theta);
                        if v > best.1 {
                            best = (theta, v);
                        }
                    }
                }
            }
            (best.0, 1.0)
        }
    };
    let once = nelder_mead(&f, first, step);
    from_theta(&nelder_mead(&f, once, 0.05))
}

/// The zones at draw b as the fit takes them: imaged zones only.
fn fit_zones(zones: &[ZoneEvidence], b: usize) -> Vec<FitZone<'_>> {
    zones
        .iter()
        .filter(|z| !z.not_imaged())
        .map(|z| FitZone {
            effective_m2: z.area_m2 * z.p(b),
            finds: &z.finds.components,
            likelihood: z.finds.likelihood,
        })
        .filter(|z| z.effective_m2 > 0.0)
        .collect()
}

/// Checks the zones' draws; returns how many draws there are.
fn draw_count(zones: &[ZoneEvidence]) -> Result<usize, RemainingError> {
    let mut draws = 1;
    for (i, z) in zones.iter().enumerate() {
        match z.detectability.len() {
            0 => return Err(RemainingError::NoDetectability { zone: i }),
            1 => {}
            n if draws == 1 => draws = n,
            n if n != draws => {
                return Err(RemainingError::DrawCount {
                    zone: i,
                    count: n,
                    expected: draws,
                })
            }
            _ => {}
        }
    }
    Ok(draws)
}

/// Each zone's median p̄ over the draws, as one-value evidence.
fn medians(zones: &[ZoneEvidence]) -> Vec<ZoneEvidence> {
    zones
        .iter()
        .map(|z| {
            let mut p: Vec<f64> = (0..z.detectability.len()).map(|b| z.p(b)).collect();
            p.sort_by(f64::total_cmp);
            ZoneEvidence {
                area_m2: z.area_m2,
                detectability: vec![p[p.len() / 2]],
                finds: z.finds.clone(),
            }
        })
        .collect()
}

/// The empirical-Bayes density distribution of a site (or of any set of zones), at each
/// zone's median p̄ over its draws.
///
/// # Errors
/// As [`remaining`].
pub fn fit_density(
    zones: &[ZoneEvidence],
    prior: &Hyperprior,
) -> Result<DensityGamma, RemainingError> {
    draw_count(zones)?;
    let med = medians(zones);
    Ok(fit_draw(&fit_zones(&med, 0), prior, None))
}

/// One density distribution for a programme's sites: the empirical-Bayes fit over all
/// their zones together (zones of every site exchangeable), at each zone's median p̄.
/// Pass it to [`remaining`] as [`Hyper::Given`] for each site.
///
/// # Errors
/// As [`remaining`], for any site.
pub fn fit_pooled(
    sites: &[&[ZoneEvidence]],
    prior: &Hyperprior,
) -> Result<DensityGamma, RemainingError> {
    let mut all = Vec::new();
    for s in sites {
        draw_count(s)?;
        all.extend(medians(s));
    }
    Ok(fit_draw(&fit_zones(&all, 0), prior, None))
}

/// What remains in each zone of a site.
///
/// Per draw b: the density distribution (given, or fitted by empirical Bayes to the
/// zones' p̄ under b), and each zone's predictive `NB(α_b + n, u_b)` mixed over its finds;
/// a zone's figures are those of the equal-weight mixture over the draws.
///
/// ```
/// use clearsight::survey::remaining::{remaining, Finds, Hyper, Hyperprior, ZoneEvidence};
/// let zone = |p: f64, n: u64| ZoneEvidence {
///     area_m2: 100.0,
///     detectability: vec![p],
///     finds: Finds::count(n),
/// };
/// let site = [zone(0.10, 0), zone(0.99, 1), zone(0.99, 0), zone(0.60, 2)];
/// let r = remaining(&site, &Hyper::EmpiricalBayes(Hyperprior::default())).unwrap();
/// // Nothing found under dense cover is not nothing there.
/// assert!(r.zones[0].expected.unwrap() > r.zones[2].expected.unwrap());
/// ```
///
/// # Errors
/// [`RemainingError::NoDetectability`] for a zone without a detectability value,
/// [`RemainingError::DrawCount`] for zones with different numbers of draws.
///
/// # Runtime
/// Per draw, one fit (about 100 profile evaluations, each O(zones)); per zone,
/// O(draws × finds' support × upper quantile) for the quantiles.
pub fn remaining(zones: &[ZoneEvidence], hyper: &Hyper) -> Result<SiteRemaining, RemainingError> {
    let draws = draw_count(zones)?;
    let (source, density, by_draw) = match hyper {
        Hyper::Given(g) => (DensitySource::Given, *g, vec![*g; draws]),
        Hyper::EmpiricalBayes(prior) => {
            let central = fit_density(zones, prior)?;
            let by_draw: Vec<DensityGamma> = if draws == 1 {
                vec![central]
            } else {
                (0..draws)
                    .map(|b| fit_draw(&fit_zones(zones, b), prior, Some(&central)))
                    .collect()
            };
            (DensitySource::EmpiricalBayes, central, by_draw)
        }
    };
    let figures = zones
        .iter()
        .map(|z| {
            if z.not_imaged() {
                return Remaining::not_imaged(z.area_m2);
            }
            let w = 1.0 / draws as f64;
            let mix: Vec<(f64, NegBin)> = by_draw
                .iter()
                .enumerate()
                .flat_map(|(b, g)| {
                    remaining_given(g, z.area_m2, z.p(b), &z.finds)
                        .into_iter()
                        .map(move |(v, c)| (v * w, c))
                })
                .collect();
            figures(&mix, z.area_m2)
        })
        .collect();
    Ok(SiteRemaining {
        source,
        density,
        draws,
        zones: figures,
        density_by_draw: by_draw,
    })
}

/// Which figure orders the zones for clearance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RankBy {
    /// Expected remaining per hectare (the default: clearing costs area).
    #[default]
    RemainingPerHa,
    /// Expected remaining.
    Remaining,
    /// P(at least one remains).
    PAny,
}

impl RankBy {
    /// Every choice, in the order the CLI lists them.
    pub const ALL: [RankBy; 3] = [RankBy::RemainingPerHa, RankBy::Remaining, RankBy::PAny];

    /// The name, as the CLI, summary.json and the page spell it.
    pub fn name(self) -> &'static str {
        match self {
            RankBy::RemainingPerHa => "remaining-per-ha",
            RankBy::Remaining => "remaining",
            RankBy::PAny => "p-any",
        }
    }
}

impl std::str::FromStr for RankBy {
    type Err = String;

    fn from_str(s: &str) -> Result<RankBy, String> {
        RankBy::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| {
                format!("unknown ranking '{s}': choose remaining-per-ha, remaining or p-any")
            })
    }
}

/// The clearance order: indices into `zones`, most urgent first. Zones not imaged come
/// first (larger first: more ground where anything may be), then zones by the figure `by`
/// names, descending, ties by the upper end of the 95 % interval (per ha for
/// `RemainingPerHa`), then by position, so that the order is total and deterministic.
pub fn rank(zones: &[Remaining], by: RankBy) -> Vec<usize> {
    let key = |z: &Remaining| match by {
        RankBy::RemainingPerHa => (z.expected_per_ha, z.interval_95_per_ha.map(|i| i[1])),
        RankBy::Remaining => (z.expected, z.interval_95.map(|i| i[1] as f64)),
        RankBy::PAny => (z.p_any, z.interval_95.map(|i| i[1] as f64)),
    };
    let descending = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(x), Some(y)) => y.total_cmp(&x),
        (Some(_), None) => Ordering::Less,
        (None, Some(_)) => Ordering::Greater,
        (None, None) => Ordering::Equal,
    };
    let mut order: Vec<usize> = (0..zones.len()).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (&zones[i], &zones[j]);
        let unimaged = |z: &Remaining| z.status == Status::NotImaged;
        unimaged(b)
            .cmp(&unimaged(a))
            .then_with(|| match unimaged(a) {
                true => b.area_m2.total_cmp(&a.area_m2),
                false => {
                    let (ka, kb) = (key(a), key(b));
                    descending(ka.0, kb.0).then_with(|| descending(ka.1, kb.1))
                }
            })
            .then_with(|| i.cmp(&j))
    });
    order
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Gamma as GammaDist, Poisson};
    use statrs::distribution::{Binomial, Discrete, NegativeBinomial};
    use statrs::function::beta::beta_reg;

    fn zone(area_m2: f64, p: f64, n: u64) -> ZoneEvidence {
        ZoneEvidence {
            area_m2,
            detectability: vec![p],
            finds: Finds::count(n),
        }
    }

    fn eb() -> Hyper {
        Hyper::EmpiricalBayes(Hyperprior::default())
    }

    /// ln C(n, k).
    fn ln_choose(n: u64, k: u64) -> f64 {
        ln_gamma(n as f64 + 1.0) - ln_gamma(k as f64 + 1.0) - ln_gamma((n - k) as f64 + 1.0)
    }

    /// P(R = r | n found), r = 0..len, straight from the joint of λ (0 with probability
    /// π, else Gamma(α, β)), N ~ Poisson(λA), n ~ Binomial(N, p): the λ integral by the
    /// trapezoid rule in ln λ, then normalised over r.
    fn brute_force_remaining(g: DensityGamma, area: f64, p: f64, n: u64, len: usize) -> Vec<f64> {
        let w = brute_force_joint(g, area, p, n, len);
        let total: f64 = w.iter().sum();
        w.iter().map(|x| x / total).collect()
    }

    /// P(n found, R = r), r = 0..len, as [`brute_force_remaining`] sums it, unnormalised
    /// over r (a probability of the joint).
    fn brute_force_joint(g: DensityGamma, area: f64, p: f64, n: u64, len: usize) -> Vec<f64> {
        let (alpha, beta) = (g.shape, g.rate_m2);
        let centre = (g.mean_per_m2()).ln();
        let (t0, t1) = (centre - 60.0 / alpha.min(1.0), centre + 8.0);
        let steps = 20_000;
        let h = (t1 - t0) / steps as f64;
        // The terms of ln[Poisson(n + r; λA) Binomial(n; n + r, p)] that do not hold λ.
        let constant: Vec<f64> = (0..len as u64)
            .map(|r| {
                let big_n = n + r;
                -ln_gamma(big_n as f64 + 1.0)
                    + ln_choose(big_n, n)
                    + n as f64 * p.ln()
                    + r as f64 * (1.0 - p).ln()
            })
            .collect();
        let mut w = vec![0.0; len];
        for i in 0..=steps {
            let t = t0 + i as f64 * h;
            let lambda = t.exp();
            let ln_gamma_pdf =
                alpha * beta.ln() - ln_gamma(alpha) + (alpha - 1.0) * t - beta * lambda;
            let trap = if i == 0 || i == steps { 0.5 } else { 1.0 };
            let ln_mean = (lambda * area).ln();
            for (r, wr) in w.iter_mut().enumerate() {
                let big_n = (n + r as u64) as f64;
                let ln_pois = big_n * ln_mean - lambda * area;
                *wr += trap * h * (ln_gamma_pdf + ln_pois + constant[r] + t).exp();
            }
        }
        // P(n, R = r) = (1 − π) P(n, R = r | λ ~ Gamma) + π 1{n = r = 0}.
        w.iter_mut().for_each(|x| *x *= 1.0 - g.empty);
        if n == 0 {
            w[0] += g.empty;
        }
        w
    }

    /// The smallest k with Σ_{j ≤ k} pmf[j] ≥ q.
    fn quantile_of(pmf: &[f64], q: f64) -> u64 {
        let mut cdf = 0.0;
        for (k, p) in pmf.iter().enumerate() {
            cdf += p;
            if cdf >= q {
                return k as u64;
            }
        }
        panic!("the pmf holds less than {q}");
    }

    #[test]
    fn closed_form_matches_the_joint_summed_by_brute_force() {
        let cases = [
            // (π, α, β m², area m², p̄, n)
            (0.0, 0.6, 20.0, 100.0, 0.1, 0),
            (0.5, 0.6, 20.0, 100.0, 0.1, 0),
            (0.5, 0.6, 20.0, 100.0, 0.99, 1),
            (0.3, 1.5, 8.0, 50.0, 0.6, 2),
            (0.7, 1.5, 8.0, 50.0, 0.6, 0),
            (0.0, 0.3, 30.0, 100.0, 0.3, 4),
            (0.2, 3.0, 40.0, 200.0, 0.9, 7),
        ];
        for (empty, alpha, beta, area, p, n) in cases {
            let g = DensityGamma::new(alpha, beta)
                .unwrap()
                .with_empty(empty)
                .unwrap();
            let pmf = brute_force_remaining(g, area, p, n, 400);
            let mean: f64 = pmf.iter().enumerate().map(|(r, w)| r as f64 * w).sum();
            let mix = remaining_given(&g, area, p, &Finds::count(n));
            let case = format!("π {empty}, α {alpha}, β {beta}, A {area}, p {p}, n {n}");
            assert!(
                (mixture_mean(&mix) - mean).abs() < 1e-6 * mean.max(1.0),
                "{case}: {} vs {mean}",
                mixture_mean(&mix)
            );
            assert!(
                (mixture_p_any(&mix) - (1.0 - pmf[0])).abs() < 1e-7,
                "{case}: {} vs {}",
                mixture_p_any(&mix),
                1.0 - pmf[0]
            );
            let levels = [0.025, 0.1, 0.5, 0.9, 0.975];
            let exact: Vec<u64> = levels.iter().map(|&q| quantile_of(&pmf, q)).collect();
            assert_eq!(mixture_quantiles(&mix, &levels), exact, "{case}");
        }
    }

    #[test]
    fn mixture_quantiles_match_the_incomplete_beta_cdf() {
        // P(NB(size, u) ≤ k) = I_{1 − u}(size, k + 1).
        let mix = vec![
            (0.5, NegBin { size: 0.7, u: 0.9 }),
            (0.3, NegBin { size: 3.2, u: 0.4 }),
            (
                0.2,
                NegBin {
                    size: 12.0,
                    u: 0.97,
                },
            ),
        ];
        let cdf = |k: u64| -> f64 {
            mix.iter()
                .map(|(w, c)| w * beta_reg(c.size, k as f64 + 1.0, 1.0 - c.u))
                .sum()
        };
        for q in [0.01, 0.025, 0.3, 0.5, 0.8, 0.975, 0.999] {
            let mut k = 0;
            while cdf(k) < q {
                k += 1;
            }
            assert_eq!(mixture_quantiles(&mix, &[q]), vec![k], "q = {q}");
        }
        let mean = 0.5 * 0.7 * 9.0 + 0.3 * 3.2 * 0.4 / 0.6 + 0.2 * 12.0 * 0.97 / 0.03;
        assert!((mixture_mean(&mix) - mean).abs() < 1e-9);
        // A first term far below the smallest double: NB(400, 0.9) has P(0) = 0.1⁴⁰⁰.
        let far = [(
            1.0,
            NegBin {
                size: 400.0,
                u: 0.9,
            },
        )];
        let median = mixture_quantiles(&far, &[0.5])[0];
        let mut k = 0;
        while beta_reg(400.0, k as f64 + 1.0, 0.1) < 0.5 {
            k += 1;
        }
        assert_eq!(median, k);
    }

    #[test]
    fn log_marginal_differs_as_the_negative_binomial_likelihood_does() {
        // The fit's objective drops constants; its differences between parameter values
        // must be those of the zero-inflated Σ ln NB(n_z; α, β / (β + A p̄)) from statrs.
        let zones = [zone(100.0, 0.3, 0), zone(80.0, 0.9, 5), zone(150.0, 0.6, 2)];
        let fz = fit_zones(&zones, 0);
        let statrs_ll = |empty: f64, alpha: f64, mu: f64| -> f64 {
            let beta = alpha / mu;
            zones
                .iter()
                .map(|z| {
                    let e = z.area_m2 * z.p(0);
                    let n = z.finds.mean() as u64;
                    let nb = NegativeBinomial::new(alpha, beta / (beta + e)).unwrap();
                    match n {
                        0 => (empty + (1.0 - empty) * nb.pmf(0)).ln(),
                        _ => (1.0 - empty).ln() + nb.ln_pmf(n),
                    }
                })
                .sum()
        };
        let theta = |e: f64, a: f64, m: f64| [(e / (1.0 - e)).ln(), a.ln(), m.ln()];
        let points: [(f64, f64, f64); 4] = [
            (0.5, 0.5, 0.02),
            (0.1, 2.0, 0.05),
            (0.9, 0.1, 0.001),
            (0.01, 30.0, 0.3),
        ];
        for &(e1, a1, m1) in &points {
            for &(e2, a2, m2) in &points {
                let ours =
                    log_marginal(&fz, &theta(e1, a1, m1)) - log_marginal(&fz, &theta(e2, a2, m2));
                let theirs = statrs_ll(e1, a1, m1) - statrs_ll(e2, a2, m2);
                assert!(
                    (ours - theirs).abs() < 1e-8,
                    "{e1} {a1} {m1} / {e2} {a2} {m2}: {ours} vs {theirs}"
                );
            }
        }
    }

    /// The maximum of the objective over a grid of [logit π, ln α, ln μ], then finer grids
    /// around the best point.
    fn grid_search(zones: &[FitZone], prior: &Hyperprior) -> (f64, Theta) {
        let mut best = (f64::NEG_INFINITY, [0.0; 3]);
        let mut lo = [-8.0, -8.0, -14.0];
        let mut hi = [8.0, 8.0, 2.0];
        let steps = 64;
        for _ in 0..4 {
            for i in 0..=steps {
                for j in 0..=steps {
                    for k in 0..=steps {
                        let at =
                            |d: usize, x: usize| lo[d] + (hi[d] - lo[d]) * x as f64 / steps as f64;
                        let theta = [at(0, i), at(1, j), at(2, k)];
                        let v = log_posterior(zones, prior, &theta);
                        if v > best.0 {
                            best = (v, theta);
                        }
                    }
                }
            }
            for d in 0..3 {
                let half = 3.0 * (hi[d] - lo[d]) / steps as f64;
                (lo[d], hi[d]) = (best.1[d] - half, best.1[d] + half);
            }
        }
        best
    }

    #[test]
    fn empirical_bayes_finds_the_grid_maximum() {
        let prior = Hyperprior::default();
        let sites: Vec<Vec<ZoneEvidence>> = vec![
            // Mostly empty, a few dense.
            vec![
                zone(100.0, 0.9, 0),
                zone(100.0, 0.9, 0),
                zone(120.0, 0.6, 9),
                zone(80.0, 0.3, 0),
                zone(100.0, 0.99, 14),
                zone(60.0, 0.1, 1),
                zone(100.0, 0.9, 0),
                zone(100.0, 0.6, 3),
            ],
            // Nothing found anywhere: the fit stays proper.
            vec![
                zone(100.0, 0.99, 0),
                zone(100.0, 0.1, 0),
                zone(200.0, 0.6, 0),
            ],
            // Even counts: a large α (little spread), no zone empty.
            vec![
                zone(100.0, 0.8, 20),
                zone(100.0, 0.8, 22),
                zone(100.0, 0.8, 19),
                zone(100.0, 0.8, 21),
            ],
        ];
        for (s, zones) in sites.iter().enumerate() {
            let fz = fit_zones(zones, 0);
            let fit = fit_draw(&fz, &prior, None);
            let ours = log_posterior(&fz, &prior, &to_theta(&fit));
            let (grid, at) = grid_search(&fz, &prior);
            assert!(ours >= grid - 1e-9, "site {s}: {ours} < grid {grid}");
            let theta = to_theta(&fit);
            for d in 0..3 {
                assert!(
                    (theta[d] - at[d]).abs() < 0.02,
                    "site {s}: {theta:?} vs {at:?}"
                );
            }
        }
        // Nothing found under good cover says the ground is clean, or nearly so.
        let none = fit_draw(&fit_zones(&sites[1], 0), &prior, None);
        assert!(
            none.empty > 0.5 || none.mean_per_m2() < prior.ln_density_mean.exp() / 5.0,
            "{none:?}"
        );
    }

    #[test]
    fn pooled_sites_recover_the_density_distribution() {
        // 3000 zones drawn from the model itself: 40 % empty, the others
        // λ ~ Gamma(1.5, mean 0.05 per m²).
        let truth = DensityGamma::from_mean(1.5, 0.05).with_empty(0.4).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(30);
        let gamma = GammaDist::new(truth.shape, 1.0 / truth.rate_m2).unwrap();
        let sites: Vec<Vec<ZoneEvidence>> = (0..10)
            .map(|_| {
                (0..300)
                    .map(|i| {
                        let p = 0.1 + 0.9 * (i % 10) as f64 / 9.0;
                        let empty = rand::Rng::random::<f64>(&mut rng) < truth.empty;
                        let lambda: f64 = if empty { 0.0 } else { gamma.sample(&mut rng) };
                        let mean = lambda * 100.0 * p;
                        let n = if mean > 0.0 {
                            Poisson::new(mean).unwrap().sample(&mut rng)
                        } else {
                            0.0
                        };
                        zone(100.0, p, n as u64)
                    })
                    .collect()
            })
            .collect();
        let refs: Vec<&[ZoneEvidence]> = sites.iter().map(|s| s.as_slice()).collect();
        let fit = fit_pooled(&refs, &Hyperprior::default()).unwrap();
        assert!((fit.empty - truth.empty).abs() < 0.05, "{fit:?}");
        assert!((fit.shape / truth.shape - 1.0).abs() < 0.2, "{fit:?}");
        assert!(
            (fit.mean_per_m2() / truth.mean_per_m2() - 1.0).abs() < 0.08,
            "{fit:?}"
        );
        // Pooling is the fit over all zones together.
        let all: Vec<ZoneEvidence> = sites.concat();
        assert_eq!(fit, fit_density(&all, &Hyperprior::default()).unwrap());
    }

    #[test]
    fn the_issues_four_zones_rank_the_dense_empty_one_first() {
        let site = [
            zone(100.0, 0.10, 0),
            zone(100.0, 0.99, 1),
            zone(100.0, 0.99, 0),
            zone(100.0, 0.60, 2),
        ];
        let check = |r: &SiteRemaining, what: &str| {
            for by in RankBy::ALL {
                let order = rank(&r.zones, by);
                let place = |z: usize| order.iter().position(|&i| i == z).unwrap();
                assert!(
                    place(0) < place(1) && place(0) < place(2),
                    "{what}, {}: {order:?}",
                    by.name()
                );
            }
            let dense = &r.zones[0];
            assert!(dense.expected.unwrap() > 0.5, "{what}: {dense:?}");
            for z in &r.zones {
                let e = z.expected.unwrap();
                let [lo, hi] = z.interval_95.unwrap();
                assert!(
                    e >= z.p_any.unwrap() && lo as f64 <= e && e <= hi as f64,
                    "{what}: {z:?}"
                );
            }
            // Bare and empty: less remains than anywhere else.
            let least = (0..4).min_by(|&i, &j| {
                r.zones[i]
                    .expected
                    .partial_cmp(&r.zones[j].expected)
                    .unwrap()
            });
            assert_eq!(least, Some(2), "{what}");
        };
        let map = remaining(&site, &eb()).unwrap();
        check(&map, "map");
        // Ranked on what remains (per ha, the default, or in all), the dense zone is first.
        // On P(at least one remains) the medium zone may precede it: its two finds prove
        // it holds items, while the dense zone may be clean.
        for by in [RankBy::RemainingPerHa, RankBy::Remaining] {
            assert_eq!(rank(&map.zones, by)[0], 0, "{}", by.name());
        }
        // Through a calibration's draws, field recall below the map and uncertain.
        let draws = |p: f64| -> Vec<f64> {
            (0..200)
                .map(|b| {
                    crate::field::form::expit(
                        crate::field::form::logit(p) - 0.8 + 0.6 * ((b as f64 + 0.5) / 200.0 - 0.5),
                    )
                })
                .collect()
        };
        let calibrated: Vec<ZoneEvidence> = site
            .iter()
            .map(|z| ZoneEvidence {
                detectability: draws(z.detectability[0]),
                ..z.clone()
            })
            .collect();
        let c = remaining(&calibrated, &eb()).unwrap();
        assert_eq!(c.draws, 200);
        // Calibrated, the dense zone stays far above both bare ones; the medium zone's two
        // finds at p̄ ≈ 0.40 may come out ahead of it (at p̄ ≈ 0.05): with a site density
        // this low, two finds say more than what the dense cover can hide.
        check(&c, "calibrated");
    }

    #[test]
    fn a_zone_with_nothing_imaged_has_no_figure_and_ranks_first() {
        let mut site = vec![
            zone(100.0, 0.1, 3),
            zone(100.0, 0.5, 9),
            zone(100.0, 0.0, 0),
        ];
        site.push(zone(0.0, 0.7, 0));
        let r = remaining(&site, &eb()).unwrap();
        for z in &r.zones[2..] {
            assert_eq!(z.status, Status::NotImaged);
            assert_eq!((z.expected, z.interval_95, z.p_any), (None, None, None));
            assert_eq!((z.expected_per_ha, z.interval_95_per_ha), (None, None));
        }
        assert_eq!(r.total_expected(), None);
        for by in RankBy::ALL {
            assert_eq!(rank(&r.zones, by)[..2], [2, 3], "{}", by.name());
        }
        // Zones not imaged take no part in the fit.
        let imaged = remaining(&site[..2], &eb()).unwrap();
        assert_eq!(imaged.density, r.density);
        assert_eq!(imaged.zones[..], r.zones[..2]);
        // Calibrated: p̄ = 0 in every draw is still nothing imaged, a find on it included.
        let drawn: Vec<ZoneEvidence> = vec![
            ZoneEvidence {
                area_m2: 100.0,
                detectability: vec![0.3, 0.4, 0.5],
                finds: Finds::count(2),
            },
            ZoneEvidence {
                area_m2: 100.0,
                detectability: vec![0.0; 3],
                finds: Finds::count(1),
            },
        ];
        let c = remaining(&drawn, &eb()).unwrap();
        assert_eq!(c.zones[1].status, Status::NotImaged);
        assert_eq!(rank(&c.zones, RankBy::default())[0], 1);
        let serialised = serde_json::to_value(&c.zones[1]).unwrap();
        assert_eq!(serialised["status"], "not_imaged");
        assert!(serialised["expected"].is_null() && serialised["interval_95"].is_null());
    }

    #[test]
    fn draws_mix_the_figures_of_their_own_fits() {
        let a = [zone(100.0, 0.2, 1), zone(50.0, 0.8, 4), zone(100.0, 0.5, 0)];
        let b = [zone(100.0, 0.5, 1), zone(50.0, 0.9, 4), zone(100.0, 0.7, 0)];
        let both: Vec<ZoneEvidence> = a
            .iter()
            .zip(&b)
            .map(|(x, y)| ZoneEvidence {
                detectability: vec![x.detectability[0], y.detectability[0]],
                ..x.clone()
            })
            .collect();
        let (ra, rb, mixed) = (
            remaining(&a, &eb()).unwrap(),
            remaining(&b, &eb()).unwrap(),
            remaining(&both, &eb()).unwrap(),
        );
        // Each draw's own fit is the fit of that draw alone (to the optimiser's precision).
        for (fit, alone) in mixed.density_by_draw.iter().zip([ra.density, rb.density]) {
            let (x, y) = (to_theta(fit), to_theta(&alone));
            assert!(
                (0..3).all(|d| (x[d] - y[d]).abs() < 1e-3),
                "{fit:?} vs {alone:?}"
            );
        }
        // The figures are the equal mixture of the draws' under those fits.
        let (ga, gb) = (
            remaining(&a, &Hyper::Given(mixed.density_by_draw[0])).unwrap(),
            remaining(&b, &Hyper::Given(mixed.density_by_draw[1])).unwrap(),
        );
        for z in 0..3 {
            let avg = |f: fn(&Remaining) -> f64| 0.5 * (f(&ga.zones[z]) + f(&gb.zones[z]));
            assert!(
                (mixed.zones[z].expected.unwrap() - avg(|r| r.expected.unwrap())).abs() < 1e-12
            );
            assert!((mixed.zones[z].p_any.unwrap() - avg(|r| r.p_any.unwrap())).abs() < 1e-12);
            // The mixture's quantiles lie between the draws'.
            let (qa, qb, qm) = (
                ga.zones[z].quantiles_95.unwrap(),
                gb.zones[z].quantiles_95.unwrap(),
                mixed.zones[z].quantiles_95.unwrap(),
            );
            for i in 0..2 {
                assert!(
                    qm[i] >= qa[i].min(qb[i]) && qm[i] <= qa[i].max(qb[i]),
                    "zone {z}: {qm:?} {qa:?} {qb:?}"
                );
            }
        }
        // Identical draws are the one value.
        let same: Vec<ZoneEvidence> = a
            .iter()
            .map(|x| ZoneEvidence {
                detectability: vec![x.detectability[0]; 5],
                ..x.clone()
            })
            .collect();
        let r = remaining(&same, &eb()).unwrap();
        for (x, y) in r.zones.iter().zip(&ra.zones) {
            assert_eq!(
                (x.interval_95, x.quantiles_95),
                (y.interval_95, y.quantiles_95)
            );
            assert!((x.expected.unwrap() - y.expected.unwrap()).abs() < 1e-6);
            assert!((x.p_any.unwrap() - y.p_any.unwrap()).abs() < 1e-6);
        }
        // Draws must agree in number across zones.
        let mut bad = both.clone();
        bad[1].detectability = vec![0.5; 3];
        assert_eq!(
            remaining(&bad, &eb()),
            Err(RemainingError::DrawCount {
                zone: 1,
                count: 3,
                expected: 2
            })
        );
    }

    #[test]
    fn detections_that_are_not_items_are_not_counted_as_finds() {
        // Poisson–binomial against enumeration of all 2⁴ outcomes.
        let p = [0.9, 0.5, 0.99, 0.2];
        let f = Finds::poisson_binomial(&p).unwrap();
        let mut pmf = [0.0; 5];
        for mask in 0u32..16 {
            let w: f64 = (0..4)
                .map(|i| if mask >> i & 1 == 1 { p[i] } else { 1.0 - p[i] })
                .product();
            pmf[mask.count_ones() as usize] += w;
        }
        for &(w, k) in f.components() {
            assert!((w - pmf[k as usize]).abs() < 1e-15, "{k}");
        }
        // Thinned: the binomial.
        let t = Finds::thinned(6, 0.93).unwrap();
        let bin = Binomial::new(0.93, 6).unwrap();
        for &(w, k) in t.components() {
            assert!((w - bin.pmf(k as u64)).abs() < 1e-14);
        }
        assert!((t.mean() - 6.0 * 0.93).abs() < 1e-12);
        // Given a density: a distribution of finds mixes the closed forms; an expected count
        // enters the Gamma's shape as it is.
        let g = DensityGamma::new(0.8, 16.0).unwrap();
        let zones = [ZoneEvidence {
            area_m2: 100.0,
            detectability: vec![0.99],
            finds: t.clone(),
        }];
        let r = remaining(&zones, &Hyper::Given(g)).unwrap();
        let u = 100.0 * 0.01 / (16.0 + 100.0);
        let by_hand: f64 = (0..=6)
            .map(|k| bin.pmf(k) * (0.8 + k as f64) * u / (1.0 - u))
            .sum();
        assert!((r.zones[0].expected.unwrap() - by_hand).abs() < 1e-12);
        let raw = remaining(&[zone(100.0, 0.99, 6)], &Hyper::Given(g)).unwrap();
        assert!(r.zones[0].expected.unwrap() < raw.zones[0].expected.unwrap());
        let e = remaining(
            &[ZoneEvidence {
                area_m2: 100.0,
                detectability: vec![0.99],
                finds: Finds::expected(5.58).unwrap(),
            }],
            &Hyper::Given(g),
        )
        .unwrap();
        assert!((e.zones[0].expected.unwrap() - (0.8 + 5.58) * u / (1.0 - u)).abs() < 1e-12);
        assert!(Finds::expected(-1.0).is_err() && Finds::thinned(2, 1.2).is_err());
        assert!(Finds::distribution(&[0.0, 0.0]).is_err());
    }

    #[test]
    fn false_detections_at_a_rate_are_weighed_by_the_model() {
        // D = 2 detections, false ones Poisson(φA = 0.8): P(R = r | D) ∝
        // Σ_n P(n found, R = r) Poisson(2 − n; 0.8), the joint summed by brute force.
        let g = DensityGamma::new(0.9, 12.0)
            .unwrap()
            .with_empty(0.5)
            .unwrap();
        let (area, p, d, fp) = (100.0, 0.9, 2u64, 0.8f64);
        let mut pmf = vec![0.0; 300];
        for n in 0..=d {
            let j = (d - n) as f64;
            let pois = (j * fp.ln() - fp - ln_gamma(j + 1.0)).exp();
            for (x, y) in pmf.iter_mut().zip(brute_force_joint(g, area, p, n, 300)) {
                *x += pois * y;
            }
        }
        let total: f64 = pmf.iter().sum();
        pmf.iter_mut().for_each(|x| *x /= total);
        let mean: f64 = pmf.iter().enumerate().map(|(r, w)| r as f64 * w).sum();
        let finds = Finds::with_false_rate(d, fp / area, area).unwrap();
        let zones = [ZoneEvidence {
            area_m2: area,
            detectability: vec![p],
            finds,
        }];
        let r = remaining(&zones, &Hyper::Given(g)).unwrap();
        let z = &r.zones[0];
        assert!((z.expected.unwrap() - mean).abs() < 1e-6, "{z:?} vs {mean}");
        assert!((z.p_any.unwrap() - (1.0 - pmf[0])).abs() < 1e-7, "{z:?}");
        let q = [quantile_of(&pmf, 0.025), quantile_of(&pmf, 0.975)];
        assert_eq!(z.quantiles_95.unwrap(), q);
        // In bare ground where items are rare, a lone detection is mostly false: far less
        // remains than if it were taken as real at 93 %.
        let rare = DensityGamma::new(1.0, 1000.0)
            .unwrap()
            .with_empty(0.8)
            .unwrap();
        let lone = |finds: Finds| {
            remaining(
                &[ZoneEvidence {
                    area_m2: 100.0,
                    detectability: vec![0.9],
                    finds,
                }],
                &Hyper::Given(rare),
            )
            .unwrap()
            .zones[0]
                .p_any
                .unwrap()
        };
        let by_rate = lone(Finds::with_false_rate(1, 0.004, 100.0).unwrap());
        let by_precision = lone(Finds::thinned(1, 0.93).unwrap());
        assert!(by_rate < 0.5 * by_precision, "{by_rate} vs {by_precision}");
    }

    #[test]
    fn a_density_range_from_the_survey_is_a_gamma() {
        for (lo, hi) in [(50.0, 2000.0), (1.0, 10.0), (300.0, 330.0)] {
            let g = DensityGamma::from_range_per_ha(lo, hi).unwrap();
            // Checked with statrs' own Gamma CDF.
            use statrs::distribution::{ContinuousCDF, Gamma};
            let d = Gamma::new(g.shape, g.rate_m2).unwrap();
            assert!(
                (d.cdf(lo / M2_PER_HA) - 0.05).abs() < 1e-9,
                "{lo}–{hi}: {g:?}"
            );
            assert!(
                (d.cdf(hi / M2_PER_HA) - 0.95).abs() < 1e-9,
                "{lo}–{hi}: {g:?}"
            );
        }
        assert!(matches!(
            DensityGamma::from_range_per_ha(10.0, 5.0),
            Err(RemainingError::BadRange { .. })
        ));
        assert!(matches!(
            DensityGamma::from_range_per_ha(0.0, 5.0),
            Err(RemainingError::BadRange { .. })
        ));
        assert!(matches!(
            DensityGamma::from_range_per_ha(100.0, 100.1),
            Err(RemainingError::RangeOutOfReach {
                what: "too narrow",
                ..
            })
        ));
        // A given prior is used as it is.
        let g = DensityGamma::from_range_per_ha(50.0, 2000.0).unwrap();
        let r = remaining(&[zone(100.0, 0.5, 2)], &Hyper::Given(g)).unwrap();
        assert_eq!((r.source, r.density), (DensitySource::Given, g));
        let u = 100.0 * 0.5 / (g.rate_m2 + 100.0);
        assert!((r.zones[0].expected.unwrap() - (g.shape + 2.0) * u / (1.0 - u)).abs() < 1e-12);
    }

    #[test]
    fn ranking_orders_by_the_chosen_figure_then_the_upper_end() {
        let z = |e: f64, hi: u64, p: f64, area: f64| Remaining {
            status: Status::Estimated,
            expected: Some(e),
            interval_95: Some([0, hi]),
            p_any: Some(p),
            expected_per_ha: Some(e / area * M2_PER_HA),
            interval_95_per_ha: Some([0.0, hi as f64 / area * M2_PER_HA]),
            quantiles_95: Some([0, hi]),
            area_m2: area,
        };
        let zones = [
            z(2.0, 5, 0.8, 100.0),
            z(3.0, 6, 0.7, 200.0),
            z(2.0, 7, 0.8, 100.0),
            z(0.5, 2, 0.4, 10.0),
        ];
        // Per ha: 200, 150, 200 (upper end 700 before 500), 500.
        assert_eq!(rank(&zones, RankBy::RemainingPerHa), vec![3, 2, 0, 1]);
        assert_eq!(rank(&zones, RankBy::Remaining), vec![1, 2, 0, 3]);
        assert_eq!(rank(&zones, RankBy::PAny), vec![2, 0, 1, 3]);
        for by in RankBy::ALL {
            assert_eq!(by.name().parse::<RankBy>(), Ok(by));
            assert_eq!(serde_json::to_value(by).unwrap(), by.name());
        }
        assert!("per-ha".parse::<RankBy>().is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]
        #[test]
        fn expected_is_at_least_p_any_and_inside_the_interval(
            shape in 0.05f64..20.0,
            mean_per_m2 in 1e-4f64..0.5,
            area in 1.0f64..1000.0,
            p in proptest::collection::vec(0.001f64..1.0, 1..4),
            n in 0u64..40,
            precision in 0.5f64..1.0,
            empty in 0.0f64..0.95,
        ) {
            let g = DensityGamma::from_mean(shape, mean_per_m2).with_empty(empty).unwrap();
            let finds = [Finds::count(n), Finds::thinned(n.min(12), precision).unwrap()];
            for f in finds {
                let z = [ZoneEvidence { area_m2: area, detectability: p.clone(), finds: f }];
                let r = remaining(&z, &Hyper::Given(g)).unwrap();
                let z = &r.zones[0];
                let (e, pa, [lo, hi]) = (z.expected.unwrap(), z.p_any.unwrap(), z.interval_95.unwrap());
                prop_assert!(e >= pa, "{} < {}", e, pa);
                prop_assert!(lo as f64 <= e && e <= hi as f64, "{} outside [{}, {}]", e, lo, hi);
                prop_assert!((0.0..=1.0).contains(&pa));
            }
        }
    }
}
