//! Vegetation growth as a shifted threshold on today's vegetation height (DOMAIN.md,
//! "Forecasting"; paper §5).
//!
//! Foliar cover counts the pixels whose vegetation height `veg` (the DSM's high-pass)
//! is above the object's height Ho. Growth acts on vegetated pixels only (`veg > v0`,
//! `--vegetated-above`): bare ground does not grow. Whatever the growth, the pixels
//! that will be above Ho on day `t` are the pixels above one threshold of today's `veg`:
//!
//! - additive growth `r` per day: `veg + r·t > Ho ⇔ veg > Ho − r·t`;
//! - relative growth `p` per day, compounded: `veg·(1 + p)ᵗ > Ho ⇔ veg > Ho / (1 + p)ᵗ`;
//!
//! and with `T` that shifted threshold, the mask of vegetated pixels makes it
//! `min(Ho, max(v0, T))` ([`Growth::threshold`]). A cut to a length `c` today, before the
//! growth ([`Scenario::cut_to_m`]), lowers every pixel to `min(veg, c)`; the stubble of
//! vegetated pixels still grows. So each date of each scenario is one more threshold in
//! the same pass over the DSM.

use std::fmt;

use serde::Serialize;

use crate::text::number;
use crate::units::parse_length_m;

/// Largest additive rate accepted, metres per day: faster than any grass.
pub const MAX_ADDITIVE_M_PER_DAY: f64 = 0.1;
/// Largest relative rate accepted, per day (50 %: height doubling in under two days).
pub const MAX_RELATIVE_PER_DAY: f64 = 0.5;
/// Largest forecast horizon, days (a year).
pub const MAX_DAY: u32 = 366;

/// How vegetation grows.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Growth {
    /// Every vegetated pixel gains this height per day, metres.
    Additive {
        /// Metres per day, ≥ 0.
        m_per_day: f64,
    },
    /// Every vegetated pixel's height is multiplied by `1 + per_day` each day.
    Relative {
        /// Fraction per day, ≥ 0 (0.03 = 3 %/day).
        per_day: f64,
    },
}

/// Why a growth rate was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("growth rate '{text}': {why}")]
pub struct GrowthError {
    /// The text given.
    pub text: String,
    /// What is wrong, with an example of what is right.
    pub why: String,
}

impl std::str::FromStr for Growth {
    type Err = GrowthError;

    /// Parses `1cm/day`, `5mm/d`, `0.01/day` (metres), `3%/day`, `2cm/week`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why: &str| GrowthError {
            text: s.to_string(),
            why: why.to_string(),
        };
        let (amount, per) = s
            .trim()
            .split_once('/')
            .ok_or_else(|| err("give an amount per day, e.g. 1cm/day or 3%/day"))?;
        let days = match per.trim().to_ascii_lowercase().as_str() {
            "day" | "d" => 1.0,
            "week" | "wk" | "w" => 7.0,
            _ => return Err(err("the period must be day or week, e.g. 1cm/day")),
        };
        let amount = amount.trim();
        let growth = match amount.strip_suffix('%') {
            Some(pct) => {
                let p: f64 = pct
                    .trim()
                    .parse()
                    .map_err(|_| err("the percentage is not a number, e.g. 3%/day"))?;
                // Compounded: a weekly rate is the daily one that compounds to it.
                Growth::Relative {
                    per_day: (1.0 + p / 100.0).powf(1.0 / days) - 1.0,
                }
            }
            None => {
                let m = parse_length_m(amount)
                    .map_err(|e| err(&format!("{e}; e.g. 1cm/day or 3%/day")))?;
                Growth::Additive {
                    m_per_day: m / days,
                }
            }
        };
        growth.validate().map_err(|why| err(&why))?;
        Ok(growth)
    }
}

impl fmt::Display for Growth {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Growth::Additive { m_per_day } => write!(f, "{} cm/day", number(m_per_day * 100.0, 4)),
            Growth::Relative { per_day } => write!(f, "{} %/day", number(per_day * 100.0, 4)),
        }
    }
}

impl Growth {
    /// `Err(why)` for a negative, non-finite or absurd rate.
    ///
    /// # Errors
    /// The reason, with the accepted range.
    pub fn validate(&self) -> Result<(), String> {
        match *self {
            Growth::Additive { m_per_day } => {
                if !(m_per_day.is_finite() && m_per_day >= 0.0) {
                    return Err("must be zero or positive (a cut is --cut-to)".into());
                }
                if m_per_day > MAX_ADDITIVE_M_PER_DAY {
                    return Err(format!(
                        "{} cm/day is faster than vegetation grows; at most {} cm/day (did you mean mm?)",
                        number(m_per_day * 100.0, 4),
                        MAX_ADDITIVE_M_PER_DAY * 100.0
                    ));
                }
            }
            Growth::Relative { per_day } => {
                if !(per_day.is_finite() && per_day >= 0.0) {
                    return Err("must be zero or positive (a cut is --cut-to)".into());
                }
                if per_day > MAX_RELATIVE_PER_DAY {
                    return Err(format!(
                        "{} %/day is faster than vegetation grows; at most {} %/day",
                        number(per_day * 100.0, 4),
                        MAX_RELATIVE_PER_DAY * 100.0
                    ));
                }
            }
        }
        Ok(())
    }

    /// `T`: the height today's vegetation must exceed to exceed `height_m` on `day`,
    /// before the vegetated mask ([`Growth::threshold`] applies it).
    pub fn shifted(&self, height_m: f64, day: f64) -> f64 {
        match *self {
            Growth::Additive { m_per_day } => height_m - m_per_day * day,
            Growth::Relative { per_day } => height_m / (1.0 + per_day).powf(day),
        }
    }

    /// The first day on which every vegetated pixel (above `vegetated_above_m` today)
    /// has grown past `height_m`: from then the threshold stays at the floor
    /// `vegetated_above_m` and detectability can fall no further. `None` when growth
    /// never gets there (no growth).
    pub fn floor_day(&self, height_m: f64, vegetated_above_m: f64) -> Option<f64> {
        if height_m <= vegetated_above_m {
            return Some(0.0);
        }
        let day = match *self {
            Growth::Additive { m_per_day } => (height_m - vegetated_above_m) / m_per_day,
            Growth::Relative { per_day } => {
                (height_m / vegetated_above_m).ln() / (1.0 + per_day).ln()
            }
        };
        (day.is_finite() && day >= 0.0).then_some(day)
    }

    /// The threshold on today's `veg` that counts the pixels above `height_m` on `day`
    /// when pixels with `veg ≤ vegetated_above_m` do not grow: `min(Ho, max(v0, T))`.
    pub fn threshold(&self, height_m: f64, day: f64, vegetated_above_m: f64) -> f64 {
        height_m.min(vegetated_above_m.max(self.shifted(height_m, day)))
    }

    /// Vegetation height on `day` of a pixel `veg` today (the direct model the
    /// thresholds stand for; used to check them).
    pub fn grown(&self, veg: f64, day: f64, vegetated_above_m: f64) -> f64 {
        if veg <= vegetated_above_m {
            return veg;
        }
        match *self {
            Growth::Additive { m_per_day } => veg + m_per_day * day,
            Growth::Relative { per_day } => veg * (1.0 + per_day).powf(day),
        }
    }
}

/// One forecast scenario: growth from today, optionally after a cut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Scenario {
    /// How vegetation grows.
    pub growth: Growth,
    /// Pixels with `veg` at or below this height (metres) are bare and do not grow.
    pub vegetated_above_m: f64,
    /// Vegetation cut to this height (metres) today, before growing; `None`: no cut.
    pub cut_to_m: Option<f64>,
}

impl Scenario {
    /// The threshold on today's `veg` counting the pixels above `height_m` on `day`:
    /// `+∞` when no pixel can be (a cut below what the object's height needs).
    pub fn threshold(&self, height_m: f64, day: f64) -> f64 {
        let v0 = self.vegetated_above_m;
        let t = self.growth.shifted(height_m, day);
        match self.cut_to_m {
            None => self.growth.threshold(height_m, day, v0),
            // Vegetated pixels: min(veg, c) > T ⇔ veg > T and c > T; bare pixels are cut
            // but do not grow: min(veg, c) > Ho ⇔ veg > Ho and c > Ho.
            Some(c) if c > height_m => self.growth.threshold(height_m, day, v0),
            Some(c) if c > t => v0.max(t),
            Some(_) => f64::INFINITY,
        }
    }

    /// Height on `day` of a pixel `veg` today under this scenario (the direct model).
    pub fn grown(&self, veg: f64, day: f64) -> f64 {
        let v0 = self.vegetated_above_m;
        let cut = self.cut_to_m.map_or(veg, |c| veg.min(c));
        if veg <= v0 {
            return cut;
        }
        match self.growth {
            Growth::Additive { m_per_day } => cut + m_per_day * day,
            Growth::Relative { per_day } => cut * (1.0 + per_day).powf(day),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_floor_is_reached_when_the_lowest_vegetation_outgrows_the_object() {
        let add = Growth::Additive { m_per_day: 0.002 };
        let day = add.floor_day(0.02, 0.01).unwrap();
        assert!((day - 5.0).abs() < 1e-9, "{day}");
        // From that day the threshold is the floor and stays there.
        assert_eq!(add.threshold(0.02, day + 1.0, 0.01), 0.01);
        let rel = Growth::Relative { per_day: 0.1 };
        let day = rel.floor_day(0.02, 0.01).unwrap();
        assert!((rel.shifted(0.02, day) - 0.01).abs() < 1e-12, "{day}");
        assert_eq!(add.floor_day(0.005, 0.01), Some(0.0));
        assert_eq!(
            Growth::Additive { m_per_day: 0.0 }.floor_day(0.02, 0.01),
            None
        );
    }

    #[test]
    fn rates_parse_with_units_and_periods() {
        let a: Growth = "1cm/day".parse().unwrap();
        assert_eq!(a, Growth::Additive { m_per_day: 0.01 });
        let w: Growth = "7mm/week".parse().unwrap();
        match w {
            Growth::Additive { m_per_day } => assert!((m_per_day - 0.001).abs() < 1e-15),
            _ => panic!("{w:?}"),
        }
        let r: Growth = "3%/day".parse().unwrap();
        match r {
            Growth::Relative { per_day } => assert!((per_day - 0.03).abs() < 1e-15),
            _ => panic!("{r:?}"),
        }
        // A weekly relative rate compounds to the same growth over a week.
        let rw: Growth = "21%/week".parse().unwrap();
        let s7 = 1.0 / rw.shifted(1.0, 7.0);
        assert!((s7 - 1.21).abs() < 1e-12, "{s7}");
        assert_eq!(a.to_string(), "1 cm/day");
        assert_eq!(r.to_string(), "3 %/day");
    }

    #[test]
    fn bad_rates_are_refused_with_the_reason() {
        for (text, says) in [
            ("-1cm/day", "zero or positive"),
            ("-3%/day", "zero or positive"),
            ("50cm/day", "did you mean mm"),
            ("80%/day", "at most 50"),
            ("1cm", "per day"),
            ("1cm/month", "day or week"),
            ("abc/day", "e.g. 1cm/day"),
            ("x%/day", "not a number"),
            ("nan%/day", "zero or positive"),
        ] {
            let e = text.parse::<Growth>().unwrap_err();
            assert!(e.to_string().contains(says), "{text}: {e}");
            assert!(e.to_string().contains(text), "{text}: {e}");
        }
    }

    /// Every threshold counts exactly the pixels the direct model grows above Ho.
    #[test]
    fn thresholds_count_what_direct_growth_gives() {
        let mut rng = ChaCha8Rng::seed_from_u64(16);
        let veg: Vec<f64> = (0..4000)
            .map(|_| rng.random::<f64>() * 0.3 - 0.05)
            .collect();
        let growths = [
            Growth::Additive { m_per_day: 0.0 },
            Growth::Additive { m_per_day: 0.004 },
            Growth::Additive { m_per_day: 0.02 },
            Growth::Relative { per_day: 0.0 },
            Growth::Relative { per_day: 0.03 },
            Growth::Relative { per_day: 0.2 },
        ];
        let mut checked = 0;
        for growth in growths {
            for v0 in [0.0, 0.01, 0.03] {
                for cut in [
                    None,
                    Some(0.0),
                    Some(0.005),
                    Some(0.03),
                    Some(0.07),
                    Some(0.5),
                ] {
                    let sc = Scenario {
                        growth,
                        vegetated_above_m: v0,
                        cut_to_m: cut,
                    };
                    for ho in [0.005, 0.02, 0.06] {
                        for day in [0.0, 1.0, 5.0, 14.0, 60.0] {
                            let t = sc.threshold(ho, day);
                            let by_threshold = veg.iter().filter(|&&v| v > t).count();
                            let direct = veg.iter().filter(|&&v| sc.grown(v, day) > ho).count();
                            assert_eq!(
                                by_threshold, direct,
                                "{growth:?} v0 {v0} cut {cut:?} Ho {ho} day {day}: T {t}"
                            );
                            checked += 1;
                        }
                    }
                }
            }
        }
        assert_eq!(checked, 6 * 3 * 6 * 3 * 5);
    }

    #[test]
    fn thresholds_fall_with_time_and_never_exceed_the_height() {
        let sc = Scenario {
            growth: Growth::Relative { per_day: 0.05 },
            vegetated_above_m: 0.01,
            cut_to_m: None,
        };
        let ts: Vec<f64> = (0..40).map(|d| sc.threshold(0.04, d as f64)).collect();
        assert_eq!(ts[0], 0.04);
        assert!(ts.windows(2).all(|w| w[1] <= w[0]));
        // Floored at the vegetated height: bare ground never covers an object.
        assert_eq!(*ts.last().unwrap(), 0.01);
    }
}
