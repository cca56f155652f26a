//! A zone's figures through a field calibration (issue 11): how many items are there,
//! with an interval that carries the binomial chance in what was found, the
//! calibration's parameter uncertainty and the spread between sites.
//!
//! For each of the shared draws (θ_b, u_b) of the calibration for a new site
//! ([`crate::field::posterior`]), every imaged cell's calibrated probability is
//! `expit(η(θ_b, pred, Hv) + u_b)`, and the zone's calibrated mean `p̄_b` is their
//! area-weighted mean over the zone's whole area (unimaged ground 0). With n found, a
//! flat prior on the number present N ≥ n gives `N − n ~ NegativeBinomial(n + 1, p̄_b)`
//! (DOMAIN.md, "When the map is wrong"); one such N is drawn per draw, and the 2.5 and
//! 97.5 % points of the draws are the interval. Several classes: p̄_b is the mean over
//! the class mix of the QA sites (see [`calibrated_zone`]).
//!
//! The point figure is `E[n] / median p̄` over the draws (see [`count_estimate`]);
//! `p_remaining = E[1 − p̄^(n+1)]`, the probability that at least one item present was
//! not found. Draws are seeded, so reruns are byte-identical.
//!
//! With a zone spread (`τ_zone`, [`crate::field::zone_spread`]) each zone adds its own
//! effect `v_b ~ N(0, τ_zone²)` to every draw: one zone departs from the curve by its
//! own amount, independently of the others, seeded by its id.

use std::collections::HashMap;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Gamma, Poisson, StandardNormal};
use serde::Serialize;

use crate::field::form::Covariates;
use crate::field::posterior::Draw;
use crate::field::FieldCalibration;

/// Draws per report unless asked otherwise.
pub const DEFAULT_DRAWS: usize = 2000;

/// Seed of the shared parameter draws.
pub const DRAW_SEED: u64 = 0x5EED_C1EA;

/// A calibration with its draws for this report's site.
#[derive(Debug, Clone)]
pub struct FieldModel<'a> {
    /// The calibration.
    pub calibration: &'a FieldCalibration,
    /// Shared draws of (θ, u).
    pub draws: Vec<Draw>,
    /// Shared draws of the precision model's coefficients (empty without one).
    pub precision: Vec<[f64; 2]>,
}

impl<'a> FieldModel<'a> {
    /// `n` seeded draws of `calibration`.
    pub fn new(calibration: &'a FieldCalibration, n: usize) -> Self {
        let n = n.max(1);
        FieldModel {
            calibration,
            draws: calibration.draws(n, DRAW_SEED),
            precision: calibration
                .precision
                .as_ref()
                .map_or(vec![], |p| p.draws(n, DRAW_SEED ^ 0x9E37_79B9)),
        }
    }

    /// The calibrated probability at a place, averaged over the draws.
    pub fn mean_probability(&self, predicted: f64, log_hv_ratio: f64, class: usize) -> f64 {
        let c = Covariates::new(predicted, log_hv_ratio);
        let total: f64 = self
            .draws
            .iter()
            .map(|d| self.calibration.probability_of(d, 0.0, &c, class))
            .sum();
        total / self.draws.len() as f64
    }
}

/// The imaged cells of a zone for one class: (share of the zone's area, the covariates
/// every draw reads there), cells with equal prediction and Hv ratio (to 0.01) merged.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ZoneCells {
    /// Calibration class index.
    pub class: usize,
    /// `(area share, covariates)`, the covariates of the prediction and the Hv ratio
    /// (see [`crate::field::Unit::log_hv_ratio`]), ordered by prediction, then Hv ratio.
    pub cells: Vec<(f64, Covariates)>,
}

impl ZoneCells {
    /// Collects `(area m², predicted, log_hv_ratio)` cells of a zone of `area_m2` into shares.
    pub fn new(class: usize, area_m2: f64, cells: impl Iterator<Item = (f64, f64, f64)>) -> Self {
        let mut merged: HashMap<(u64, i64), (f64, f64, f64)> = HashMap::new();
        for (a, p, h) in cells {
            if !(p.is_finite() && a > 0.0) {
                continue;
            }
            let hq = if h.is_finite() {
                (h * 100.0).round()
            } else {
                0.0
            };
            let e = merged
                .entry((p.to_bits(), hq as i64))
                .or_insert((0.0, p, hq / 100.0));
            e.0 += a / area_m2;
        }
        let mut cells: Vec<(f64, f64, f64)> = merged.into_values().collect();
        // A fixed order, so that sums never depend on the hash map's.
        cells.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)));
        ZoneCells {
            class,
            cells: cells
                .into_iter()
                .map(|(share, p, h)| (share, Covariates::new(p, h)))
                .collect(),
        }
    }

    /// The zone's calibrated mean probability under one draw, its zone effect `v` added
    /// on the logit scale.
    fn mean(&self, model: &FieldModel, draw: &Draw, v: f64) -> f64 {
        let cal = model.calibration;
        self.cells
            .iter()
            .map(|(share, c)| share * cal.probability_of(draw, v, c, self.class))
            .sum::<f64>()
            .clamp(0.0, 1.0)
    }
}

/// Whether a region's draws carry a zone effect of their own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZoneEffect {
    /// A zone (or the ground outside every zone, or a site without zones): its own
    /// departure from the curve.
    Own,
    /// The whole site of a report with zones: a sum of zones whose departures average
    /// out.
    None,
}

/// The zone effects of a zone under each of the model's draws: `v_b ~ N(0, τ_zone²)`
/// ([`crate::field::zone_spread`]), seeded by the zone's id alone, so that a zone's
/// figures never depend on the other zones.
fn zone_effects(model: &FieldModel, zone_id: &str) -> Vec<f64> {
    let tau = model.calibration.tau_zone;
    let mut rng = ChaCha8Rng::seed_from_u64(zone_seed(zone_id) ^ 0x20E5_0FF5);
    model
        .draws
        .iter()
        .map(|_| {
            if tau > 0.0 {
                tau * rng.sample::<f64, _>(StandardNormal)
            } else {
                0.0
            }
        })
        .collect()
}

/// The calibrated probability of every cell of a detectability band for one class (the
/// mean over the model's draws; NaN where the band is), with `hv_around` the median Hv of
/// each cell's neighbours (metres) and `height_m` the class's height: the detectability
/// a calibrated report's figures use, for its map. Cells with equal prediction and Hv
/// ratio (to 0.01) are computed once.
pub fn calibrated_band(
    model: &FieldModel,
    band: ndarray::ArrayView2<f32>,
    hv_around: Option<ndarray::ArrayView2<f32>>,
    height_m: f64,
    class: usize,
) -> ndarray::Array2<f32> {
    let mut memo: HashMap<(u32, i64), f32> = HashMap::new();
    let mut out = ndarray::Array2::from_elem(band.dim(), f32::NAN);
    for ((r, c), &p) in band.indexed_iter() {
        if !p.is_finite() {
            continue;
        }
        let hv = hv_around
            .and_then(|h| h.get((r, c)).copied())
            .unwrap_or(f32::NAN);
        let ratio = crate::field::form::log_hv_ratio(hv as f64, height_m);
        let q = if ratio.is_finite() {
            (ratio * 100.0).round()
        } else {
            0.0
        };
        let v = *memo
            .entry((p.to_bits(), q as i64))
            .or_insert_with(|| model.mean_probability(p as f64, q / 100.0, class) as f32);
        out[(r, c)] = v;
    }
    out
}

/// A zone's calibrated figures.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibratedEstimate {
    /// Calibrated mean detectability of the reference class over the zone: the median
    /// over the draws.
    pub mean_detectability: f64,
    /// The calibrated probability of finding an item of the QA sites' class mix present
    /// in the zone, the median over the draws: the one the figures use.
    pub effective_detectability: f64,
    /// Expected items present: `E[n] / median p̄` over the draws (n = 0: 0), n the real
    /// finds of each draw.
    pub expected_total: f64,
    /// Expected items present but not found: `expected_total − E[n]`.
    pub expected_undetected: f64,
    /// Expected real finds among the detections (all of them without a precision model).
    pub expected_real_found: f64,
    /// 95 % interval for the number present.
    pub interval_95: [u64; 2],
    /// P(at least one item present was not found).
    pub p_remaining: f64,
    /// Draws behind the figures.
    pub draws: usize,
    /// Horvitz–Thompson on the found items' calibrated probabilities (floored).
    pub horvitz_thompson: Option<crate::survey::estimate::HorvitzThompson>,
    /// The probability of finding an item present under each draw, in the draws' order:
    /// what [`crate::survey::remaining`] weighs the finds by.
    #[serde(skip)]
    pub p_by_draw: Vec<f64>,
}

/// FNV-1a of a zone id: the seed of its count draws, so that a zone's figures depend on
/// the zone alone, never on the other zones or their order.
fn zone_seed(id: &str) -> u64 {
    id.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    }) ^ DRAW_SEED
}

/// The calibrated figures of a zone. `sets` hold the zone's cells for each class, `mix`
/// the share of items of each (the class mix of the QA sites: which class a present
/// item is, is not known, and a find's label is no safe guide, since one mislabelled
/// find of a class that is nearly never seen would stand for dozens), `reference` the
/// set of the reference class, and `scores` the finds' detector scores. Under each draw
/// the probability of finding an item present is `p̄ = Σ_c mix_c · p̄_c`; with a
/// precision model, each find is first kept as real with its probability, so false
/// positives never count as items.
pub fn calibrated_zone(
    model: &FieldModel,
    (zone_id, effect): (&str, ZoneEffect),
    sets: &[ZoneCells],
    mix: &[f64],
    reference: usize,
    scores: &[Option<f64>],
) -> CalibratedEstimate {
    let mut rng = ChaCha8Rng::seed_from_u64(zone_seed(zone_id) ^ 0x5A5A);
    let mut refs: Vec<f64> = Vec::with_capacity(model.draws.len());
    let effects = match effect {
        ZoneEffect::Own => zone_effects(model, zone_id),
        ZoneEffect::None => vec![0.0; model.draws.len()],
    };
    let draws: Vec<(usize, f64)> = model
        .draws
        .iter()
        .zip(&effects)
        .enumerate()
        .map(|(b, (d, &v))| {
            let mut p = 0.0;
            for (k, set) in sets.iter().enumerate() {
                let m = set.mean(model, d, v);
                if k == reference {
                    refs.push(m);
                }
                p += mix.get(k).copied().unwrap_or(0.0) * m;
            }
            let real = match (&model.calibration.precision, model.precision.get(b)) {
                (Some(prec), Some(c)) => scores
                    .iter()
                    .filter(|&&s| rng.random::<f64>() < prec.probability(c, s))
                    .count(),
                _ => scores.len(),
            };
            (real, p.min(1.0))
        })
        .collect();
    let mut e = count_estimate(&draws, zone_seed(zone_id));
    let middle = refs.len() / 2;
    e.mean_detectability = order_statistic(&mut refs, middle, f64::total_cmp).unwrap_or(0.0);
    e
}

/// The figures when draw b has `n_b` real finds at probability `p_b` of finding an
/// item present, `draws[b] = (n_b, p_b)`: one `N − n_b ~ NegativeBinomial(n_b + 1, p_b)`
/// per draw (by inversion where its mean is small, else as a Poisson of a Gamma rate),
/// seeded by `seed`. `mean_detectability` is
/// left at the mean of the `p_b`.
pub fn count_estimate(draws: &[(usize, f64)], seed: u64) -> CalibratedEstimate {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut totals = Vec::with_capacity(draws.len());
    let (mut sum_rem, mut sum_n) = (0.0, 0.0);
    for &(n, pb) in draws {
        let pb = pb.clamp(1e-12, 1.0);
        let missed = if pb >= 1.0 {
            0.0
        } else {
            missed_count(n, pb, &mut rng)
        };
        totals.push(n as u64 + missed.min(u64::MAX as f64 / 2.0) as u64);
        sum_rem += 1.0 - pb.powi(n as i32 + 1);
        sum_n += n as f64;
    }
    let b = totals.len().max(1);
    let mut pick = |i: usize| {
        let i = i.min(b - 1);
        order_statistic(&mut totals, i, u64::cmp).unwrap_or(0)
    };
    let interval_95 = [
        pick((0.025 * b as f64).floor() as usize),
        pick(((0.975 * b as f64).ceil() as usize).max(1) - 1),
    ];
    // The point figure divides the finds by the median p̄ of the draws. Neither the mean
    // of n / p_b (1/p is convex: uncertainty in p alone would inflate it) nor n / E[p̄]
    // (averaging over what is not known pulls a high p̄ towards 0.5) would do: the
    // median keeps its place under any monotone transform, so it sits where the
    // calibration's best guess of p̄ does.
    let mut ps: Vec<f64> = draws.iter().map(|d| d.1.clamp(1e-12, 1.0)).collect();
    let middle = ps.len() / 2;
    let p_median = order_statistic(&mut ps, middle, f64::total_cmp).unwrap_or(1.0);
    let n_mean = sum_n / b as f64;
    let expected_total = if n_mean > 0.0 { n_mean / p_median } else { 0.0 };
    CalibratedEstimate {
        mean_detectability: p_median,
        effective_detectability: p_median,
        expected_total,
        expected_undetected: (expected_total - n_mean).max(0.0),
        expected_real_found: n_mean,
        interval_95,
        p_remaining: sum_rem / b as f64,
        draws: draws.len(),
        horvitz_thompson: None,
        p_by_draw: draws.iter().map(|d| d.1).collect(),
    }
}

/// The `i`-th smallest of `values` by `order` (0-based; `None` past the end), found
/// without a full sort: the value a sort would put there, in O(n).
fn order_statistic<T: Copy>(
    values: &mut [T],
    i: usize,
    order: impl FnMut(&T, &T) -> std::cmp::Ordering,
) -> Option<T> {
    if i >= values.len() {
        return None;
    }
    let (_, v, _) = values.select_nth_unstable_by(i, order);
    Some(*v)
}

/// Below this mean a count of items missed is drawn by inversion.
const INVERSION_MEAN: f64 = 64.0;

/// One count of items missed where `n` were found at probability `p` of finding each:
/// `NegativeBinomial(n + 1, p)`, `P(k) = C(k + n, k) p^(n+1) (1 − p)^k`. Where its mean
/// is small (as it is wherever the ground was seen), by inversion: one uniform, and the
/// mass function walked up from 0 by its ratio `(k + n + 1)(1 − p)/(k + 1)` until it
/// passes the uniform, a few products; otherwise as a Poisson of a Gamma rate. Both
/// draw the same distribution exactly.
fn missed_count(n: usize, p: f64, rng: &mut ChaCha8Rng) -> f64 {
    let (size, q) = ((n + 1) as f64, 1.0 - p);
    let ln_first = size * p.ln();
    if size * q / p <= INVERSION_MEAN && ln_first > -600.0 {
        let target: f64 = rng.random();
        let mut mass = ln_first.exp();
        let mut below = mass;
        let mut k = 0u64;
        // A tail that rounding leaves a hair short of the uniform ends where its mass
        // is gone.
        while below < target && mass > 0.0 {
            mass *= (k as f64 + size) / (k as f64 + 1.0) * q;
            k += 1;
            below += mass;
        }
        return k as f64;
    }
    let lambda = Gamma::new(size, q / p).map_or(0.0, |g| g.sample(rng));
    if lambda > 0.0 {
        Poisson::new(lambda).map_or(0.0, |d| d.sample(rng))
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::calibration::FieldCalibration;
    use crate::field::posterior::{TauPoint, TauPosterior};
    use crate::field::Form;

    /// A logistic calibration with fixed coefficients and no uncertainty at all.
    fn exact(alpha: f64, beta: f64) -> FieldCalibration {
        FieldCalibration {
            method: Form::Logistic,
            formula: String::new(),
            parameters: vec![],
            coefficients: vec![alpha, beta],
            covariance: vec![vec![0.0; 2]; 2],
            tau: 0.0,
            tau_ci95: [0.0, 0.0],
            tau_prior: String::new(),
            tau_zone: 0.0,
            tau_zone_from: 0,
            classes: vec!["A".into()],
            class_mix: vec![1.0],
            sites: 1,
            items: 0,
            found: 0,
            selection_method: String::new(),
            reason: String::new(),
            selection: vec![],
            warnings: vec![],
            bundles: vec![],
            precision: None,
            settings: None,
            posterior: TauPosterior {
                step: 0.0,
                points: vec![TauPoint {
                    tau: 0.0,
                    weight: 1.0,
                    coefficients: vec![alpha, beta],
                    covariance: vec![0.0; 4],
                }],
            },
        }
    }

    /// The negative-binomial quantile by summing its mass function.
    fn nb_quantile(r: u64, p: f64, q: f64) -> u64 {
        let mut cdf = 0.0;
        let mut pmf = p.powi(r as i32); // k = 0
        for k in 0..100_000u64 {
            cdf += pmf;
            if cdf >= q {
                return k;
            }
            pmf *= (k + r) as f64 / (k + 1) as f64 * (1.0 - p);
        }
        u64::MAX
    }

    #[test]
    fn order_statistics_are_the_sorted_values() {
        use rand::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for len in [1usize, 2, 7, 2000] {
            let mut v: Vec<f64> = (0..len)
                .map(|_| rng.random_range(0..50) as f64 / 7.0)
                .collect();
            v[0] = f64::NAN;
            let mut sorted = v.clone();
            sorted.sort_by(f64::total_cmp);
            for i in [0, len / 2, len - 1] {
                let got = order_statistic(&mut v, i, f64::total_cmp).unwrap();
                assert_eq!(got.to_bits(), sorted[i].to_bits(), "{len}: {i}");
            }
            assert_eq!(order_statistic(&mut v, len, f64::total_cmp), None);
        }
    }

    #[test]
    fn missed_counts_follow_the_negative_binomial_in_either_sampler() {
        // NB(n + 1, p): mean (n + 1)(1 − p)/p, variance (n + 1)(1 − p)/p². (4, 0.5) is
        // drawn by inversion, (99, 0.3) (mean 233) as a Poisson of a Gamma rate, (0,
        // 0.999) nearly always 0.
        for (n, p) in [(4usize, 0.5f64), (99, 0.3), (0, 0.999), (20, 0.25)] {
            let mut rng = ChaCha8Rng::seed_from_u64(7 + n as u64);
            let draws = 200_000;
            let xs: Vec<f64> = (0..draws).map(|_| missed_count(n, p, &mut rng)).collect();
            let r = (n + 1) as f64;
            let (mean, var) = (r * (1.0 - p) / p, r * (1.0 - p) / (p * p));
            let m = xs.iter().sum::<f64>() / draws as f64;
            let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (draws - 1) as f64;
            let se = (var / draws as f64).sqrt();
            assert!(
                (m - mean).abs() < 4.0 * se + 1e-9,
                "({n}, {p}): mean {m} vs {mean}"
            );
            // The sample variance's own spread: σ²·√(2/N + κ/N), κ the excess kurtosis
            // 6/r + p²/(r(1 − p)) (large for a rare count).
            let kurtosis = 6.0 / r + p * p / (r * (1.0 - p));
            let var_se = var * ((2.0 + kurtosis) / draws as f64).sqrt();
            assert!(
                (v - var).abs() < 4.0 * var_se,
                "({n}, {p}): var {v} vs {var}"
            );
            // The share at or below the distribution's median and 90 % point.
            for q in [0.5, 0.9] {
                let k = nb_quantile(n as u64 + 1, p, q);
                let exact: f64 = {
                    let mut pmf = p.powi(n as i32 + 1);
                    let mut cdf = pmf;
                    for j in 0..k {
                        pmf *= (j + n as u64 + 1) as f64 / (j + 1) as f64 * (1.0 - p);
                        cdf += pmf;
                    }
                    cdf
                };
                let share = xs.iter().filter(|&&x| x <= k as f64).count() as f64 / draws as f64;
                assert!(
                    (share - exact).abs() < 0.005,
                    "({n}, {p}) at {k}: {share} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn without_uncertainty_the_interval_is_the_negative_binomial_one() {
        let cal = exact(0.0, 1.0); // the map as it is
        let model = FieldModel::new(&cal, 20_000);
        // Half the zone at 0.8, a quarter at 0.4, a quarter unimaged: p̄ = 0.5.
        let sets = [ZoneCells::new(
            0,
            4.0,
            [(2.0, 0.8, 0.0), (1.0, 0.4, 0.0)].into_iter(),
        )];
        let e = calibrated_zone(&model, ("Z", ZoneEffect::Own), &sets, &[1.0], 0, &[None; 4]);
        assert!((e.mean_detectability - 0.5).abs() < 1e-12);
        assert!((e.expected_total - 8.0).abs() < 1e-9);
        assert!((e.p_remaining - (1.0 - 0.5f64.powi(5))).abs() < 1e-12);
        // N − 4 ~ NB(5, 0.5): its 2.5 / 97.5 % points, to Monte Carlo precision.
        let (lo, hi) = (
            4 + nb_quantile(5, 0.5, 0.025),
            4 + nb_quantile(5, 0.5, 0.975),
        );
        assert!(
            e.interval_95[0].abs_diff(lo) <= 1,
            "{:?} vs {lo}",
            e.interval_95
        );
        assert!(
            e.interval_95[1].abs_diff(hi) <= 1,
            "{:?} vs {hi}",
            e.interval_95
        );
        // Nothing found: the reference class's p̄.
        let none = calibrated_zone(&model, ("Z", ZoneEffect::Own), &sets, &[1.0], 0, &[]);
        assert_eq!(none.expected_total, 0.0);
        assert_eq!(none.interval_95[0], 0);
        assert!(none.interval_95[1].abs_diff(nb_quantile(1, 0.5, 0.975)) <= 1);
        // Seeded: the same figures again.
        assert_eq!(
            none,
            calibrated_zone(&model, ("Z", ZoneEffect::Own), &sets, &[1.0], 0, &[])
        );
    }

    #[test]
    fn a_calibration_moves_the_figures() {
        // Field recall below the map: α < 0 lowers every p.
        let low = exact(-1.0, 1.0);
        let m = FieldModel::new(&low, 4000);
        let sets = [ZoneCells::new(0, 1.0, [(1.0, 0.9, 0.0)].into_iter())];
        let e = calibrated_zone(
            &m,
            ("Z", ZoneEffect::Own),
            &sets,
            &[1.0],
            0,
            &[Some(0.9); 9],
        );
        let p = crate::field::form::expit(-1.0 + crate::field::form::logit(0.9));
        assert!((e.effective_detectability - p).abs() < 1e-12);
        assert!((e.expected_total - 9.0 / p).abs() < 1e-9);
        assert!(e.interval_95[0] >= 9 && e.interval_95[1] > 12);
    }

    #[test]
    fn classes_count_by_their_mix_not_by_the_finds_labels() {
        // Two classes, one seen at 0.9, one at 0.1, in equal numbers: an item present is
        // found with 0.5, whatever the finds were labelled.
        let cal = exact(0.0, 1.0);
        let m = FieldModel::new(&cal, 4000);
        let sets = [
            ZoneCells::new(0, 1.0, [(1.0, 0.9, 0.0)].into_iter()),
            ZoneCells::new(1, 1.0, [(1.0, 0.1, 0.0)].into_iter()),
        ];
        let e = calibrated_zone(
            &m,
            ("Z", ZoneEffect::Own),
            &sets,
            &[0.5, 0.5],
            1,
            &[None; 5],
        );
        assert!((e.effective_detectability - 0.5).abs() < 1e-12);
        assert!(
            (e.mean_detectability - 0.1).abs() < 1e-12,
            "the reference class's own"
        );
        assert!((e.expected_total - 10.0).abs() < 1e-9);
    }

    #[test]
    fn each_zone_departs_from_the_curve_by_its_own_effect() {
        // One cell at 0.5 (logit 0) and a zone spread of 0.8: each draw's p̄ is expit(v)
        // for v ~ N(0, 0.8²), drawn for each zone apart.
        let mut cal = exact(0.0, 1.0);
        cal.tau_zone = 0.8;
        let m = FieldModel::new(&cal, 20_000);
        let sets = [ZoneCells::new(0, 1.0, [(1.0, 0.5, 0.0)].into_iter())];
        let logits = |id: &str| -> Vec<f64> {
            let e = calibrated_zone(&m, (id, ZoneEffect::Own), &sets, &[1.0], 0, &[None; 5]);
            e.p_by_draw.iter().map(|&p| (p / (1.0 - p)).ln()).collect()
        };
        let (a, b) = (logits("A"), logits("B"));
        let n = a.len() as f64;
        let mean = a.iter().sum::<f64>() / n;
        let sd = (a.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt();
        assert!(
            mean.abs() < 0.03 && (sd - 0.8).abs() < 0.03,
            "mean {mean}, sd {sd}"
        );
        let cov = a.iter().zip(&b).map(|(x, y)| x * y).sum::<f64>() / n;
        assert!(
            (cov / 0.64).abs() < 0.05,
            "zones A and B correlate: {}",
            cov / 0.64
        );
        // Wider than without the zone spread, around the same centre.
        let with = calibrated_zone(&m, ("A", ZoneEffect::Own), &sets, &[1.0], 0, &[None; 5]);
        let without = calibrated_zone(
            &FieldModel::new(&exact(0.0, 1.0), 20_000),
            ("A", ZoneEffect::Own),
            &sets,
            &[1.0],
            0,
            &[None; 5],
        );
        assert!((with.effective_detectability - 0.5).abs() < 0.02);
        assert!(
            with.interval_95[1] > without.interval_95[1] + 2,
            "{:?} vs {:?}",
            with.interval_95,
            without.interval_95
        );
        // A region that takes no effect of its own (a whole site with zones): the
        // curve itself in every draw.
        let whole = calibrated_zone(&m, ("A", ZoneEffect::None), &sets, &[1.0], 0, &[None; 5]);
        assert!(whole.p_by_draw.iter().all(|&p| p == 0.5));
        assert_eq!(whole.interval_95, without.interval_95);
    }

    #[test]
    fn cells_merge_and_order_does_not_matter() {
        let a = ZoneCells::new(
            0,
            2.0,
            [(0.5, 0.7, 1.5), (0.5, 0.7, 1.504), (1.0, 0.3, 0.0)].into_iter(),
        );
        let b = ZoneCells::new(
            0,
            2.0,
            [(1.0, 0.3, 0.0), (0.5, 0.7, 1.504), (0.5, 0.7, 1.5)].into_iter(),
        );
        assert_eq!(a, b);
        assert_eq!(a.cells.len(), 2);
        assert!((a.cells.iter().map(|c| c.0).sum::<f64>() - 1.0).abs() < 1e-12);
    }
}
