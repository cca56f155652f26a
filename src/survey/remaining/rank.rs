//! The clearance order: zones ranked by the chosen figure of what remains, a zone with no
//! finite figure first.

use super::*;

/// Which figure orders the zones for clearance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum RankBy {
    /// Expected remaining per hectare (the default: clearing costs area).
    #[default]
    RemainingPerHa,
    /// Expected remaining.
    Remaining,
    /// P(at least one remains).
    PAny,
}

impl RankBy {
    /// Every choice, in the order the CLI lists them.
    pub const ALL: [RankBy; 3] = [RankBy::RemainingPerHa, RankBy::Remaining, RankBy::PAny];

    /// The name, as the CLI, summary.json and the page spell it.
    pub fn name(self) -> &'static str {
        match self {
            RankBy::RemainingPerHa => "remaining-per-ha",
            RankBy::Remaining => "remaining",
            RankBy::PAny => "p-any",
        }
    }
}

impl std::str::FromStr for RankBy {
    type Err = String;

    fn from_str(s: &str) -> Result<RankBy, String> {
        RankBy::ALL
            .into_iter()
            .find(|r| r.name() == s)
            .ok_or_else(|| {
                format!("unknown ranking '{s}': choose remaining-per-ha, remaining or p-any")
            })
    }
}

/// Significant digits the ranking compares figures to.
const RANK_DIGITS: i32 = 6;

/// `x` to [`RANK_DIGITS`] significant digits: figures that differ only by rounding (one
/// build's exponential against another's, a fit converged a step further) compare
/// equal, so that their order falls to the next key instead of to noise (unless they
/// straddle a rounding edge).
fn settled(x: f64) -> f64 {
    to_significant(x, RANK_DIGITS)
}

/// `x` rounded to `digits` significant digits (0 and figures that are not numbers as
/// they are).
pub(crate) fn to_significant(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    let v = (x * scale).round() / scale;
    // Below about 10⁻³⁰³ the scale overflows: such a figure is its own rounding.
    if v.is_finite() {
        v
    } else {
        x
    }
}

/// The clearance order: indices into `zones`, most urgent first. Zones not imaged come
/// first (larger first: more ground where anything may be), then zones by the figure `by`
/// names, descending, ties by the upper end of the 95 % interval (per ha for
/// `RemainingPerHa`), then by position, so that the order is total and deterministic.
/// Figures are compared to six significant digits, so that two that differ by rounding
/// alone tie (unless they straddle a sixth digit's rounding edge).
pub fn rank(zones: &[Remaining], by: RankBy) -> Vec<usize> {
    let key = |z: &Remaining| {
        let (figure, upper) = match by {
            RankBy::RemainingPerHa => (z.expected_per_ha, z.interval_95_per_ha.map(|i| i[1])),
            RankBy::Remaining => (z.expected, z.interval_95.map(|i| i[1] as f64)),
            RankBy::PAny => (z.p_any, z.interval_95.map(|i| i[1] as f64)),
        };
        (figure.map(settled), upper.map(settled))
    };
    let descending = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(x), Some(y)) => y.total_cmp(&x),
        (Some(_), None) => Ordering::Less,
        (None, Some(_)) => Ordering::Greater,
        (None, None) => Ordering::Equal,
    };
    let mut order: Vec<usize> = (0..zones.len()).collect();
    order.sort_by(|&i, &j| {
        let (a, b) = (&zones[i], &zones[j]);
        let unimaged = |z: &Remaining| z.status == Status::NotImaged;
        unimaged(b)
            .cmp(&unimaged(a))
            .then_with(|| match unimaged(a) {
                true => b.area_m2.total_cmp(&a.area_m2),
                false => {
                    let (ka, kb) = (key(a), key(b));
                    descending(ka.0, kb.0).then_with(|| descending(ka.1, kb.1))
                }
            })
            .then_with(|| i.cmp(&j))
    });
    order
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_settle_to_six_digits_whatever_their_size() {
        assert_eq!(settled(123.456789), 123.457);
        assert_eq!(settled(-0.000123456789), -0.000123457);
        assert_eq!(settled(9.9999996e12), 1.0e13);
        for x in [1e-305, 5e-320, f64::MIN_POSITIVE, 1e300, 0.0] {
            assert!(settled(x).is_finite(), "{x}");
        }
    }
}
