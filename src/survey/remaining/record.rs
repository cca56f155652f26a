//! What a report keeps of each zone's evidence so that a programme can pool the density
//! distribution over its sites ([`fit_pooled`]) from the report folders alone:
//! summary.json's `remaining_model.evidence`, one [`EvidenceRecord`] per zone (and the
//! ground outside every zone) at its median detectability over the calibration's draws,
//! which is how every density fit reads a zone.

use serde::Deserialize;

use super::*;

/// One zone's evidence as summary.json records it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvidenceRecord {
    /// Area, m².
    pub area_m2: f64,
    /// The zone's mean detectability p̄ (0–1), its median over the calibration's draws.
    pub detectability_median: f64,
    /// The true finds as `(weight, count)` pairs, weights summing to 1, counts ascending.
    pub finds: Vec<(f64, f64)>,
    /// Whether the weights are a likelihood of the count (false detections at a rate
    /// per area, [`Finds::with_false_rate`]) rather than a distribution.
    pub finds_likelihood: bool,
}

impl EvidenceRecord {
    /// The records of `zones`, each at its median p̄ over the draws.
    pub fn of(zones: &[ZoneEvidence]) -> Vec<EvidenceRecord> {
        medians(zones)
            .into_iter()
            .map(|z| EvidenceRecord {
                area_m2: z.area_m2,
                detectability_median: z.detectability[0],
                finds: z.finds.components,
                finds_likelihood: z.finds.likelihood,
            })
            .collect()
    }

    /// The zone's evidence again, checked.
    ///
    /// # Errors
    /// [`RemainingError::BadFinds`] naming what is wrong: an area or a detectability
    /// that is not a finite number in range, no finds, a weight or count that is negative
    /// or not finite, counts out of order, or weights that do not sum to 1.
    pub fn to_evidence(&self) -> Result<ZoneEvidence, RemainingError> {
        let bad = |what: String| Err(RemainingError::BadFinds(what));
        if !(self.area_m2.is_finite() && self.area_m2 >= 0.0) {
            return bad(format!("area_m2 {} is not an area", self.area_m2));
        }
        if !(0.0..=1.0).contains(&self.detectability_median) {
            return bad(format!(
                "detectability_median {} is not in [0, 1]",
                self.detectability_median
            ));
        }
        let ok = |&(w, n): &(f64, f64)| w.is_finite() && w >= 0.0 && n.is_finite() && n >= 0.0;
        if self.finds.is_empty() || !self.finds.iter().all(ok) {
            return bad("finds must be (weight, count) pairs of numbers ≥ 0".into());
        }
        if self.finds.windows(2).any(|w| w[1].1 <= w[0].1) {
            return bad("the counts of finds must ascend".into());
        }
        let total: f64 = self.finds.iter().map(|c| c.0).sum();
        if (total - 1.0).abs() > 1e-6 {
            return bad(format!("the weights of finds sum to {total}, not 1"));
        }
        Ok(ZoneEvidence {
            area_m2: self.area_m2,
            detectability: vec![self.detectability_median],
            finds: Finds {
                components: self.finds.clone(),
                likelihood: self.finds_likelihood,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_record_reads_back_as_the_zone_at_its_median() {
        let zone = ZoneEvidence {
            area_m2: 250.0,
            detectability: vec![0.2, 0.9, 0.5, f64::NAN, 0.7],
            finds: Finds::with_false_rate(3, 0.002, 250.0).unwrap(),
        };
        let records = EvidenceRecord::of(std::slice::from_ref(&zone));
        // Sorted by hand, NaN as 0: 0, 0.2, 0.5, 0.7, 0.9.
        assert_eq!(records[0].detectability_median, 0.5);
        let text = serde_json::to_string(&records).unwrap();
        let back: Vec<EvidenceRecord> = serde_json::from_str(&text).unwrap();
        let again = back[0].to_evidence().unwrap();
        assert_eq!(again.detectability, vec![0.5]);
        assert_eq!(again.finds, zone.finds);
        assert_eq!(again.area_m2, 250.0);
        // The fit reads the record as it read the zone.
        let prior = Hyperprior::default();
        let direct = fit_density(&[zone.clone(), zone.clone()], &prior).unwrap();
        let read = fit_density(&[again.clone(), again], &prior).unwrap();
        assert_eq!(direct, read);
    }

    #[test]
    fn a_damaged_record_is_refused() {
        let good = EvidenceRecord {
            area_m2: 100.0,
            detectability_median: 0.8,
            finds: vec![(0.25, 0.0), (0.75, 1.0)],
            finds_likelihood: false,
        };
        assert!(good.to_evidence().is_ok());
        let cases = [
            EvidenceRecord {
                area_m2: -1.0,
                ..good.clone()
            },
            EvidenceRecord {
                detectability_median: 1.5,
                ..good.clone()
            },
            EvidenceRecord {
                finds: vec![],
                ..good.clone()
            },
            EvidenceRecord {
                finds: vec![(0.75, 1.0), (0.25, 0.0)],
                ..good.clone()
            },
            EvidenceRecord {
                finds: vec![(0.5, 0.0), (0.25, 1.0)],
                ..good.clone()
            },
        ];
        for c in cases {
            assert!(
                matches!(c.to_evidence(), Err(RemainingError::BadFinds(_))),
                "{c:?}"
            );
        }
    }
}
