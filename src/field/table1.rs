//! The paper's Table 1 (Baur et al. 2024; Ho = 4 cm): per field environment, the mean
//! Hv, the mean predicted detectability, and the items found of those present. It is
//! the pooled field evidence clearsight knows without a calibration of its own, and
//! what a report without one cites to say how far uncalibrated figures failed.

use super::Unit;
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
