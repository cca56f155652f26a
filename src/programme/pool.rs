//! Field recall against prediction over a programme's sites (paper §3.2, Fig. 12: the
//! paper pools nine minefields): each site's observed recall beside its mean predicted
//! detectability, with a Wilson 95 % interval, and the rolling fit over every truth
//! item of every site.

use serde::Serialize;

use crate::survey::calibration::{wilson_interval, Interval, Z_95};
use crate::survey::qa::{field_recall, FieldRecallQa, QaItem, QaParams};

/// One site's truth items, as its report's QA scored them.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteItems {
    /// The items on the raster with a prediction.
    pub items: Vec<QaItem>,
}

/// One site's field recall beside its prediction.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SiteRecall {
    /// Truth items with a prediction.
    pub n_items: usize,
    /// Of them, found.
    pub n_found: usize,
    /// Observed recall, 0–1.
    pub recall: f64,
    /// Wilson 95 % interval of the observed recall.
    pub recall_95: Interval,
    /// Mean predicted detectability over the items, 0–1.
    pub mean_predicted: f64,
    /// The prediction lies above the interval: the map promised more than the detector
    /// delivered on this site (its remaining-items figures are likely too low).
    pub below_prediction: bool,
    /// The prediction lies below the interval.
    pub above_prediction: bool,
}

/// Field recall over the whole programme.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PooledRecall {
    /// Per site with truth items, in the order given (`None`: no item with a prediction).
    pub sites: Vec<Option<SiteRecall>>,
    /// Every site's items together.
    pub pooled: Option<SiteRecall>,
    /// The rolling fit over the pooled items, as one site's QA computes it.
    pub qa: FieldRecallQa,
}

/// One set of items' recall; `None` when empty.
pub fn site_recall(items: &[QaItem]) -> Option<SiteRecall> {
    let valid: Vec<&QaItem> = items.iter().filter(|i| i.predicted.is_finite()).collect();
    let n = valid.len();
    let found = valid.iter().filter(|i| i.found).count();
    let w = wilson_interval(found, n, Z_95)?;
    let mean_predicted = valid
        .iter()
        .map(|i| i.predicted.clamp(0.0, 1.0))
        .sum::<f64>()
        / n as f64;
    Some(SiteRecall {
        n_items: n,
        n_found: found,
        recall: found as f64 / n as f64,
        recall_95: w,
        mean_predicted,
        below_prediction: mean_predicted > w.upper,
        above_prediction: mean_predicted < w.lower,
    })
}

/// Pools the sites' items.
///
/// # Runtime
/// O(n log n) in the pooled items.
pub fn pooled_recall(sites: &[SiteItems], params: &QaParams) -> PooledRecall {
    let all: Vec<QaItem> = sites.iter().flat_map(|s| s.items.iter().copied()).collect();
    PooledRecall {
        sites: sites.iter().map(|s| site_recall(&s.items)).collect(),
        pooled: site_recall(&all),
        qa: field_recall(&all, params),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn items(pairs: &[(f64, bool)]) -> Vec<QaItem> {
        pairs
            .iter()
            .map(|&(predicted, found)| QaItem { predicted, found })
            .collect()
    }

    #[test]
    fn recall_and_flags_against_a_direct_count() {
        // 20 items predicted at 0.9, 8 found: recall 0.4, Wilson upper well below 0.9.
        let mut v = vec![(0.9, true); 8];
        v.extend(vec![(0.9, false); 12]);
        let r = site_recall(&items(&v)).unwrap();
        assert_eq!((r.n_items, r.n_found), (20, 8));
        assert!((r.recall - 0.4).abs() < 1e-12);
        assert!((r.mean_predicted - 0.9).abs() < 1e-12);
        assert!(r.below_prediction && !r.above_prediction);
        let fine = site_recall(&items(&[(0.5, true), (0.5, false)])).unwrap();
        assert!(!fine.below_prediction && !fine.above_prediction);
        assert!(site_recall(&[]).is_none());
    }

    #[test]
    fn pooled_is_every_item_of_every_site() {
        let a = SiteItems {
            items: items(&[(0.2, false), (0.8, true)]),
        };
        let b = SiteItems {
            items: items(&[(0.6, true)]),
        };
        let empty = SiteItems { items: vec![] };
        let p = pooled_recall(
            &[a, empty, b],
            &QaParams {
                window: 2,
                n_bins: 10,
            },
        );
        assert_eq!(p.sites.len(), 3);
        assert!(p.sites[1].is_none());
        let pooled = p.pooled.unwrap();
        assert_eq!((pooled.n_items, pooled.n_found), (3, 2));
        assert!((pooled.mean_predicted - (0.2 + 0.8 + 0.6) / 3.0).abs() < 1e-12);
        // Rolling means of 2 over the items sorted by prediction: (0.2,0.6) and (0.6,0.8).
        let r = p.qa.rolling.unwrap();
        assert_eq!(r.predicted_pct.len(), 2);
        assert!(
            (r.predicted_pct[0] - 40.0).abs() < 1e-9 && (r.observed_pct[0] - 50.0).abs() < 1e-9
        );
        assert!(
            (r.predicted_pct[1] - 70.0).abs() < 1e-9 && (r.observed_pct[1] - 100.0).abs() < 1e-9
        );
    }
}
