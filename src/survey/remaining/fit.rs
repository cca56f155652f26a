//! Empirical Bayes: the density distribution fitted to a site's zones (or a programme's
//! sites pooled) by the maximum of the zero-inflated negative-binomial marginal
//! likelihood times the hyperprior, by Newton's method on exact derivatives
//! ([`super::jet`]) or Nelder–Mead.

use statrs::function::gamma::digamma;

use super::jet::log_posterior_jet;
use super::newton::{is_maximum, laplace_points_from, newton_max_with};
use super::*;

/// A zone as the empirical-Bayes fit sees it: effective area `A p̄` and the finds.
#[derive(Debug, Clone)]
pub(super) struct FitZone<'a> {
    pub(super) effective_m2: f64,
    pub(super) finds: &'a [(f64, f64)],
    /// For finds that are a likelihood, `ln w − lnΓ(n + 1) + n ln E` per component, the
    /// part of its log-probability that does not depend on the fit's parameters.
    pub(super) fixed: Option<Vec<f64>>,
}

/// `ln(e^x + e^y)` without overflow.
pub(super) fn log_add(x: f64, y: f64) -> f64 {
    let top = x.max(y);
    if top == f64::NEG_INFINITY {
        return top;
    }
    top + ((x - top).exp() + (y - top).exp()).ln()
}

/// The parameters of the fit on the unconstrained scale: `[logit π, ln α, ln μ]`.
pub(super) use super::newton::Theta;

/// `ln π` and `ln(1 − π)` for `t = logit π`.
pub(super) fn ln_shares(t: f64) -> (f64, f64) {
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
pub(super) fn ln_finds_pmf(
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

/// `lnΓ(α + n) − lnΓ(α)` for whole counts n up to a bound, as a running sum of
/// logarithms: one logarithm per count for a whole site, instead of lnΓ per zone and
/// count at every evaluation of the fit. Counts that are not whole (expected
/// finds) or beyond the bound take lnΓ itself.
pub(super) struct LnGammaTable {
    alpha: f64,
    lg_alpha: f64,
    /// `shift[n] = lnΓ(α + n) − lnΓ(α)`.
    shift: Vec<f64>,
    /// With derivatives: `ψ(α + n) − ψ(α) = Σ_{k<n} 1/(α + k)` and `ψ′(α) − ψ′(α + n)
    /// = Σ_{k<n} 1/(α + k)²`, by the same running sums.
    psi: Vec<(f64, f64)>,
}

/// The largest count the table holds.
const TABLE_MAX: usize = 4096;

impl LnGammaTable {
    pub(super) fn new(alpha: f64, max_n: usize) -> LnGammaTable {
        let len = max_n.min(TABLE_MAX) + 1;
        let mut shift = Vec::with_capacity(len);
        let mut s = 0.0;
        for k in 0..len {
            shift.push(s);
            s += (alpha + k as f64).ln();
        }
        LnGammaTable {
            alpha,
            lg_alpha: ln_gamma(alpha),
            shift,
            psi: Vec::new(),
        }
    }

    /// As [`LnGammaTable::new`], with the digamma and trigamma differences too.
    pub(super) fn with_derivatives(alpha: f64, max_n: usize) -> LnGammaTable {
        let mut t = LnGammaTable::new(alpha, max_n);
        let (mut d1, mut d2) = (0.0, 0.0);
        for k in 0..t.shift.len() {
            t.psi.push((d1, d2));
            let inv = 1.0 / (alpha + k as f64);
            d1 += inv;
            d2 += inv * inv;
        }
        t
    }

    /// `(ψ(α + n) − ψ(α), ψ′(α) − ψ′(α + n))` (a table made
    /// [`LnGammaTable::with_derivatives`]).
    pub(super) fn psi(&self, n: f64) -> (f64, f64) {
        match self.index(n).and_then(|k| self.psi.get(k)) {
            Some(&d) => d,
            None => (
                digamma(self.alpha + n) - digamma(self.alpha),
                trigamma(self.alpha) - trigamma(self.alpha + n),
            ),
        }
    }

    /// The table's index for count `n`, when it has one.
    fn index(&self, n: f64) -> Option<usize> {
        (n.fract() == 0.0 && n >= 0.0 && n < self.shift.len() as f64).then_some(n as usize)
    }

    /// `lnΓ(α + n) − lnΓ(α)`.
    pub(super) fn shift(&self, n: f64) -> f64 {
        match self.index(n) {
            Some(k) => self.shift[k],
            None => ln_gamma(self.alpha + n) - self.lg_alpha,
        }
    }
}

/// ψ′(x), x > 0: the recurrence ψ′(x) = ψ′(x + 1) + 1/x² up to x ≥ 10, then the
/// asymptotic series to x⁻⁹ (error below 10⁻¹² there).
pub(super) fn trigamma(mut x: f64) -> f64 {
    let mut acc = 0.0;
    while x < 10.0 {
        acc += 1.0 / (x * x);
        x += 1.0;
    }
    let r = 1.0 / x;
    let r2 = r * r;
    acc + r + r2 / 2.0 + r * r2 * (1.0 / 6.0 - r2 * (1.0 / 30.0 - r2 * (1.0 / 42.0 - r2 / 30.0)))
}

/// The largest whole count among the zones' finds (for [`LnGammaTable`]).
pub(super) fn max_count(zones: &[FitZone]) -> usize {
    zones
        .iter()
        .flat_map(|z| z.finds.iter())
        .map(|&(_, n)| n)
        .filter(|n| n.is_finite())
        .fold(0.0, f64::max)
        .min(TABLE_MAX as f64) as usize
}

/// The log marginal likelihood of the zones at `[logit π, ln α, ln μ]`, up to a constant:
/// per zone the expected (over its finds) log of the zero-inflated negative binomial:
/// `ln(π + (1 − π)(1 + μE/α)^(−α))` for no find, and for n finds
/// `ln(1 − π) + lnΓ(α + n) − lnΓ(α) − α ln(1 + μE/α) + n ln μ − n ln(α + μE)`,
/// E = A p̄ (written to lose nothing when α is large). For detections whose count of
/// true finds is a likelihood, `ln Σ_n w_n P(n)` with P the full pmf (with `n ln E −
/// lnΓ(n + 1)`).
pub(super) fn log_marginal(zones: &[FitZone], theta: &Theta) -> f64 {
    let [t, a, m] = *theta;
    let (alpha, mu) = (a.exp(), m.exp());
    let (ln_empty, ln_full) = ln_shares(t);
    let table = LnGammaTable::new(alpha, max_count(zones));
    zones
        .iter()
        .map(|z| {
            let x = mu * z.effective_m2;
            let ln_none = -alpha * (x / alpha).ln_1p();
            let ln_zero = log_add(ln_empty, ln_full + ln_none);
            // ln μ − ln(α + μE), shared by every count.
            let per_find = m - (alpha + x).ln();
            let ln_some = |n: f64| ln_full + table.shift(n) + ln_none + n * per_find;
            if let Some(fixed) = &z.fixed {
                // ln Σ_n w_n P(n), the detections' likelihood: the terms' largest first
                // (no logarithm or exponential), then one exponential per term.
                let term = |(&(_, n), c): (&(f64, f64), &f64)| {
                    c + if n == 0.0 { ln_zero } else { ln_some(n) }
                };
                let top = z
                    .finds
                    .iter()
                    .zip(fixed)
                    .map(term)
                    .fold(f64::NEG_INFINITY, f64::max);
                if top == f64::NEG_INFINITY {
                    return top;
                }
                let sum: f64 = z
                    .finds
                    .iter()
                    .zip(fixed)
                    .map(|t| (term(t) - top).exp())
                    .sum();
                return top + sum.ln();
            }
            z.finds
                .iter()
                .map(|&(w, n)| w * if n == 0.0 { ln_zero } else { ln_some(n) })
                .sum::<f64>()
        })
        .sum()
}

/// The objective of the fit: log marginal likelihood plus log hyperprior.
pub(super) fn log_posterior(zones: &[FitZone], prior: &Hyperprior, theta: &Theta) -> f64 {
    log_marginal(zones, theta) + prior.log_density(theta)
}

/// Nelder–Mead maximisation of `f` from `start`, initial simplex steps `step`, until the
/// simplex's values agree to 10⁻¹¹ of their size or 4000 evaluations.
pub(super) fn nelder_mead(f: &dyn Fn(&Theta) -> f64, start: Theta, step: f64) -> Theta {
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
        // Relative: a sum over thousands of zones carries rounding far above 10⁻¹¹.
        if (simplex[0].1 - simplex[3].1).abs() < 1e-11 * simplex[0].1.abs().max(1.0) {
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
pub(super) fn from_theta(theta: &Theta) -> DensityGamma {
    let mut g = DensityGamma::from_mean(theta[1].exp(), theta[2].exp());
    g.empty = ln_shares(theta[0]).0.exp();
    g
}

/// `[logit π, ln α, ln μ]` of a density distribution.
pub(super) fn to_theta(g: &DensityGamma) -> Theta {
    let empty = g.empty.clamp(1e-12, 1.0 - 1e-12);
    [
        (empty / (1.0 - empty)).ln(),
        g.shape.ln(),
        g.mean_per_m2().ln(),
    ]
}

/// The empirical-Bayes fit of the density distribution to `zones` (imaged ones only):
/// the maximum over `[logit π, ln α, ln μ]` of the marginal likelihood times the
/// hyperprior: Newton's method from `start`, or without one from the best point of a
/// coarse grid (logit π and ln α in steps of 1.5 over [−6, 6], ln μ in steps of 1 over
/// ±9 about the hyperprior's centre); where Newton does not reach a maximum, Nelder–Mead from
/// there, restarted once from where it stops, polished by Newton. With no imaged zone,
/// the hyperprior's centre.
pub(super) fn fit_draw(
    zones: &[FitZone],
    prior: &Hyperprior,
    start: Option<&DensityGamma>,
) -> DensityGamma {
    let f = |theta: &Theta| log_posterior(zones, prior, theta);
    let exact = |theta: &Theta| {
        let j = log_posterior_jet(zones, prior, theta);
        (j.v, j.g, j.h)
    };
    let newton_max = |start: Theta| newton_max_with(&exact, start);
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
            // The grid's points evaluated in parallel, the best taken in the grid's
            // order (the first of equals), as one after the other would.
            let grid: Vec<Theta> = std::iter::once(centre)
                .chain((0..=8).flat_map(|i| {
                    (0..=8).flat_map(move |j| {
                        (0..=18).map(move |k| {
                            [
                                -6.0 + 1.5 * i as f64,
                                -6.0 + 1.5 * j as f64,
                                prior.ln_density_mean - 9.0 + k as f64,
                            ]
                        })
                    })
                }))
                .collect();
            let values: Vec<f64> = grid.par_iter().map(&f).collect();
            let mut best = (centre, values[0]);
            for (theta, &v) in grid.iter().zip(&values).skip(1) {
                if v > best.1 {
                    best = (*theta, v);
                }
            }
            (best.0, 1.0)
        }
    };
    // From a fit nearby (a calibration draw's, from the site's central fit) or the
    // grid's best point, Newton's method (damped where the objective is not concave)
    // converges in a few steps; Nelder–Mead is the fallback, whose end Newton then
    // polishes.
    let converged = newton_max(first).filter(|(_, at)| start.is_some() || is_maximum(at));
    if let Some((theta, _)) = converged {
        return from_theta(&theta);
    }
    let once = nelder_mead(&f, first, step);
    let twice = nelder_mead(&f, once, 0.05);
    from_theta(&newton_max(twice).map_or(twice, |(theta, _)| theta))
}

/// The zones at draw b as the fit takes them: imaged zones only, with the constant part
/// of each likelihood term (`ln w − lnΓ(n + 1) + n ln(A p̄)` per component of finds that
/// are a likelihood) worked out once rather than at every evaluation.
pub(super) fn fit_zones(zones: &[ZoneEvidence], b: usize) -> Vec<FitZone<'_>> {
    zones
        .iter()
        .filter(|z| !z.not_imaged())
        .map(|z| {
            let effective_m2 = z.area_m2 * z.p(b);
            let ln_e = effective_m2.ln();
            let fixed = z.finds.likelihood.then(|| {
                z.finds
                    .components
                    .iter()
                    .map(|&(w, n)| w.ln() - ln_gamma(n + 1.0) + n * ln_e)
                    .collect()
            });
            FitZone {
                effective_m2,
                finds: &z.finds.components,
                fixed,
            }
        })
        .filter(|z| z.effective_m2 > 0.0)
        .collect()
}

/// Checks the zones' draws; returns how many draws there are.
pub(super) fn draw_count(zones: &[ZoneEvidence]) -> Result<usize, RemainingError> {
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
pub(super) fn medians(zones: &[ZoneEvidence]) -> Vec<ZoneEvidence> {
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

/// The central fit of [`fit_density`] and the offsets of its Laplace points
/// ([`hyper_offsets`]), from one reading of the zones at their median p̄.
pub(super) fn fit_density_and_offsets(
    zones: &[ZoneEvidence],
    prior: &Hyperprior,
) -> (DensityGamma, Vec<Theta>) {
    let med = medians(zones);
    let fit = fit_zones(&med, 0);
    let central = fit_draw(&fit, prior, None);
    let offsets = hyper_offsets(&fit, prior, &central);
    (central, offsets)
}

/// Where the density distribution of a site may lie, given its zones as the central fit
/// sees them (`fit`: each zone at its median p̄) and that fit (`central`): the offsets
/// from `central` of the six points of the Laplace approximation of the fit's posterior
/// (the marginal likelihood times the hyperprior), on `[logit π, ln α, ln μ]`. A site of
/// few zones, or few finds, leaves its density distribution uncertain; figures averaged
/// over these points carry that uncertainty, where the fit alone would take the maximum
/// for the truth and make every zone's P(at least one remains) too sure. One zero offset
/// where there is no imaged zone or the posterior has no curvature at the fit.
pub(super) fn hyper_offsets(
    fit: &[FitZone],
    prior: &Hyperprior,
    central: &DensityGamma,
) -> Vec<Theta> {
    if fit.is_empty() {
        return vec![[0.0; 3]];
    }
    let x = to_theta(central);
    let j = log_posterior_jet(fit, prior, &x);
    let points =
        j.v.is_finite()
            .then(|| laplace_points_from(&x, &j.h))
            .flatten();
    match points {
        Some(points) => points
            .iter()
            .map(|p| [p[0] - x[0], p[1] - x[1], p[2] - x[2]])
            .collect(),
        None => vec![[0.0; 3]],
    }
}

/// `g` moved by `offset` on `[logit π, ln α, ln μ]`.
pub(super) fn shifted(g: &DensityGamma, offset: &Theta) -> DensityGamma {
    let t = to_theta(g);
    from_theta(&[t[0] + offset[0], t[1] + offset[1], t[2] + offset[2]])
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
