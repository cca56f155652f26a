//! The honest check of a calibration: each site in turn is left out, the chosen form is
//! fitted on the others, and the left-out site's number of items present is estimated
//! from what was found there alone, as a clearance report would, then compared with the
//! number known. A 95 % interval should hold it about 19 times in 20.

use serde::Serialize;

use super::likelihood::Data;
use super::posterior::TauPosterior;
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

/// Leaves each site out in turn (needs two sites or more; none otherwise).
///
/// # Errors
/// As [`TauPosterior::new`] on the remaining sites.
pub fn leave_one_out(
    data: &Data,
    form: Form,
    tau_max: f64,
    draws: usize,
    seed: u64,
) -> Result<Vec<HeldOut>, FieldError> {
    if data.sites.len() < 2 {
        return Ok(vec![]);
    }
    let mut out = Vec::with_capacity(data.sites.len());
    for s in 0..data.sites.len() {
        let (train, test) = data.split(s);
        let post = TauPosterior::new(form, &train, tau_max)?;
        let d = post.draws(draws, seed ^ s as u64);
        let present = test.items();
        let found = test.found();
        let p: Vec<f64> = d
            .iter()
            .map(|draw| {
                test.units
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
        let predicted = test
            .units
            .iter()
            .map(|u| u.present * u.predicted)
            .sum::<f64>()
            / present;
        let present = present.round() as u64;
        out.push(HeldOut {
            site: test.units[0].site,
            found: found.round() as u64,
            present,
            predicted,
            calibrated: e.mean_detectability,
            expected: e.expected_total,
            interval_95: e.interval_95,
            covered: e.interval_95[0] <= present && present <= e.interval_95[1],
        });
    }
    Ok(out)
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
        let rows = leave_one_out(&data, Form::Logistic, 3.0, 2000, 11).unwrap();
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
