//! The map settings a field calibration was fitted with: the cell side, σ of the
//! high-pass, the least valid share of a cell, and each class's object height and
//! recall curve. A calibration corrects the map it was fitted on; applied to a map made
//! otherwise (1 m cells where it saw 0.5 m ones: Fcover and Hv per cell change, and so
//! does the prediction it corrects), its figures shift without a word. A report
//! compares its own settings with these ([`MapSettings::shifts`]).

use serde::{Deserialize, Serialize};

use crate::model::RecallModel;

/// One class as the map used it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassSetting {
    /// Class name.
    pub name: String,
    /// Object height, metres.
    pub height_m: f64,
    /// Recall curve slope k.
    pub k: f64,
    /// Recall curve midpoint X0, percent.
    pub x0: f64,
}

/// The settings of a detectability map.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MapSettings {
    /// Cell side as made (the cell raster's pixel), metres.
    pub cell_m: f64,
    /// σ of the high-pass, metres, when the raster records it (`SIGMA_M`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_m: Option<f64>,
    /// Least valid share of a cell (`--min-valid`), when the raster records it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_valid_frac: Option<f64>,
    /// The classes' heights and curves.
    pub classes: Vec<ClassSetting>,
}

/// Two settings are the same to a part in a million (they are read back from text).
fn same(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-6 * a.abs().max(b.abs())
}

impl MapSettings {
    /// The settings of a map of `cell_m` cells with σ and valid share as recorded, for
    /// `model`'s classes.
    pub fn new(
        cell_m: f64,
        sigma_m: Option<f64>,
        min_valid_frac: Option<f64>,
        model: &RecallModel,
    ) -> MapSettings {
        MapSettings {
            cell_m,
            sigma_m,
            min_valid_frac,
            classes: model
                .classes
                .iter()
                .map(|c| ClassSetting {
                    name: c.name.clone(),
                    height_m: c.height_m,
                    k: c.curve.k,
                    x0: c.curve.x0,
                })
                .collect(),
        }
    }

    /// Each setting in which `other` differs from `self`, in words with both values
    /// (`--cell 0.5 m, not 1 m`), in a fixed order. A setting either does not record is
    /// not compared; a class of `self` that `other` lacks is not either (a report may
    /// use fewer classes).
    pub fn shifts(&self, other: &MapSettings) -> Vec<String> {
        let mut out = Vec::new();
        if !same(self.cell_m, other.cell_m) {
            out.push(format!(
                "cell side (--cell): {} m in the calibration, {} m here",
                self.cell_m, other.cell_m
            ));
        }
        if let (Some(a), Some(b)) = (self.sigma_m, other.sigma_m) {
            if !same(a, b) {
                out.push(format!("σ (--sigma): {a} m in the calibration, {b} m here"));
            }
        }
        if let (Some(a), Some(b)) = (self.min_valid_frac, other.min_valid_frac) {
            if !same(a, b) {
                out.push(format!(
                    "least valid share (--min-valid): {a} in the calibration, {b} here"
                ));
            }
        }
        for c in &self.classes {
            let Some(o) = other.classes.iter().find(|o| o.name == c.name) else {
                continue;
            };
            if !same(c.height_m, o.height_m) {
                out.push(format!(
                    "class {} object height: {} m in the calibration, {} m here",
                    c.name, c.height_m, o.height_m
                ));
            }
            if !(same(c.k, o.k) && same(c.x0, o.x0)) {
                out.push(format!(
                    "class {} recall curve: k {} X0 {} in the calibration, k {} X0 {} here",
                    c.name, c.k, c.x0, o.k, o.x0
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_differing_setting_is_named_once() {
        let m = RecallModel::paper_at_heights(&[0.02, 0.04]);
        let cal = MapSettings::new(0.5, Some(0.125), Some(0.5), &m);
        assert!(cal.shifts(&cal.clone()).is_empty());
        // Read back from text: the same.
        assert!(cal
            .shifts(&MapSettings::new(0.5000000001, Some(0.125), Some(0.5), &m))
            .is_empty());
        let mut other = MapSettings::new(1.0, Some(0.25), None, &m);
        other.classes[1].height_m = 0.05;
        other.classes[0].k = -0.2;
        let s = cal.shifts(&other);
        assert_eq!(s.len(), 4, "{s:?}");
        assert!(s[0].contains("--cell") && s[0].contains("0.5 m") && s[0].contains("1 m"));
        assert!(s[1].contains("--sigma"));
        assert!(s[2].contains("recall curve"));
        assert!(s[3].contains("object height"));
        // Unknown on either side: not compared.
        let unknown = MapSettings::new(0.5, None, None, &m);
        assert!(cal.shifts(&unknown).is_empty());
    }
}
