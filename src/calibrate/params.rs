//! Parameter ranges of the synthetic grass (paper §2.2): density, blade length, blade
//! width, each given as `min:max` or one fixed value, sampled per image or laid on a grid.

use std::fmt;
use std::str::FromStr;

use rand::Rng;

/// Why a range or a parameter value is unusable.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// The text is not `min:max` or a single number.
    #[error("'{text}' is not a range: write min:max (e.g. 5:60) or one number to hold it fixed")]
    NotARange {
        /// The text given.
        text: String,
    },
    /// min is above max.
    #[error("range '{text}' has min > max: write it as {max}:{min}")]
    Reversed {
        /// The text given.
        text: String,
        /// The lower value as written (the first one).
        min: f64,
        /// The upper value as written (the second one).
        max: f64,
    },
    /// A value lies outside what the parameter allows.
    #[error("{name} {range}: {problem}")]
    OutOfBounds {
        /// The parameter, as the CLI names it.
        name: &'static str,
        /// The range given.
        range: ParamRange,
        /// What is allowed.
        problem: &'static str,
    },
}

/// A closed range `min..=max`; `min == max` holds the parameter fixed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamRange {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl ParamRange {
    /// A range holding one value.
    pub fn fixed(v: f64) -> Self {
        ParamRange { min: v, max: v }
    }

    /// `steps` evenly spaced values from min to max inclusive (one value when fixed).
    pub fn levels(&self, steps: usize) -> Vec<f64> {
        if self.min == self.max || steps <= 1 {
            return vec![self.min];
        }
        let n = steps - 1;
        (0..=n)
            .map(|i| self.min + (self.max - self.min) * i as f64 / n as f64)
            .collect()
    }
}

impl fmt::Display for ParamRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.min == self.max {
            write!(f, "{}", self.min)
        } else {
            write!(f, "{}:{}", self.min, self.max)
        }
    }
}

impl FromStr for ParamRange {
    type Err = ParamError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || ParamError::NotARange {
            text: s.to_string(),
        };
        let num = |t: &str| -> Result<f64, ParamError> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(bad)
        };
        let (min, max) = match s.split_once(':') {
            Some((a, b)) => (num(a)?, num(b)?),
            None => {
                let v = num(s)?;
                (v, v)
            }
        };
        if min > max {
            return Err(ParamError::Reversed {
                text: s.to_string(),
                min,
                max,
            });
        }
        Ok(ParamRange { min, max })
    }
}

/// The grass of one image: the paper's three variables (§2.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrassParams {
    /// Roots per pixel of the expanded box (0–1].
    pub density: f64,
    /// Pixels per blade (≥ 1).
    pub length_px: u32,
    /// Blade width w: each blade pixel and the w − 1 pixels below it are painted (≥ 1).
    pub width_px: u32,
}

/// The ranges the grass parameters are drawn from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrassSpace {
    /// Roots per pixel of the expanded box.
    pub density: ParamRange,
    /// Blade length in pixels (whole numbers).
    pub length_px: ParamRange,
    /// Blade width in pixels (whole numbers).
    pub width_px: ParamRange,
}

impl GrassSpace {
    /// Checks the ranges: density in (0, 1], length and width whole numbers from 1 to 10 000.
    ///
    /// # Errors
    /// [`ParamError::OutOfBounds`] naming the flag.
    pub fn new(
        density: ParamRange,
        length_px: ParamRange,
        width_px: ParamRange,
    ) -> Result<Self, ParamError> {
        if !(density.min > 0.0 && density.max <= 1.0) {
            return Err(ParamError::OutOfBounds {
                name: "--density",
                range: density,
                problem: "roots per box pixel must lie in (0, 1], e.g. 0.001:0.03",
            });
        }
        for (name, r) in [("--length", length_px), ("--width", width_px)] {
            let whole = r.min.fract() == 0.0 && r.max.fract() == 0.0;
            if !(whole && r.min >= 1.0 && r.max <= 10_000.0) {
                return Err(ParamError::OutOfBounds {
                    name,
                    range: r,
                    problem: "give whole pixels from 1 to 10000, e.g. 5:60",
                });
            }
        }
        Ok(GrassSpace {
            density,
            length_px,
            width_px,
        })
    }

    /// Draws one image's parameters: density uniform in its range, length and width
    /// uniform among the whole numbers of theirs.
    pub fn sample(&self, rng: &mut impl Rng) -> GrassParams {
        let whole = |r: ParamRange, rng: &mut dyn rand::RngCore| -> u32 {
            rng.random_range(r.min as u32..=r.max as u32)
        };
        let density = if self.density.min == self.density.max {
            self.density.min
        } else {
            rng.random_range(self.density.min..=self.density.max)
        };
        GrassParams {
            density,
            length_px: whole(self.length_px, rng),
            width_px: whole(self.width_px, rng),
        }
    }

    /// The grid of `steps` evenly spaced levels per ranged parameter (whole pixels
    /// rounded, repeats dropped); fixed parameters keep their one value. Order: density
    /// slowest, width fastest.
    pub fn grid(&self, steps: usize) -> Vec<GrassParams> {
        let whole = |r: ParamRange| {
            let mut v: Vec<u32> = r.levels(steps).iter().map(|x| x.round() as u32).collect();
            v.dedup();
            v
        };
        let (lengths, widths) = (whole(self.length_px), whole(self.width_px));
        let mut out = Vec::new();
        for &density in &self.density.levels(steps) {
            for &length_px in &lengths {
                for &width_px in &widths {
                    out.push(GrassParams {
                        density,
                        length_px,
                        width_px,
                    });
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn ranges_parse_and_reject() {
        assert_eq!(
            "5:60".parse::<ParamRange>().unwrap(),
            ParamRange {
                min: 5.0,
                max: 60.0
            }
        );
        assert_eq!("3".parse::<ParamRange>().unwrap(), ParamRange::fixed(3.0));
        assert!(matches!(
            "60:5".parse::<ParamRange>(),
            Err(ParamError::Reversed { .. })
        ));
        let e = "60:5".parse::<ParamRange>().unwrap_err().to_string();
        assert!(e.contains("5:60"), "{e}");
        for bad in ["", "a:b", "1:", ":2", "nan", "1:inf"] {
            assert!(bad.parse::<ParamRange>().is_err(), "{bad}");
        }
    }

    #[test]
    fn space_bounds_and_sampling() {
        let r = |s: &str| s.parse::<ParamRange>().unwrap();
        assert!(GrassSpace::new(r("0:0.1"), r("5"), r("1")).is_err());
        assert!(GrassSpace::new(r("0.01"), r("5.5"), r("1")).is_err());
        assert!(GrassSpace::new(r("0.01"), r("5"), r("0:3")).is_err());
        let s = GrassSpace::new(r("0.001:0.03"), r("5:60"), r("2")).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for _ in 0..200 {
            let p = s.sample(&mut rng);
            assert!((0.001..=0.03).contains(&p.density));
            assert!((5..=60).contains(&p.length_px));
            assert_eq!(p.width_px, 2);
        }
    }

    #[test]
    fn grid_is_the_product_of_levels() {
        let r = |s: &str| s.parse::<ParamRange>().unwrap();
        let s = GrassSpace::new(r("0.01:0.03"), r("5:7"), r("1")).unwrap();
        let g = s.grid(3);
        assert_eq!(g.len(), 3 * 3);
        assert_eq!(g[0].density, 0.01);
        assert_eq!(g[8].density, 0.03);
        assert_eq!(
            g.iter().map(|p| p.length_px).take(3).collect::<Vec<_>>(),
            [5, 6, 7]
        );
        // Whole-pixel levels that round alike collapse to one.
        assert_eq!(
            GrassSpace::new(r("0.01"), r("5:6"), r("1"))
                .unwrap()
                .grid(5)
                .len(),
            2
        );
    }
}
