//! The generating process of the study of `survey::remaining`, and the Bayes posterior
//! under it. It departs from the model the estimator fits on purpose:
//! - items come in clusters (1 + Poisson(3) items each, all in one cell of the zone), not
//!   as a Poisson count;
//! - zone densities are 0 in half the zones and uniform on 0–40 per 100 m² in the other
//!   half (a point mass and a uniform, not a Gamma); [`DensityLaw::Gamma`] puts a Gamma of
//!   the same mean and variance in place of the uniform, to measure how much of the
//!   estimator's error comes from that law alone;
//! - the detector's field recall departs from the map: the paper's Fig. 12 line
//!   (observed = 0.83 · predicted + 0.0714), and worse again in tall vegetation (× 0.8
//!   where the map says 0.3, × 0.6 where it says 0.1); recall varies from cell to cell
//!   within a zone, and a cluster sits in one cell;
//! - false positives at 7 % of the detections, uniform over the ground;
//! - some zones partly unimaged (recall 0 there), a few not imaged at all.
//!
//! Shared by the study (`examples/remaining_study`) and its fast version in the test suite
//! (`tests/remaining_study.rs`).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Poisson};
use statrs::distribution::{ContinuousCDF, Gamma};

/// Environments: name and the map's detectability there.
pub const ENVIRONMENTS: [(&str, f64); 5] = [
    ("bare", 0.99),
    ("short grass", 0.9),
    ("medium", 0.6),
    ("tall", 0.3),
    ("dense", 0.1),
];

/// Field recall below the Fig. 12 line in tall vegetation, by environment.
const TALL_FACTOR: [f64; 5] = [1.0, 1.0, 1.0, 0.8, 0.6];

/// Cells per zone (equal shares of its area).
pub const CELLS: usize = 16;

/// Mean extra items per cluster: a cluster holds 1 + Poisson(3) items.
pub const CLUSTER_EXTRA: f64 = 3.0;

/// Highest density, items per m² (40 per 100 m²).
pub const MAX_DENSITY: f64 = 0.4;

/// Share of detections that are false.
pub const FP_SHARE: f64 = 0.07;

/// Precision the estimator is given: 1 − [`FP_SHARE`].
pub const PRECISION: f64 = 1.0 - FP_SHARE;

/// Largest cluster size the Bayes computation sums over (P(S > 40) < 10⁻²⁵).
const MAX_CLUSTER: usize = 40;

/// Points of the midpoint rule over the uniform part of the density.
const DENSITY_POINTS: usize = 200;

/// The detector's field recall where the map says `pred`, in environment `env`.
pub fn true_recall(env: usize, pred: f64) -> f64 {
    if pred <= 0.0 {
        0.0
    } else {
        ((0.83 * pred + 0.0714) * TALL_FACTOR[env]).min(1.0)
    }
}

/// False positives per m², so that they are [`FP_SHARE`] of all detections on average.
pub fn false_positive_rate() -> f64 {
    let mean_density = 0.5 * 0.5 * MAX_DENSITY;
    let mean_recall: f64 = (0..ENVIRONMENTS.len())
        .map(|e| true_recall(e, ENVIRONMENTS[e].1))
        .sum::<f64>()
        / ENVIRONMENTS.len() as f64;
    mean_density * mean_recall * FP_SHARE / (1.0 - FP_SHARE)
}

/// One simulated zone, with its truth.
#[derive(Debug, Clone)]
pub struct SimZone {
    /// Index into [`ENVIRONMENTS`].
    pub env: usize,
    /// Area, m².
    pub area_m2: f64,
    /// The map's detectability per cell (0: unimaged).
    pub map_p: Vec<f64>,
    /// The field recall per cell (0: unimaged).
    pub true_p: Vec<f64>,
    /// The zone's density, items per m².
    pub density: f64,
    /// Items present.
    pub present: u64,
    /// Items found.
    pub found: u64,
    /// False detections.
    pub false_positives: u64,
}

impl SimZone {
    /// Detections: real finds and false ones.
    pub fn detections(&self) -> u64 {
        self.found + self.false_positives
    }

    /// Items remaining.
    pub fn remaining(&self) -> u64 {
        self.present - self.found
    }

    /// The map's mean detectability over the zone (unimaged cells 0).
    pub fn map_mean(&self) -> f64 {
        self.map_p.iter().sum::<f64>() / CELLS as f64
    }

    /// The field recall's mean over the zone (unimaged cells 0): a perfect calibration.
    pub fn true_mean(&self) -> f64 {
        self.true_p.iter().sum::<f64>() / CELLS as f64
    }
}

/// The law of the density of a zone that holds items.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DensityLaw {
    /// Uniform on 0–[`MAX_DENSITY`]: the study's process.
    Uniform,
    /// A Gamma of the uniform's mean and variance (shape 3, mean `MAX_DENSITY / 2`): the
    /// law the estimator assumes, all else in the process unchanged.
    Gamma,
}

impl DensityLaw {
    /// The Gamma of the uniform's mean and variance.
    fn gamma() -> Gamma {
        let mean = MAX_DENSITY / 2.0;
        Gamma::new(3.0, 3.0 / mean).expect("a valid Gamma")
    }

    /// One density drawn from the law.
    fn draw(self, rng: &mut ChaCha8Rng) -> f64 {
        match self {
            DensityLaw::Uniform => rng.random_range(0.0..MAX_DENSITY),
            DensityLaw::Gamma => Self::gamma().inverse_cdf(rng.random::<f64>()),
        }
    }

    /// The law's quantile at `u` in (0, 1).
    fn quantile(self, u: f64) -> f64 {
        match self {
            DensityLaw::Uniform => u * MAX_DENSITY,
            DensityLaw::Gamma => Self::gamma().inverse_cdf(u),
        }
    }
}

/// A site of `zones` zones, a pure function of `seed` and the density law.
pub fn simulate_site(seed: u64, zones: usize, law: DensityLaw) -> Vec<SimZone> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED_0030);
    let fp_rate = false_positive_rate();
    let jitter = Normal::new(0.0, 0.6).expect("a valid normal");
    (0..zones)
        .map(|_| {
            let env = rng.random_range(0..ENVIRONMENTS.len());
            let area_m2 = rng.random_range(50.0..200.0);
            let centre = ENVIRONMENTS[env].1;
            let logit = (centre / (1.0 - centre)).ln();
            let mut map_p: Vec<f64> = (0..CELLS)
                .map(|_| {
                    let z: f64 = logit + jitter.sample(&mut rng);
                    1.0 / (1.0 + (-z).exp())
                })
                .collect();
            let hole: f64 = rng.random();
            if hole < 0.02 {
                map_p.iter_mut().for_each(|p| *p = 0.0);
            } else if hole < 0.12 {
                let k = rng.random_range(2..=10);
                map_p.iter_mut().take(k).for_each(|p| *p = 0.0);
            }
            let true_p: Vec<f64> = map_p.iter().map(|&p| true_recall(env, p)).collect();
            let density = draw_density(&mut rng, law);
            let (present, found) = draw_items(&mut rng, density, &true_p, area_m2);
            let false_positives = poisson(&mut rng, fp_rate * area_m2);
            SimZone {
                env,
                area_m2,
                map_p,
                true_p,
                density,
                present,
                found,
                false_positives,
            }
        })
        .collect()
}

/// A zone's density: 0 for half the zones, drawn from `law` for the others.
pub fn draw_density(rng: &mut ChaCha8Rng, law: DensityLaw) -> f64 {
    if rng.random::<f64>() < 0.5 {
        0.0
    } else {
        law.draw(rng)
    }
}

/// Items present and found in a zone of this density, recall per cell and area: clusters
/// of 1 + Poisson(3) items at rate `density · area / 4`, each in a cell drawn uniformly,
/// each item found with its cell's recall.
pub fn draw_items(rng: &mut ChaCha8Rng, density: f64, true_p: &[f64], area_m2: f64) -> (u64, u64) {
    let clusters = poisson(rng, density * area_m2 / (1.0 + CLUSTER_EXTRA));
    let (mut present, mut found) = (0, 0);
    for _ in 0..clusters {
        let size = 1 + poisson(rng, CLUSTER_EXTRA);
        let cell = rng.random_range(0..true_p.len());
        present += size;
        found += (0..size)
            .filter(|_| rng.random::<f64>() < true_p[cell])
            .count() as u64;
    }
    (present, found)
}

/// A Poisson draw (0 for a mean of 0).
pub fn poisson(rng: &mut ChaCha8Rng, mean: f64) -> u64 {
    if mean > 0.0 {
        Poisson::new(mean).expect("a valid mean").sample(rng) as u64
    } else {
        0
    }
}

/// E[items remaining | detections] under the generating process itself, for a zone with
/// this recall per cell and area: the best any estimator can do on average.
///
/// Per density d, the clusters are a Poisson process of rate Λ = dA / 4; per cluster,
/// `g(j) = P(j found)` and `h(j) = E[missed; j found]` (mixtures over the cells and the
/// cluster size). The found count is compound Poisson (Panjer's recursion), the
/// detections that convolved with the false positives' Poisson, and by Mecke's formula
/// `E[R; D = k] = Λ Σ_j h(j) P(D = k − j)`. The density's law (half 0, half `law`) is
/// integrated by the midpoint rule on its quantiles.
pub fn bayes_expected_remaining(
    true_p: &[f64],
    area_m2: f64,
    detections: u64,
    law: DensityLaw,
) -> f64 {
    let k = detections as usize;
    // Cluster size pmf: 1 + Poisson(3).
    let mut size = vec![0.0; MAX_CLUSTER + 1];
    let mut pois = (-CLUSTER_EXTRA).exp();
    for (s, w) in size.iter_mut().enumerate().skip(1) {
        *w = pois;
        pois *= CLUSTER_EXTRA / s as f64;
    }
    let (mut g, mut h) = (vec![0.0; MAX_CLUSTER + 1], vec![0.0; MAX_CLUSTER + 1]);
    for &r in true_p {
        for (s, ws) in size.iter().enumerate().skip(1) {
            // Binomial(s, r) mass, by the recursion on j.
            let mut b = (1.0 - r).powi(s as i32);
            for j in 0..=s {
                if j > 0 {
                    b = if r >= 1.0 {
                        if j == s {
                            1.0
                        } else {
                            0.0
                        }
                    } else {
                        b * (s - j + 1) as f64 / j as f64 * r / (1.0 - r)
                    };
                }
                let w = ws * b / true_p.len() as f64;
                g[j] += w;
                h[j] += w * (s - j) as f64;
            }
        }
    }
    let fp_mean = false_positive_rate() * area_m2;
    let mut fp = vec![0.0; k + 1];
    let mut t = (-fp_mean).exp();
    for (i, f) in fp.iter_mut().enumerate() {
        *f = t;
        t *= fp_mean / (i + 1) as f64;
    }
    // (P(D = k), E[R; D = k]) at density d.
    let at = |d: f64| -> (f64, f64) {
        let lambda = d * area_m2 / (1.0 + CLUSTER_EXTRA);
        let mut found = vec![0.0; k + 1];
        found[0] = (-lambda * (1.0 - g[0])).exp();
        for n in 1..=k {
            let mut acc = 0.0;
            for j in 1..=n.min(MAX_CLUSTER) {
                acc += j as f64 * g[j] * found[n - j];
            }
            found[n] = lambda / n as f64 * acc;
        }
        let det: Vec<f64> = (0..=k)
            .map(|n| (0..=n).map(|i| found[i] * fp[n - i]).sum())
            .collect();
        let remaining: f64 = lambda
            * (0..=k.min(MAX_CLUSTER))
                .map(|j| h[j] * det[k - j])
                .sum::<f64>();
        (det[k], remaining)
    };
    let (p0, _) = at(0.0);
    let (mut num, mut den) = (0.0, 0.5 * p0);
    for i in 0..DENSITY_POINTS {
        let d = law.quantile((i as f64 + 0.5) / DENSITY_POINTS as f64);
        let (p, r) = at(d);
        num += 0.5 * r / DENSITY_POINTS as f64;
        den += 0.5 * p / DENSITY_POINTS as f64;
    }
    num / den
}

/// Area under the clearance curve when zones are cleared in `order`: the share of the
/// truly remaining items removed against the share of area cleared, linear within a
/// zone; and the share removed at each of `at` (shares of area). `None` when nothing
/// remains on the site.
pub fn clearance(zones: &[SimZone], order: &[usize], at: &[f64]) -> Option<(f64, Vec<f64>)> {
    let total_area: f64 = zones.iter().map(|z| z.area_m2).sum();
    let total: f64 = zones.iter().map(|z| z.remaining() as f64).sum();
    if total == 0.0 {
        return None;
    }
    let (mut x, mut y, mut auc) = (0.0, 0.0, 0.0);
    let mut points = vec![(0.0, 0.0)];
    for &i in order {
        let dx = zones[i].area_m2 / total_area;
        let dy = zones[i].remaining() as f64 / total;
        auc += dx * (y + 0.5 * dy);
        x += dx;
        y += dy;
        points.push((x, y));
    }
    let share_at = |a: f64| {
        for w in points.windows(2) {
            let ((x0, y0), (x1, y1)) = (w[0], w[1]);
            if a <= x1 {
                return y0 + (y1 - y0) * (a - x0) / (x1 - x0).max(1e-300);
            }
        }
        1.0
    };
    Some((auc, at.iter().map(|&a| share_at(a)).collect()))
}
