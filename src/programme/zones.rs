//! One zone's remaining-items figures as a programme compares them, and the order in
//! which a programme's zones should be cleared.
//!
//! A zone's expected remaining items are the report's own headline: what remains
//! (`remaining_expected` and its 95 % interval, [`crate::survey::remaining`]), null for
//! a zone not imaged. Reports made before that figure existed are read as they were
//! made: the field-calibrated expected undetected when the site's model had a field
//! calibration, else the per-area `n / D̄ − n` (DOMAIN.md, "What was missed") with
//! `[0, U − n]`, `U` the one-sided 95 % upper bound on the number present (never below
//! the point estimate: the bound counts whole items). Figures are divided by the zone's area in hectares so that zones of
//! different sizes compare.

use std::cmp::Ordering;

use serde::Serialize;
use serde_json::{Map, Value};

/// Square metres per hectare.
const M2_PER_HA: f64 = 10_000.0;

/// Which of the report's estimates a zone's figures are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Estimator {
    /// What remains: nothing found weighed by how well the ground could be seen.
    Remaining,
    /// Through the model's field calibration (its intervals carry its uncertainty).
    Calibrated,
    /// Per area, `n / D̄ − n`, with the one-sided 95 % upper bound.
    PerArea,
}

impl Estimator {
    /// A short name for tables.
    pub fn label(self) -> &'static str {
        match self {
            Estimator::Remaining => "what remains",
            Estimator::Calibrated => "calibrated",
            Estimator::PerArea => "per area",
        }
    }
}

/// A zone's figures, as a programme ranks them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ZoneFigures {
    /// The zone's name in its report.
    pub name: String,
    /// Area, m².
    pub area_m2: f64,
    /// Items found.
    pub n_found: u64,
    /// Mean detectability of the reference class (0–1), when known.
    pub mean_detectability: Option<f64>,
    /// Share of the zone imaged with a valid detectability (0–1), when known.
    pub imaged_fraction: Option<f64>,
    /// Which estimate the figures are.
    pub estimator: Estimator,
    /// Expected items present but not found; `None` when no finite figure exists
    /// (nothing imaged where it matters): no number is ruled out.
    pub remaining: Option<f64>,
    /// 95 % interval for the items remaining: lower end, and upper end (`None`: no
    /// finite bound).
    pub interval: (f64, Option<f64>),
}

/// Why a zone's properties could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("property '{field}': {problem}")]
pub struct PropertyError {
    /// The property.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

fn number(p: &Map<String, Value>, field: &'static str) -> Result<Option<f64>, PropertyError> {
    match p.get(field) {
        None | Some(Value::Null) => Ok(None),
        Some(Value::Number(n)) => match n.as_f64() {
            Some(v) if v.is_finite() => Ok(Some(v)),
            _ => Err(PropertyError {
                field,
                problem: format!("{n} is not a finite number"),
            }),
        },
        Some(other) => Err(PropertyError {
            field,
            problem: format!("expected a number, found {other}"),
        }),
    }
}

fn required(p: &Map<String, Value>, field: &'static str) -> Result<f64, PropertyError> {
    number(p, field)?.ok_or(PropertyError {
        field,
        problem: "missing".into(),
    })
}

impl ZoneFigures {
    /// Reads the figures from the properties `clearsight report` writes on each zone of
    /// zones.geojson.
    ///
    /// # Errors
    /// A missing or non-numeric figure, or a negative area or count.
    pub fn from_properties(p: &Map<String, Value>) -> Result<Self, PropertyError> {
        let name = match p.get("name").or_else(|| p.get("id")) {
            Some(Value::String(s)) => s.clone(),
            Some(Value::Number(n)) => n.to_string(),
            _ => {
                return Err(PropertyError {
                    field: "name",
                    problem: "missing".into(),
                })
            }
        };
        let area_m2 = required(p, "area_m2")?;
        let n_found = required(p, "n_found")?;
        if area_m2 < 0.0 || n_found < 0.0 || n_found.fract() != 0.0 {
            return Err(PropertyError {
                field: if area_m2 < 0.0 { "area_m2" } else { "n_found" },
                problem: "must be a non-negative figure (and a whole count)".into(),
            });
        }
        let mean_detectability = number(p, "mean_detectability")?;
        let imaged_fraction = number(p, "imaged_fraction")?;
        let cal = number(p, "calibrated_expected_undetected")?;
        let headline = p.get("remaining_status").is_some_and(|v| !v.is_null());
        let (estimator, remaining, interval) = match cal {
            _ if headline => {
                let expected = number(p, "remaining_expected")?;
                let interval = match expected {
                    Some(_) => (
                        required(p, "remaining_lo_95")?,
                        Some(required(p, "remaining_hi_95")?),
                    ),
                    None => (0.0, None),
                };
                (Estimator::Remaining, expected, interval)
            }
            Some(undetected) => {
                let total = required(p, "calibrated_expected_total")?;
                let lo = required(p, "calibrated_interval_95_lo")?;
                let hi = required(p, "calibrated_interval_95_hi")?;
                let real_found = total - undetected;
                (
                    Estimator::Calibrated,
                    Some(undetected.max(0.0)),
                    ((lo - real_found).max(0.0), Some((hi - real_found).max(0.0))),
                )
            }
            None => {
                let remaining = number(p, "expected_undetected_per_area")?;
                let upper = number(p, "upper_bound_95")?;
                let remaining = remaining.map(|r| r.max(0.0));
                // The bound counts whole items: below one item it is n itself, while the
                // expectation may be a fraction of one; the interval must hold it.
                let hi = upper.map(|u| (u - n_found).max(remaining.unwrap_or(0.0)).max(0.0));
                (Estimator::PerArea, remaining, (0.0, hi))
            }
        };
        Ok(ZoneFigures {
            name,
            area_m2,
            n_found: n_found as u64,
            mean_detectability,
            imaged_fraction,
            estimator,
            remaining,
            interval,
        })
    }

    fn hectares(&self) -> Option<f64> {
        (self.area_m2 > 0.0).then_some(self.area_m2 / M2_PER_HA)
    }

    /// Expected remaining items per hectare; `None` for a zone of zero area or without a
    /// finite figure (see [`ZoneFigures::unbounded`]).
    pub fn remaining_per_ha(&self) -> Option<f64> {
        self.hectares().zip(self.remaining).map(|(ha, r)| r / ha)
    }

    /// The 95 % interval per hectare; the upper end `None` when unbounded. `None` for a
    /// zone of zero area.
    pub fn interval_per_ha(&self) -> Option<(f64, Option<f64>)> {
        let ha = self.hectares()?;
        Some((self.interval.0 / ha, self.interval.1.map(|u| u / ha)))
    }

    /// A zone of positive area with no finite figure: nothing imaged where it matters,
    /// so any number of items may remain.
    pub fn unbounded(&self) -> bool {
        self.area_m2 > 0.0 && self.remaining.is_none()
    }
}

/// The clearance order of a programme's zones, most urgent first: indices into `zones`
/// (each with its site's index).
///
/// Zones are ranked by expected remaining items per hectare, descending, a zone with no
/// finite figure above every finite one (nothing rules out that it is full); then by the
/// interval's upper end per hectare (unbounded first); then by site and name, so the
/// order is total and the same whatever order the sites were given in. Zones of zero
/// area come last.
///
/// # Runtime
/// O(z log z) for z zones.
pub fn clearance_order(zones: &[(usize, &ZoneFigures)], site_keys: &[String]) -> Vec<usize> {
    let key = |z: &ZoneFigures| -> (Option<f64>, Option<f64>) {
        if z.area_m2 <= 0.0 {
            return (None, None);
        }
        let r = z.remaining_per_ha().unwrap_or(f64::INFINITY);
        let hi = z
            .interval_per_ha()
            .map_or(f64::INFINITY, |(_, h)| h.unwrap_or(f64::INFINITY));
        (Some(r), Some(hi))
    };
    let mut order: Vec<usize> = (0..zones.len()).collect();
    order.sort_by(|&a, &b| {
        let ((sa, za), (sb, zb)) = (zones[a], zones[b]);
        let (ka, kb) = (key(za), key(zb));
        descending(ka.0, kb.0)
            .then_with(|| descending(ka.1, kb.1))
            .then_with(|| site_keys[sa].cmp(&site_keys[sb]))
            .then_with(|| za.name.cmp(&zb.name))
            .then_with(|| a.cmp(&b))
    });
    order
}

/// Larger first; `None` last.
fn descending(a: Option<f64>, b: Option<f64>) -> Ordering {
    match (a, b) {
        (Some(x), Some(y)) => y.total_cmp(&x),
        (Some(_), None) => Ordering::Less,
        (None, Some(_)) => Ordering::Greater,
        (None, None) => Ordering::Equal,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn props(v: Value) -> Map<String, Value> {
        v.as_object().unwrap().clone()
    }

    fn per_area(
        name: &str,
        area: f64,
        n: u64,
        undetected: Option<f64>,
        ub: Option<u64>,
    ) -> ZoneFigures {
        ZoneFigures::from_properties(&props(json!({
            "name": name, "area_m2": area, "n_found": n,
            "expected_undetected_per_area": undetected, "upper_bound_95": ub,
        })))
        .unwrap()
    }

    #[test]
    fn per_area_figures_and_one_sided_interval() {
        let z = per_area("A", 2_500.0, 4, Some(6.0), Some(17));
        assert_eq!(z.estimator, Estimator::PerArea);
        assert_eq!(z.remaining_per_ha(), Some(24.0));
        assert_eq!(z.interval_per_ha(), Some((0.0, Some(52.0))));
        assert!(!z.unbounded());
        // Below one item the bound is n itself; the interval still holds the estimate.
        let z = per_area("C", 10_000.0, 4, Some(0.04), Some(4));
        assert_eq!(z.interval, (0.0, Some(0.04)));
    }

    #[test]
    fn calibrated_interval_is_the_present_interval_less_the_real_finds() {
        let z = ZoneFigures::from_properties(&props(json!({
            "name": "B", "area_m2": 10_000.0, "n_found": 5,
            "expected_undetected_per_area": 1.0, "upper_bound_95": 9,
            "calibrated_expected_total": 12.0, "calibrated_expected_undetected": 7.5,
            "calibrated_interval_95_lo": 6, "calibrated_interval_95_hi": 20,
        })))
        .unwrap();
        assert_eq!(z.estimator, Estimator::Calibrated);
        // Real finds expected: 12 − 7.5 = 4.5 (a precision model discounts 0.5).
        assert_eq!(z.remaining, Some(7.5));
        assert_eq!(z.interval, (1.5, Some(15.5)));
    }

    #[test]
    fn what_remains_is_the_headline_when_the_report_has_it() {
        let z = ZoneFigures::from_properties(&props(json!({
            "name": "D", "area_m2": 5_000.0, "n_found": 0,
            "expected_undetected_per_area": 0.0, "upper_bound_95": 3,
            "remaining_status": "estimated", "remaining_expected": 2.5,
            "remaining_lo_95": 0, "remaining_hi_95": 9,
        })))
        .unwrap();
        assert_eq!(z.estimator, Estimator::Remaining);
        assert_eq!(z.remaining_per_ha(), Some(5.0));
        assert_eq!(z.interval, (0.0, Some(9.0)));
        // A zone not imaged has no finite figure, whatever the map's estimators say.
        let z = ZoneFigures::from_properties(&props(json!({
            "name": "E", "area_m2": 100.0, "n_found": 0,
            "expected_undetected_per_area": null, "upper_bound_95": null,
            "remaining_status": "not_imaged", "remaining_expected": null,
            "remaining_lo_95": null, "remaining_hi_95": null,
        })))
        .unwrap();
        assert!(z.unbounded());
    }

    #[test]
    fn bad_properties_name_the_field() {
        let e =
            ZoneFigures::from_properties(&props(json!({"name": "C", "n_found": 1}))).unwrap_err();
        assert_eq!(e.field, "area_m2");
        let e = ZoneFigures::from_properties(&props(
            json!({"name": "C", "area_m2": 1.0, "n_found": "x"}),
        ))
        .unwrap_err();
        assert_eq!(e.field, "n_found");
        let e = ZoneFigures::from_properties(&props(json!({"area_m2": 1.0, "n_found": 1})))
            .unwrap_err();
        assert_eq!(e.field, "name");
        let e = ZoneFigures::from_properties(&props(
            json!({"name": "C", "area_m2": -1.0, "n_found": 1}),
        ))
        .unwrap_err();
        assert_eq!(e.field, "area_m2");
    }

    #[test]
    fn order_is_by_density_unbounded_first_zero_area_last_and_independent_of_input_order() {
        let zs = [
            per_area("low", 10_000.0, 1, Some(1.0), Some(5)),
            per_area("dense-small", 100.0, 0, Some(0.5), Some(3)),
            per_area("unimaged", 500.0, 0, None, None),
            per_area("empty", 0.0, 0, None, None),
            per_area("tie-a", 10_000.0, 1, Some(1.0), Some(9)),
        ];
        let keys = vec!["s1".to_string(), "s2".to_string()];
        let tagged: Vec<(usize, &ZoneFigures)> = zs.iter().map(|z| (0, z)).collect();
        let names = |o: Vec<usize>, t: &[(usize, &ZoneFigures)]| -> Vec<String> {
            o.into_iter().map(|i| t[i].1.name.clone()).collect()
        };
        let want = ["unimaged", "dense-small", "tie-a", "low", "empty"];
        assert_eq!(names(clearance_order(&tagged, &keys), &tagged), want);
        let mut rev = tagged.clone();
        rev.reverse();
        assert_eq!(names(clearance_order(&rev, &keys), &rev), want);
    }

    #[test]
    fn equal_zones_of_two_sites_rank_by_site_then_name() {
        let z = per_area("Z", 10_000.0, 1, Some(2.0), Some(8));
        let tagged = vec![(1, &z), (0, &z)];
        let keys = vec!["alpha".to_string(), "beta".to_string()];
        assert_eq!(clearance_order(&tagged, &keys), vec![1, 0]);
    }
}
