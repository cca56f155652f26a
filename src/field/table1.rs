//! The paper's Table 1 (Baur et al. 2024; Ho = 4 cm): per field environment, the mean
//! Hv, the mean predicted detectability, and the items found of those present. It is
//! the pooled field evidence clearsight knows without a calibration of its own, and
//! what a report without one cites to say how far uncalibrated figures failed.

use super::calibration::{fit_calibration, FieldCalibration};
use super::{Data, FieldError, Unit};
use crate::survey::estimate::upper_bound;

/// One environment of Table 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Environment.
    pub name: &'static str,
    /// Mean Hv, metres.
    pub hv_m: f64,
    /// Mean predicted detectability, 0–1.
    pub predicted: f64,
    /// Items found.
    pub found: u32,
    /// Items present.
    pub present: u32,
}

/// Table 1 of the paper: Hv mean (cm → m), detectability mean (% → 0–1), found, total.
pub const TABLE1: [Row; 9] = [
    Row {
        name: "Tarp",
        hv_m: 0.0088,
        predicted: 0.9912,
        found: 71,
        present: 75,
    },
    Row {
        name: "Dirt",
        hv_m: 0.0074,
        predicted: 0.9911,
        found: 95,
        present: 100,
    },
    Row {
        name: "Gravel",
        hv_m: 0.0122,
        predicted: 0.9909,
        found: 60,
        present: 75,
    },
    Row {
        name: "Salt flats",
        hv_m: 0.0109,
        predicted: 0.9902,
        found: 25,
        present: 30,
    },
    Row {
        name: "Farm field",
        hv_m: 0.0624,
        predicted: 0.9839,
        found: 60,
        present: 72,
    },
    Row {
        name: "Grass + dirt",
        hv_m: 0.0333,
        predicted: 0.9779,
        found: 77,
        present: 100,
    },
    Row {
        name: "Grass + dirt (2)",
        hv_m: 0.0341,
        predicted: 0.9672,
        found: 83,
        present: 99,
    },
    Row {
        name: "Flower field",
        hv_m: 0.1325,
        predicted: 0.8102,
        found: 65,
        present: 100,
    },
    Row {
        name: "High vegetation",
        hv_m: 0.1238,
        predicted: 0.7791,
        found: 55,
        present: 100,
    },
];

/// Table 1's object height (Ho = 4 cm).
pub const HEIGHT_M: f64 = 0.04;

/// Table 1 as calibration units, one site per environment (Hv over Ho = 4 cm).
pub fn units() -> Vec<Unit> {
    TABLE1
        .iter()
        .enumerate()
        .map(|(i, r)| Unit::aggregated(i, 0, r.predicted, r.hv_m, HEIGHT_M, r.found, r.present))
        .collect()
}

/// The calibration a report without one of its own uses: fitted to Table 1, one site
/// per environment, its one class named `class`. Without Hv (`with_hv` false: the
/// report's raster has no Hv band) the forms that read Hv are not candidates.
/// Deterministic: the same class name gives the same calibration.
///
/// # Errors
/// As [`fit_calibration`] (not expected on Table 1).
pub fn calibration(class: &str, with_hv: bool) -> Result<FieldCalibration, FieldError> {
    let mut units = units();
    if !with_hv {
        for u in &mut units {
            u.log_hv_ratio = f64::NAN;
        }
    }
    let mut cal = fit_calibration(&Data::new(units, 1), &[class.to_string()])?;
    cal.warnings.push(format!(
        "the paper's Table 1 (nine field environments, YOLOv8 on PFM-1, objects {} cm tall), not this team's QA sites",
        100.0 * HEIGHT_M
    ));
    Ok(cal)
}

/// How the uncalibrated 95 % upper bound (the largest N consistent with finding what
/// was found at the predicted detectability) fared on Table 1: environments where it
/// held the number present, of all environments.
pub fn uncalibrated_bound_held() -> (usize, usize) {
    let held = TABLE1
        .iter()
        .filter(|r| {
            upper_bound(r.found as usize, Some(r.predicted), 0.05, 10_000_000)
                .is_some_and(|b| b.count >= r.present as u64)
        })
        .count();
    (held, TABLE1.len())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_1_calibration_finds_less_than_the_map_predicts() {
        // Found 591 of 751 (78.7 %) where the map predicted 93.3 % on average: the
        // calibration must put a typical environment's recall below its prediction.
        for with_hv in [true, false] {
            let cal = calibration("PFM-1", with_hv).unwrap();
            assert_eq!((cal.sites, cal.items), (9, 751));
            assert!(with_hv || !cal.method.uses_hv(), "{:?}", cal.method);
            let d = cal.draws(400, 1);
            let mean = |p: f64| {
                d.iter()
                    .map(|x| cal.probability(x, p, f64::NAN, 0))
                    .sum::<f64>()
                    / d.len() as f64
            };
            if !cal.method.uses_hv() {
                assert!(mean(0.99) < 0.95, "{}", mean(0.99));
                assert!(mean(0.80) < 0.80, "{}", mean(0.80));
            }
        }
    }

    #[test]
    fn the_uncalibrated_bound_fails_everywhere_in_table_1() {
        // The reading of the paper: the bound fails in 9 of 9 environments
        // (at most 73 on the tarp of 75 present, 62 on gravel of 75, …).
        assert_eq!(uncalibrated_bound_held(), (0, 9));
        let tarp = upper_bound(71, Some(0.9912), 0.05, 1000).unwrap().count;
        assert!(tarp < 75, "{tarp}");
        let total: u32 = TABLE1.iter().map(|r| r.present).sum();
        assert_eq!(total, 751);
    }
}
