//! The honest check of a calibration: each site in turn is left out, the chosen form is
//! fitted on the others, and the left-out site's number of items present is estimated
//! from what was found there alone, as a clearance report would, then compared with the
//! number known. A 95 % interval should hold it about 19 times in 20.

use serde::Serialize;

use rayon::prelude::*;

use super::likelihood::Data;
use super::posterior::{GridFit, TauPosterior};
use super::refit::{polish, Anchor, Refits};
use super::{FieldError, Form};
use crate::survey::calibrated::count_estimate;

/// One site's held-out check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HeldOut {
    /// The site's position in the data.
    pub site: usize,
    /// Items found there.
    pub found: u64,
    /// Items known to be present.
    pub present: u64,
    /// The map's mean prediction over its items.
    pub predicted: f64,
    /// The calibrated mean probability (averaged over draws), from the other sites.
    pub calibrated: f64,
    /// Expected present, `found / p̄`.
    pub expected: f64,
    /// 95 % interval for the number present.
    pub interval_95: [u64; 2],
    /// Whether the interval holds the number present.
    pub covered: bool,
}

/// Leaves each site out in turn (needs two sites or more; none otherwise): `full` is
/// the posterior of `form` on all of `data`, whose grid the folds share. The folds run
/// in parallel; `fold_done` is called once per fold.
///
/// # Errors
/// As [`TauPosterior::new`] on the remaining sites.
pub fn leave_one_out(
    data: &Data,
    form: Form,
    full: &TauPosterior,
    draws: usize,
    seed: u64,
    refits: Refits,
    fold_done: &(dyn Fn() + Sync),
) -> Result<Vec<HeldOut>, FieldError> {
    if data.sites.len() < 2 {
        return Ok(vec![]);
    }
    let anchors: Vec<Anchor> = match refits {
        Refits::OneStep => full
            .points
            .par_iter()
            .map(|p| Anchor::new(form, data, &p.coefficients, p.tau))
            .collect(),
        Refits::Exact => vec![],
    };
    let tau_max = full.points.last().map_or(3.0, |p| p.tau);
    (0..data.sites.len())
        .into_par_iter()
        .map(|s| {
            let post = match one_step_posterior(form, data, s, full.step, &anchors) {
                Some(p) => p,
                None => TauPosterior::new(form, &data.split(s).0, tau_max)?,
            };
            let row = held_out(data, s, form, &post, draws, seed);
            fold_done();
            Ok(row)
        })
        .collect()
}

/// The posterior without site `s` from one-step refits at every grid point. The point of
/// highest weight is settled against the exact objective, and the difference between its
/// exact and its one-step objective is added to every point's, so that the weights stay
/// on one footing (the one-step error varies slowly along τ). `None` when there are no
/// anchors or a refit cannot be trusted.
fn one_step_posterior(
    form: Form,
    data: &Data,
    s: usize,
    step: f64,
    anchors: &[Anchor],
) -> Option<TauPosterior> {
    if anchors.is_empty() {
        return None;
    }
    let mut fits: Vec<GridFit> = anchors
        .iter()
        .map(|a| a.without(s))
        .collect::<Option<_>>()?;
    let approximate = TauPosterior::from_fits(form, step, fits.clone()).ok()?;
    let mode = (0..fits.len()).max_by(|&a, &b| {
        approximate.points[a]
            .weight
            .total_cmp(&approximate.points[b].weight)
    })?;
    let (settled, _) = polish(form, data, s, fits[mode].clone())?;
    let shift = settled.objective - fits[mode].objective;
    for f in &mut fits {
        f.objective += shift;
    }
    fits[mode] = settled;
    TauPosterior::from_fits(form, step, fits).ok()
}

/// Site `s`'s count of items estimated from what was found there, under the other
/// sites' posterior.
fn held_out(
    data: &Data,
    s: usize,
    form: Form,
    post: &TauPosterior,
    draws: usize,
    seed: u64,
) -> HeldOut {
    let (a, b) = data.sites[s];
    let units = &data.units[a..b];
    let d = post.draws(draws, seed ^ s as u64);
    let present: f64 = units.iter().map(|u| u.present).sum();
    let found: f64 = units.iter().map(|u| u.found).sum();
    let p: Vec<f64> = d
        .iter()
        .map(|draw| {
            units
                .iter()
                .map(|u| {
                    let eta = form.eta(&draw.theta, u, None) + draw.u;
                    u.present * super::form::expit(eta)
                })
                .sum::<f64>()
                / present
        })
        .collect();
    let draws: Vec<(usize, f64)> = p.iter().map(|&pb| (found as usize, pb)).collect();
    let e = count_estimate(&draws, seed.wrapping_add(s as u64));
    let predicted = units.iter().map(|u| u.present * u.predicted).sum::<f64>() / present;
    let present = present.round() as u64;
    HeldOut {
        site: units[0].site,
        found: found.round() as u64,
        present,
        predicted,
        calibrated: e.mean_detectability,
        expected: e.expected_total,
        interval_95: e.interval_95,
        covered: e.interval_95[0] <= present && present <= e.interval_95[1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::table1;

    #[test]
    fn table_1_held_out_intervals_hold_the_counts() {
        // Each environment of the paper's Table 1 from the other eight: the logistic
        // calibration's intervals hold the number present where the map's bound held
        // none (table1::uncalibrated_bound_held).
        let data = Data::new(table1::units(), 1);
        let full = TauPosterior::new(Form::Logistic, &data, 3.0).unwrap();
        let rows = leave_one_out(
            &data,
            Form::Logistic,
            &full,
            2000,
            11,
            Refits::OneStep,
            &|| {},
        )
        .unwrap();
        assert_eq!(rows.len(), 9);
        let held = rows.iter().filter(|r| r.covered).count();
        assert!(held >= 8, "{rows:#?}");
        for (r, t) in rows.iter().zip(table1::TABLE1.iter()) {
            assert_eq!((r.found, r.present), (t.found as u64, t.present as u64));
            assert!(
                r.calibrated < t.predicted,
                "{}: field recall runs below the map",
                t.name
            );
        }
    }
}
