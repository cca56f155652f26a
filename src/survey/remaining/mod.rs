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
//! - a programme's sites pooled ([`fit_pooled`]: one fit over all their zones, read from
//!   each report's [`EvidenceRecord`]s and given back to every site as a range).
//!
//! An empirical-Bayes fit is not taken for the truth: a site of 24 zones leaves π, α and
//! β uncertain, and the maximum alone made P(at least one remains) too sure (in the
//! study, 4–9 points above the share observed between 0.2 and 0.8). The figures mix the
//! six points of the third-degree cubature rule for the fit's Laplace approximation
//! (mean at the maximum, covariance the inverse of the log posterior's curvature there):
//! without a calibration, six density distributions of weight 1/6; with one, each
//! draw's own fit moved by one of the six offsets in turn (draw b by offset b mod 6).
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

use rayon::prelude::*;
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

mod density;
mod finds;
mod fit;
mod jet;
mod negbin;
mod newton;
mod rank;
mod record;

pub use density::*;
pub use finds::*;
pub use fit::*;
pub use negbin::*;
pub use rank::*;
pub use record::*;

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

    /// The figures of an estimated count over `area_m2`: its expected value, the 2.5 and
    /// 97.5 % points `q` of its distribution and P(at least one) `p_any`. The interval
    /// is `q` widened to hold the expected value, and P(≥ 1) is kept at most E (both
    /// hold mathematically; this guards the last bit of rounding).
    pub fn estimated(expected: f64, q: [u64; 2], p_any: f64, area_m2: f64) -> Remaining {
        let lo = q[0].min(expected.floor() as u64);
        let hi = q[1].max(expected.ceil() as u64);
        let ha = area_m2 / M2_PER_HA;
        Remaining {
            status: Status::Estimated,
            expected: Some(expected),
            interval_95: Some([lo, hi]),
            p_any: Some(p_any.min(expected)),
            expected_per_ha: (ha > 0.0).then(|| expected / ha),
            interval_95_per_ha: (ha > 0.0).then(|| [lo as f64 / ha, hi as f64 / ha]),
            quantiles_95: Some(q),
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
            // The fit's own uncertainty: without a calibration, the six points of its
            // Laplace approximation; with one, each draw's fit moved by one of them in
            // turn (draw b by point b mod 6), at no extra fit.
            let (central, offsets) = fit_density_and_offsets(zones, prior);
            let by_draw: Vec<DensityGamma> = if draws == 1 {
                offsets.iter().map(|o| shifted(&central, o)).collect()
            } else {
                (0..draws)
                    .into_par_iter()
                    .map(|b| {
                        let fit = fit_draw(&fit_zones(zones, b), prior, Some(&central));
                        shifted(&fit, &offsets[b % offsets.len()])
                    })
                    .collect()
            };
            (DensitySource::EmpiricalBayes, central, by_draw)
        }
    };
    let figures = zones
        .par_iter()
        .map(|z| {
            if z.not_imaged() {
                return Remaining::not_imaged(z.area_m2);
            }
            let w = 1.0 / by_draw.len() as f64;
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
        // A site's total: many components of means in the thousands, every first term
        // far below the smallest double, one certain 0 among them.
        let big: Vec<(f64, NegBin)> = (0..40)
            .map(|i| {
                let size = 500.0 + 300.0 * i as f64;
                let u = 0.6 + 0.008 * i as f64;
                (1.0 / 41.0, NegBin { size, u })
            })
            .chain(std::iter::once((1.0 / 41.0, NegBin { size: 1.0, u: 0.0 })))
            .collect();
        let cdf = |k: u64| -> f64 {
            big.iter()
                .map(|(w, c)| match c.u {
                    0.0 => *w,
                    _ => w * beta_reg(c.size, k as f64 + 1.0, 1.0 - c.u),
                })
                .sum()
        };
        let got = mixture_quantiles(&big, &[0.025, 0.5, 0.975]);
        for (q, g) in [0.025, 0.5, 0.975].into_iter().zip(got) {
            // The smallest k with P(≤ k) ≥ q, by bisection on the exact CDF.
            let (mut lo, mut hi) = (0u64, 1u64 << 20);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if cdf(mid) >= q {
                    hi = mid;
                } else {
                    lo = mid + 1;
                }
            }
            assert_eq!(g, lo, "q = {q}");
        }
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
    fn the_marginal_likelihood_is_the_direct_sum_of_each_zones_log_pmf() {
        // Whole, fractional and likelihood finds; the table of lnΓ(α + n) − lnΓ(α) and the
        // constant parts worked out once must give what lnΓ and the full pmf give.
        let zones = vec![
            zone(100.0, 0.9, 0),
            zone(80.0, 0.4, 7),
            ZoneEvidence {
                area_m2: 50.0,
                detectability: vec![0.7],
                finds: Finds::expected(2.5).unwrap(),
            },
            ZoneEvidence {
                area_m2: 120.0,
                detectability: vec![0.6],
                finds: Finds::with_false_rate(6, 0.01, 120.0).unwrap(),
            },
        ];
        let fz = fit_zones(&zones, 0);
        let thetas: [Theta; 3] = [[0.3, -0.4, -4.0], [-2.0, 1.5, -2.5], [1.0, 3.0, -6.0]];
        for theta in thetas {
            let [t, a, m] = theta;
            let (alpha, (ln_empty, ln_full)) = (a.exp(), ln_shares(t));
            let lg = ln_gamma(alpha);
            let direct: f64 = zones
                .iter()
                .map(|z| {
                    let e = z.area_m2 * z.p(0);
                    let pmf = |n: f64| ln_finds_pmf(ln_empty, ln_full, alpha, m, lg, e, n);
                    if z.finds.likelihood {
                        z.finds
                            .components
                            .iter()
                            .map(|&(w, n)| w * pmf(n).exp())
                            .sum::<f64>()
                            .ln()
                    } else {
                        // The expected log, up to the constant lnΓ(n + 1) − n ln E.
                        z.finds
                            .components
                            .iter()
                            .map(|&(w, n)| w * (pmf(n) + ln_gamma(n + 1.0) - n * e.ln()))
                            .sum()
                    }
                })
                .sum();
            let ours = log_marginal(&fz, &theta);
            assert!(
                (ours - direct).abs() < 1e-9 * direct.abs(),
                "{ours} vs {direct}"
            );
        }
    }

    #[test]
    fn newton_from_the_coarse_grid_reaches_the_maximum_nelder_mead_does() {
        // Seeded sites of 3 to 40 zones, a third to all of them empty, any p̄: the fit
        // (Newton from the coarse grid's best point) is at least as high as Nelder–Mead,
        // restarted and polished, from the hyperprior's centre and from that point.
        use rand::Rng;
        let prior = Hyperprior::default();
        let mut rng = ChaCha8Rng::seed_from_u64(30);
        for s in 0..60 {
            let n_zones = rng.random_range(3..=40);
            let empty = rng.random_range(0.3..1.0);
            let density = GammaDist::new(rng.random_range(0.3..5.0), 0.01).unwrap();
            let zones: Vec<ZoneEvidence> = (0..n_zones)
                .map(|_| {
                    let area = rng.random_range(20.0..400.0);
                    let p = rng.random_range(0.02..1.0);
                    let lambda = match rng.random::<f64>() < empty {
                        true => 0.0,
                        false => density.sample(&mut rng) * area * p,
                    };
                    let n = match lambda > 0.0 {
                        true => Poisson::new(lambda).unwrap().sample(&mut rng) as u64,
                        false => 0,
                    };
                    zone(area, p, n)
                })
                .collect();
            let fz = fit_zones(&zones, 0);
            let f = |t: &Theta| log_posterior(&fz, &prior, t);
            let ours = f(&to_theta(&fit_draw(&fz, &prior, None)));
            let centre = [0.0, 0.0, prior.ln_density_mean];
            let reference = [centre, [-3.0, 1.5, -3.0], [3.0, -1.5, -6.0]]
                .into_iter()
                .map(|start| {
                    let once = nelder_mead(&f, start, 1.0);
                    f(&nelder_mead(&f, once, 0.05))
                })
                .fold(f64::NEG_INFINITY, f64::max);
            assert!(
                ours >= reference - 1e-8 * reference.abs().max(1.0),
                "site {s}: {ours} < Nelder–Mead's {reference}"
            );
        }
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
        // Ranked on what remains (per ha, the default, or in all), the dense zone comes
        // before both bare zones (checked above) and holds about as much as the medium
        // zone with two finds: four zones leave the spread of densities α so uncertain
        // that the two are within a fifth of each other, and either may be first.
        for by in [RankBy::RemainingPerHa, RankBy::Remaining] {
            assert!(rank(&map.zones, by)[..2].contains(&0), "{}", by.name());
        }
        let (dense, medium) = (
            map.zones[0].expected.unwrap(),
            map.zones[3].expected.unwrap(),
        );
        assert!((dense / medium - 1.0).abs() < 0.2, "{dense} vs {medium}");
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
        // Each draw's own fit is the fit of that draw alone (to the optimiser's precision),
        // moved by its point of the central fit's Laplace approximation.
        let offsets = fit_density_and_offsets(&both, &Hyperprior::default()).1;
        assert_eq!(offsets.len(), 6);
        for (b, (fit, alone)) in mixed
            .density_by_draw
            .iter()
            .zip([ra.density, rb.density])
            .enumerate()
        {
            let back = offsets[b].map(|v| -v);
            let (x, y) = (to_theta(&shifted(fit, &back)), to_theta(&alone));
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
    }

    #[test]
    fn identical_draws_are_the_one_value_and_draws_agree_in_number() {
        let a = [zone(100.0, 0.2, 1), zone(50.0, 0.8, 4), zone(100.0, 0.5, 0)];
        let ra = remaining(&a, &eb()).unwrap();
        // Six identical draws, so that each takes one of the six points of the fit's
        // Laplace approximation, as the one value takes all six.
        let same: Vec<ZoneEvidence> = a
            .iter()
            .map(|x| ZoneEvidence {
                detectability: vec![x.detectability[0]; 6],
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
        let mut bad: Vec<ZoneEvidence> = a
            .iter()
            .map(|x| ZoneEvidence {
                detectability: vec![x.detectability[0], 0.5],
                ..x.clone()
            })
            .collect();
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
        // Figures that differ by rounding alone tie, and the upper end decides: zone 0
        // a hair above zone 2 still ranks after it.
        let mut noisy = zones.clone();
        noisy[0].expected_per_ha = noisy[0].expected_per_ha.map(|v| v * (1.0 + 1e-9));
        assert_eq!(rank(&noisy, RankBy::RemainingPerHa), vec![3, 2, 0, 1]);
        // A real difference still counts.
        noisy[0].expected_per_ha = noisy[0].expected_per_ha.map(|v| v * 1.001);
        assert_eq!(rank(&noisy, RankBy::RemainingPerHa), vec![3, 0, 2, 1]);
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
