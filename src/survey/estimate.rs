//! How many items were probably missed in a zone (Baur et al. 2024 §4.5; DOMAIN.md,
//! "What was missed"): "if one mine is found in a region with 10 % detectability, there
//! are likely nine other mines in that area".
//!
//! Three estimators, each for one zone:
//! - [`horvitz_thompson`]: from the detectabilities p_i of the n found items,
//!   `N̂ = Σ 1/p_i`, variance `Σ (1 − p_i)/p_i²`;
//! - [`per_area_by_class`]: each found item over its own class's mean detectability over
//!   the zone, `Σ_c n_c / D̄_c` (`n / D̄` for one class);
//! - [`upper_bound`]: the largest N still consistent at 95 % with finding only n,
//!   `max N with P(Binomial(N, D̄) ≤ n) ≥ 0.05`.
//!
//! A zone's D̄ counts ground that was not imaged (outside the raster, nodata, masked)
//! as detectability 0: nothing there could have been seen.

use serde::Serialize;
use statrs::distribution::{Binomial, DiscreteCDF};

/// Default floor on a detection's detectability (`--min-detectability`).
pub const DEFAULT_MIN_DETECTABILITY: f64 = 0.05;
/// The smallest floor accepted; smaller (or non-finite) floors are raised to it.
pub const MIN_FLOOR: f64 = 1e-6;
/// Default significance of the upper bound: 0.05, i.e. a 95 % bound.
pub const DEFAULT_ALPHA: f64 = 0.05;
/// Default cap on the upper bound's search; reached only when D̄ is tiny (for n = 0,
/// D̄ below about 3·10⁻⁷).
pub const DEFAULT_UPPER_BOUND_CAP: u64 = 10_000_000;

/// The Horvitz–Thompson estimate of a zone's total from its detections.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HorvitzThompson {
    /// Detections in the sums: every one found.
    pub n_used: usize,
    /// Detections where the map has no value (NaN, infinite or negative: nodata or
    /// unimaged ground), counted at the floor like any detectability below it.
    pub n_no_value: usize,
    /// Detectabilities raised to the floor (they were below it, or had no value).
    pub n_floored: usize,
    /// Detectabilities above 1, lowered to 1.
    pub n_clamped: usize,
    /// The floor applied.
    pub floor: f64,
    /// `N̂ = Σ 1/p_i`, the expected total present.
    pub expected_total: f64,
    /// `N̂ − n_used`, the expected number present but not detected (≥ 0).
    pub expected_undetected: f64,
    /// `Σ (1 − p_i)/p_i²`, the variance of N̂.
    pub variance: f64,
    /// `√variance`.
    pub std_error: f64,
}

/// Horvitz–Thompson over the detectabilities `p` (0–1) of the found items.
///
/// Every found item counts, so `N̂ ≥ n` always. Each p_i below `floor` is raised to it
/// and counted in `n_floored`; above 1 it is set to 1 (`n_clamped`); NaN, infinite or
/// negative values (no detectability there: nodata or unimaged ground) are taken as 0,
/// hence the floor, and also counted in `n_no_value`. `floor` itself is taken in
/// `[MIN_FLOOR, 1]` (NaN gives the default 0.05). With no detection everything is 0.
///
/// ```
/// use clearsight::survey::estimate::horvitz_thompson;
/// let ht = horvitz_thompson(&[0.1], 0.05);
/// assert!((ht.expected_total - 10.0).abs() < 1e-12);
/// assert!((ht.variance - 90.0).abs() < 1e-9);
/// ```
pub fn horvitz_thompson(p: &[f64], floor: f64) -> HorvitzThompson {
    let floor = if floor.is_nan() {
        DEFAULT_MIN_DETECTABILITY
    } else {
        floor.clamp(MIN_FLOOR, 1.0)
    };
    let mut ht = HorvitzThompson {
        n_used: 0,
        n_no_value: 0,
        n_floored: 0,
        n_clamped: 0,
        floor,
        expected_total: 0.0,
        expected_undetected: 0.0,
        variance: 0.0,
        std_error: 0.0,
    };
    // Summed in a fixed order, so the figure never depends on the input's order.
    let mut ordered = p.to_vec();
    ordered.sort_by(f64::total_cmp);
    for raw in ordered {
        let raw = if !raw.is_finite() || raw < 0.0 {
            ht.n_no_value += 1;
            0.0
        } else {
            raw
        };
        let pi = if raw < floor {
            ht.n_floored += 1;
            floor
        } else if raw > 1.0 {
            ht.n_clamped += 1;
            1.0
        } else {
            raw
        };
        ht.n_used += 1;
        ht.expected_total += 1.0 / pi;
        ht.variance += (1.0 - pi) / (pi * pi);
    }
    ht.expected_undetected = (ht.expected_total - ht.n_used as f64).max(0.0);
    ht.std_error = ht.variance.sqrt();
    ht
}

/// The per-area estimate `(expected total, expected undetected) = (n / D̄, n / D̄ − n)`
/// from the found count `n` and the zone's mean detectability `d_mean` (0–1; above 1 is
/// taken as 1). `None` when D̄ is unknown, NaN, or ≤ 0: nothing can be said per area.
pub fn per_area(n: usize, d_mean: Option<f64>) -> Option<(f64, f64)> {
    let d = usable_mean(d_mean)?;
    let total = n as f64 / d;
    Some((total, (total - n as f64).max(0.0)))
}

/// The per-area figures of a zone whose found items may be of several classes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PerArea {
    /// `Σ_i 1 / D̄_c(i)`: each found item over its own class's mean detectability over
    /// the zone (`n / D̄` when all are of one class).
    pub expected_total: f64,
    /// `expected_total − n` (≥ 0).
    pub expected_undetected: f64,
    /// The mean detectability behind the figures: `n / expected_total` when something
    /// was found (the harmonic mean of the found items' class D̄), else the reference
    /// class's D̄. The upper bound and P(miss) use it, so all per-area figures agree.
    pub effective_detectability: f64,
}

/// Per-area figures from `found_class_means`, the zone's mean detectability (0–1) of
/// each found item's own class, one entry per found item, and `reference`, the
/// reference class's D̄ (used when nothing was found).
///
/// `None` when a needed D̄ is unknown, NaN or ≤ 0 (a find on a class the zone shows no
/// detectability for, or nothing found on a zone with nothing imaged): no finite number
/// is consistent with the evidence then. D̄ above 1 is taken as 1.
///
/// ```
/// use clearsight::survey::estimate::per_area_by_class;
/// // Two items of a class seen at 0.5 and one of a class seen at 0.25: 2/0.5 + 1/0.25 = 8.
/// let p = per_area_by_class(&[0.5, 0.5, 0.25], Some(0.9)).unwrap();
/// assert!((p.expected_total - 8.0).abs() < 1e-12);
/// assert!((p.effective_detectability - 3.0 / 8.0).abs() < 1e-12);
/// ```
pub fn per_area_by_class(found_class_means: &[f64], reference: Option<f64>) -> Option<PerArea> {
    if found_class_means.is_empty() {
        let d = usable_mean(reference)?;
        return Some(PerArea {
            expected_total: 0.0,
            expected_undetected: 0.0,
            effective_detectability: d,
        });
    }
    let mut ordered = Vec::with_capacity(found_class_means.len());
    for &m in found_class_means {
        ordered.push(usable_mean(Some(m))?);
    }
    // Summed in a fixed order, so the figure never depends on the input's order.
    ordered.sort_by(f64::total_cmp);
    let total: f64 = ordered.iter().map(|d| 1.0 / d).sum();
    let n = ordered.len() as f64;
    Some(PerArea {
        expected_total: total,
        expected_undetected: (total - n).max(0.0),
        effective_detectability: (n / total).min(1.0),
    })
}

/// D̄ as the estimators use it: `None` unless finite and positive, at most 1.
fn usable_mean(d_mean: Option<f64>) -> Option<f64> {
    d_mean
        .filter(|d| d.is_finite() && *d > 0.0)
        .map(|d| d.min(1.0))
}

/// An upper bound on the number of items present.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct UpperBound {
    /// The largest N with `P(Binomial(N, D̄) ≤ n) ≥ α`, or the cap.
    pub count: u64,
    /// True when the search stopped at the cap: the true bound is larger.
    pub capped: bool,
}

/// The largest count N still consistent, at significance `alpha`, with finding only
/// `n` at mean detectability `d_mean`: `max N with P(Binomial(N, D̄) ≤ n) ≥ α`
/// (DOMAIN.md, "What was missed"; α = 0.05 for the 95 % bound). Always `count ≥ n`.
///
/// `P(Binomial(N, D̄) ≤ n)` falls as N grows, so the bound is found by doubling and then
/// bisecting over N with `statrs`' Binomial CDF; for n = 0 it equals
/// `⌊ln α / ln(1 − D̄)⌋`. D̄ = 1 gives n. The search stops at `cap` (at least n), and
/// says so. `None` when D̄ is unknown, NaN, or ≤ 0 (no finite bound exists) or α is not
/// in (0, 1).
///
/// # Runtime
/// O(log N) CDF evaluations, each O(1) amortised (a continued fraction).
///
/// ```
/// use clearsight::survey::estimate::upper_bound;
/// assert_eq!(upper_bound(0, Some(0.5), 0.05, 1000).unwrap().count, 4);
/// ```
pub fn upper_bound(n: usize, d_mean: Option<f64>, alpha: f64, cap: u64) -> Option<UpperBound> {
    let d = usable_mean(d_mean)?;
    if !(alpha > 0.0 && alpha < 1.0) {
        return None;
    }
    let n = n as u64;
    let cap = cap.max(n);
    let consistent = |big_n: u64| match Binomial::new(d, big_n) {
        Ok(b) => b.cdf(n) >= alpha,
        Err(_) => false,
    };
    if d >= 1.0 {
        return Some(UpperBound {
            count: n,
            capped: false,
        });
    }
    // Invariant: consistent(lo) (true at N = n, where the CDF is 1), !consistent(hi).
    let mut lo = n;
    let mut step = 1u64;
    let hi = loop {
        let probe = lo.saturating_add(step).min(cap);
        if probe == lo {
            return Some(UpperBound {
                count: cap,
                capped: true,
            });
        }
        if !consistent(probe) {
            break probe;
        }
        lo = probe;
        step = step.saturating_mul(2);
    };
    let mut hi = hi;
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if consistent(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(UpperBound {
        count: lo,
        capped: false,
    })
}

/// The closed form of [`upper_bound`] for n = 0: `⌊ln α / ln(1 − D̄)⌋`, i.e. the largest
/// N with `(1 − D̄)^N ≥ α`. `None` when D̄ ≤ 0 or unknown; 0 when D̄ = 1.
pub fn upper_bound_none_found(d_mean: Option<f64>, alpha: f64) -> Option<u64> {
    let d = usable_mean(d_mean)?;
    if d >= 1.0 {
        return Some(0);
    }
    let n = (alpha.ln() / (-d).ln_1p()).floor();
    (n.is_finite() && n >= 0.0).then_some(n as u64)
}

/// Probability that an item present in the zone was missed: `1 − D̄` (DOMAIN.md).
/// `None` when D̄ is unknown or NaN; D̄ is taken in [0, 1].
pub fn p_miss(d_mean: Option<f64>) -> Option<f64> {
    d_mean
        .filter(|d| d.is_finite())
        .map(|d| 1.0 - d.clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// P(Binomial(N, d) ≤ n) as the plain sum of the probability mass function, each
    /// term `C(N, k) d^k (1 − d)^(N − k)` built in logarithms.
    fn binomial_cdf_by_sum(big_n: u64, d: f64, n: u64) -> f64 {
        let mut ln_choose = 0.0; // ln C(N, 0)
        let mut total = 0.0;
        for k in 0..=n.min(big_n) {
            if k > 0 {
                ln_choose += ((big_n - k + 1) as f64).ln() - (k as f64).ln();
            }
            total += (ln_choose + k as f64 * d.ln() + (big_n - k) as f64 * (1.0 - d).ln()).exp();
        }
        total
    }

    /// The bound by walking N up from n until the summed CDF drops below α.
    fn bound_by_walking(n: u64, d: f64, alpha: f64) -> u64 {
        let mut big_n = n;
        while binomial_cdf_by_sum(big_n + 1, d, n) >= alpha {
            big_n += 1;
        }
        big_n
    }

    #[test]
    fn nothing_found_by_hand() {
        let ht = horvitz_thompson(&[], DEFAULT_MIN_DETECTABILITY);
        assert_eq!(
            (ht.n_used, ht.expected_total, ht.expected_undetected),
            (0, 0.0, 0.0)
        );
        assert_eq!((ht.variance, ht.std_error), (0.0, 0.0));
        // ⌊ln 0.05 / ln 0.1⌋ = ⌊1.30⌋, ⌊ln 0.05 / ln 0.5⌋ = ⌊4.32⌋, ⌊ln 0.05 / ln 0.9⌋ = ⌊28.4⌋.
        for (d, expect) in [(0.9, 1), (0.5, 4), (0.1, 28)] {
            let ub = upper_bound(0, Some(d), 0.05, DEFAULT_UPPER_BOUND_CAP).unwrap();
            assert_eq!(
                ub,
                UpperBound {
                    count: expect,
                    capped: false
                },
                "D = {d}"
            );
            assert_eq!(upper_bound_none_found(Some(d), 0.05), Some(expect));
        }
    }

    #[test]
    fn one_found_at_ten_percent() {
        let ht = horvitz_thompson(&[0.1], DEFAULT_MIN_DETECTABILITY);
        assert!((ht.expected_total - 10.0).abs() < 1e-12);
        assert!((ht.expected_undetected - 9.0).abs() < 1e-12);
        // (1 − 0.1) / 0.1² = 90.
        assert!((ht.variance - 90.0).abs() < 1e-9);
        assert!((ht.std_error - 90f64.sqrt()).abs() < 1e-9);
        assert_eq!((ht.n_floored, ht.n_clamped, ht.n_no_value), (0, 0, 0));
        let (total, missed) = per_area(1, Some(0.1)).unwrap();
        assert!((total - 10.0).abs() < 1e-12 && (missed - 9.0).abs() < 1e-12);
    }

    #[test]
    fn floors_clamps_and_invalid_values_are_reported() {
        // 0.01 floored to 0.05 → 20; 1.3 clamped to 1 → 1; NaN and −0.2 (no value)
        // taken as 0, hence floored → 20 each: every found item counts.
        let ht = horvitz_thompson(&[0.01, 1.3, f64::NAN, -0.2], 0.05);
        assert_eq!(
            (ht.n_used, ht.n_floored, ht.n_clamped, ht.n_no_value),
            (4, 3, 1, 2)
        );
        assert!((ht.expected_total - 61.0).abs() < 1e-12);
        assert!((ht.expected_undetected - 57.0).abs() < 1e-12);
        // 3 × (1 − 0.05) / 0.05² = 1140, plus 0 for p = 1.
        assert!((ht.variance - 1140.0).abs() < 1e-9);
        // Issue 10, item 9: a find on a nodata cell never leaves N̂ below the count found.
        let two = horvitz_thompson(&[0.9, f64::NAN], 0.05);
        assert!(two.expected_total >= 2.0, "{}", two.expected_total);
        let zero_floor = horvitz_thompson(&[0.0], 0.0);
        assert_eq!(zero_floor.floor, MIN_FLOOR);
        assert!(zero_floor.expected_total.is_finite());
        assert_eq!(
            horvitz_thompson(&[0.5], f64::NAN).floor,
            DEFAULT_MIN_DETECTABILITY
        );
    }

    #[test]
    fn no_detectability_means_no_per_area_estimate_or_bound() {
        for d in [None, Some(0.0), Some(-0.1), Some(f64::NAN)] {
            assert_eq!(per_area(3, d), None);
            assert_eq!(upper_bound(3, d, 0.05, 1000), None);
        }
        assert_eq!(p_miss(None), None);
        assert_eq!(p_miss(Some(0.0)), Some(1.0));
        assert!((p_miss(Some(0.8)).unwrap() - 0.2).abs() < 1e-15);
        assert_eq!(upper_bound(3, Some(0.5), 0.0, 1000), None);
    }

    #[test]
    fn full_detectability_bounds_at_the_found_count() {
        assert_eq!(
            upper_bound(7, Some(1.0), 0.05, 1000),
            Some(UpperBound {
                count: 7,
                capped: false
            })
        );
        assert_eq!(upper_bound(7, Some(1.5), 0.05, 1000).unwrap().count, 7);
        assert_eq!(per_area(7, Some(1.0)), Some((7.0, 0.0)));
        assert_eq!(upper_bound_none_found(Some(1.0), 0.05), Some(0));
    }

    #[test]
    fn tiny_detectability_hits_the_cap() {
        let ub = upper_bound(0, Some(1e-9), 0.05, DEFAULT_UPPER_BOUND_CAP).unwrap();
        assert_eq!(
            ub,
            UpperBound {
                count: DEFAULT_UPPER_BOUND_CAP,
                capped: true
            }
        );
        let ub = upper_bound(2, Some(0.001), 0.05, 100).unwrap();
        assert_eq!(
            ub,
            UpperBound {
                count: 100,
                capped: true
            }
        );
        // Below the cap the same search is exact: ⌊ln 0.05 / ln(1 − 10⁻⁴)⌋ = ⌊29955.82⌋.
        let ub = upper_bound(0, Some(1e-4), 0.05, DEFAULT_UPPER_BOUND_CAP).unwrap();
        assert_eq!((ub.count, ub.capped), (29955, false));
    }

    #[test]
    fn search_agrees_with_the_closed_form_for_none_found() {
        for i in 1..200 {
            let d = i as f64 / 200.0;
            let search = upper_bound(0, Some(d), 0.05, DEFAULT_UPPER_BOUND_CAP).unwrap();
            assert_eq!(
                Some(search.count),
                upper_bound_none_found(Some(d), 0.05),
                "D = {d}"
            );
        }
    }

    #[test]
    fn upper_bound_against_a_summed_binomial() {
        for n in [0u64, 1, 2, 5, 12, 40] {
            for d in [0.05, 0.2, 0.5, 0.77, 0.95, 0.99] {
                let ub = upper_bound(n as usize, Some(d), 0.05, DEFAULT_UPPER_BOUND_CAP).unwrap();
                assert_eq!(ub.count, bound_by_walking(n, d, 0.05), "n = {n}, D = {d}");
                assert!(!ub.capped);
            }
        }
    }

    #[test]
    fn per_area_divides_each_find_by_its_own_class() {
        // Issue 10, item 2: ten 6.1 cm items where that class is seen at 0.96 and the
        // 2 cm reference at 0.3: 10 / 0.96 ≈ 10.4, not 10 / 0.3 ≈ 33.
        let p = per_area_by_class(&[0.96; 10], Some(0.3)).unwrap();
        assert!((p.expected_total - 10.0 / 0.96).abs() < 1e-9);
        assert!((p.effective_detectability - 0.96).abs() < 1e-12);
        let ub = upper_bound(10, Some(p.effective_detectability), 0.05, 1000).unwrap();
        assert_eq!(ub.count, bound_by_walking(10, 0.96, 0.05));
        assert!(ub.count <= 13, "{}", ub.count);
        // Nothing found: the reference class's D̄.
        let none = per_area_by_class(&[], Some(0.3)).unwrap();
        assert_eq!(
            (none.expected_total, none.effective_detectability),
            (0.0, 0.3)
        );
        // Unknowable: a find where its class is not seen, or nothing imaged.
        assert_eq!(per_area_by_class(&[0.5, 0.0], Some(0.9)), None);
        assert_eq!(per_area_by_class(&[], Some(0.0)), None);
        // One class: the classic n / D̄.
        let one = per_area_by_class(&[0.25, 0.25], Some(0.25)).unwrap();
        assert_eq!(
            Some((one.expected_total, one.expected_undetected)),
            per_area(2, Some(0.25))
        );
    }

    proptest! {
        #[test]
        fn per_area_ignores_the_order_of_the_finds(
            mut d in proptest::collection::vec(0.01f64..1.0, 1..30),
            seed in 0u64..1000,
        ) {
            let a = per_area_by_class(&d, None).unwrap();
            let n = d.len();
            d.rotate_left((seed as usize) % n);
            d.swap(0, (seed as usize / 7) % n);
            prop_assert_eq!(per_area_by_class(&d, None).unwrap(), a);
            prop_assert!(a.expected_total >= n as f64 - 1e-9);
        }

        #[test]
        fn estimates_never_fall_below_the_found_count(
            p in proptest::collection::vec(-0.5f64..1.5, 0..40),
            d in 0.001f64..1.0,
        ) {
            let ht = horvitz_thompson(&p, DEFAULT_MIN_DETECTABILITY);
            prop_assert_eq!(ht.n_used, p.len());
            prop_assert!(ht.expected_total >= p.len() as f64 - 1e-9);
            prop_assert!(ht.expected_undetected >= 0.0 && ht.variance >= 0.0);
            let (total, _) = per_area(p.len(), Some(d)).unwrap();
            prop_assert!(total >= p.len() as f64 - 1e-9);
            let ub = upper_bound(p.len(), Some(d), 0.05, 100_000).unwrap();
            prop_assert!(ub.count >= p.len() as u64);
        }
    }
}
