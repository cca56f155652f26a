//! The distribution of item densities across a site's zones: the zero-inflated Gamma,
//! its hyperprior, and a range of densities from the non-technical survey as a Gamma.

use super::*;

/// The distribution of densities across a site's zones: a share `empty` (π) of zones
/// holds no item at all (λ = 0); in the others `λ ~ Gamma(shape, rate_m2)`, λ in items per
/// m² (so `rate_m2` is in m²; their mean density is `shape / rate_m2`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct DensityGamma {
    /// π, the share of zones with no item at all (0 for a plain Gamma).
    pub empty: f64,
    /// α, the shape: small when the contaminated zones differ widely in density.
    pub shape: f64,
    /// β, the rate, m².
    pub rate_m2: f64,
}

impl DensityGamma {
    /// A Gamma of the given shape and rate (m²), no zone empty for sure.
    ///
    /// # Errors
    /// [`RemainingError::BadDensity`] unless both are positive and finite.
    pub fn new(shape: f64, rate_m2: f64) -> Result<DensityGamma, RemainingError> {
        if shape.is_finite() && shape > 0.0 && rate_m2.is_finite() && rate_m2 > 0.0 {
            Ok(DensityGamma {
                empty: 0.0,
                shape,
                rate_m2,
            })
        } else {
            Err(RemainingError::BadDensity { shape, rate_m2 })
        }
    }

    /// The same with a share `empty` of zones holding no item at all.
    ///
    /// # Errors
    /// [`RemainingError::BadDensity`] unless `empty` is in [0, 1).
    pub fn with_empty(self, empty: f64) -> Result<DensityGamma, RemainingError> {
        if (0.0..1.0).contains(&empty) {
            Ok(DensityGamma { empty, ..self })
        } else {
            Err(RemainingError::BadDensity {
                shape: self.shape,
                rate_m2: self.rate_m2,
            })
        }
    }

    /// The Gamma with shape α and mean density `mean_per_m2`, no zone empty for sure.
    pub(super) fn from_mean(shape: f64, mean_per_m2: f64) -> DensityGamma {
        DensityGamma {
            empty: 0.0,
            shape,
            rate_m2: shape / mean_per_m2,
        }
    }

    /// Mean density of the zones that hold items, per m² (the Gamma's mean).
    pub fn mean_per_m2(&self) -> f64 {
        self.shape / self.rate_m2
    }

    /// Mean density of the zones that hold items, per ha.
    pub fn mean_per_ha(&self) -> f64 {
        self.mean_per_m2() * M2_PER_HA
    }

    /// The density (items per ha) below which a share `p` of the zones that hold items
    /// lie.
    pub fn quantile_per_ha(&self, p: f64) -> f64 {
        gamma_quantile(self.shape, p) / self.rate_m2 * M2_PER_HA
    }

    /// The Gamma whose central 90 % runs from `low` to `high` items per ha (the
    /// non-technical survey's "between 50 and 2000 mines per hectare"): the shape makes
    /// the ratio of its 95 % and 5 % points `high / low`, the rate puts them in place.
    ///
    /// ```
    /// use clearsight::survey::remaining::DensityGamma;
    /// let g = DensityGamma::from_range_per_ha(50.0, 2000.0).unwrap();
    /// assert!((g.quantile_per_ha(0.05) - 50.0).abs() < 1e-6);
    /// assert!((g.quantile_per_ha(0.95) - 2000.0).abs() < 1e-4);
    /// ```
    ///
    /// # Errors
    /// [`RemainingError::BadRange`] unless `0 < low < high`, finite;
    /// [`RemainingError::RangeOutOfReach`] for a range no shape in [0.02, 10⁵] fits.
    pub fn from_range_per_ha(low: f64, high: f64) -> Result<DensityGamma, RemainingError> {
        if !(low.is_finite() && high.is_finite() && low > 0.0 && high > low) {
            return Err(RemainingError::BadRange { low, high });
        }
        let ratio = |a: f64| gamma_quantile(a, 0.95) / gamma_quantile(a, 0.05);
        let target = high / low;
        let (mut lo, mut hi) = (0.02f64.ln(), 1e5f64.ln());
        if ratio(lo.exp()) < target {
            return Err(RemainingError::RangeOutOfReach {
                low,
                high,
                what: "too wide",
            });
        }
        if ratio(hi.exp()) > target {
            return Err(RemainingError::RangeOutOfReach {
                low,
                high,
                what: "too narrow",
            });
        }
        // The ratio falls as the shape grows.
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if ratio(mid.exp()) > target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let shape = (0.5 * (lo + hi)).exp();
        let rate_m2 = gamma_quantile(shape, 0.05) / (low / M2_PER_HA);
        DensityGamma::new(shape, rate_m2)
    }

    /// `--density-prior LOW-HIGH`: items per hectare holding the central 90 % of the
    /// contaminated zones' densities, as [`DensityGamma::from_range_per_ha`] takes them.
    ///
    /// # Errors
    /// A sentence naming `--density-prior`, the text and the fix, for text that is not
    /// `LOW-HIGH` or a range no Gamma fits.
    pub fn parse_range_per_ha(text: &str) -> Result<DensityGamma, String> {
        let bad = || {
            format!("--density-prior {text}: give a range of items per hectare as LOW-HIGH, e.g. 5-200 (0 < LOW < HIGH)")
        };
        let (lo, hi) = text.split_once('-').ok_or_else(bad)?;
        let lo: f64 = lo.trim().parse().map_err(|_| bad())?;
        let hi: f64 = hi.trim().parse().map_err(|_| bad())?;
        DensityGamma::from_range_per_ha(lo, hi).map_err(|e| format!("--density-prior {text}: {e}"))
    }

    /// `--density-prior LOW-HIGH` with `--density-empty SHARE` (none: 0), as a
    /// programme's pooled density is given back to its sites.
    ///
    /// # Errors
    /// As [`DensityGamma::parse_range_per_ha`], and a sentence naming `--density-empty`
    /// for a share outside [0, 1).
    pub fn parse_prior(range: &str, empty: Option<f64>) -> Result<DensityGamma, String> {
        let g = DensityGamma::parse_range_per_ha(range)?;
        match empty {
            None => Ok(g),
            Some(e) => g.with_empty(e).map_err(|_| {
                format!("--density-empty {e}: give the share of zones with no item at all, from 0 up to but not including 1 (e.g. 0.4)")
            }),
        }
    }

    /// The options that give this distribution to a report: `--density-prior LOW-HIGH`
    /// (its central 90 %, three significant digits) and, when some zones are empty,
    /// `--density-empty SHARE` (to the decimals that keep both the empty share and the
    /// contaminated one within 2 % of theirs).
    pub fn report_options(&self) -> Vec<String> {
        let mut out = vec![
            "--density-prior".to_string(),
            format!(
                "{}-{}",
                significant(self.quantile_per_ha(0.05)),
                significant(self.quantile_per_ha(0.95))
            ),
        ];
        if let Some(empty) = empty_text(self.empty) {
            out.extend(["--density-empty".to_string(), empty]);
        }
        out
    }
}

/// A share of empty zones as `--density-empty` takes it: the fewest decimals (two at
/// least) that keep both `empty` and `1 − empty` within 2 % of themselves, so that a
/// share near 1 never rounds to 1 (which no report takes); `None` for a share that
/// rounds to 0 at six decimals.
fn empty_text(empty: f64) -> Option<String> {
    if !(empty > 0.0 && empty < 1.0) {
        return None;
    }
    for decimals in 2..=12 {
        let scale = 10f64.powi(decimals);
        let v = (empty * scale).round() / scale;
        let close = |a: f64, b: f64| (a - b).abs() <= 0.02 * b;
        if v == 0.0 && decimals >= 6 {
            return None;
        }
        if v < 1.0 && close(v, empty) && close(1.0 - v, 1.0 - empty) {
            return Some(format!("{v}"));
        }
    }
    Some(format!("{empty}"))
}

/// `v` to three significant digits, as text without trailing zeros.
pub(crate) fn significant(v: f64) -> String {
    if !(v.is_finite() && v > 0.0) {
        return format!("{v}");
    }
    let decimals = (2 - v.log10().floor() as i32).max(0) as usize;
    crate::text::number(to_significant(v, 3), decimals)
}

/// The `p` quantile of a Gamma(shape, rate 1): bisection on ln x of the regularised lower
/// incomplete gamma function.
fn gamma_quantile(shape: f64, p: f64) -> f64 {
    let (mut lo, mut hi) = (
        -800.0f64,
        10.0f64.max(2.0 * (shape + 10.0).ln() + shape.ln()),
    );
    while gamma_lr(shape, hi.exp()) < p {
        hi += 5.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gamma_lr(shape, mid.exp()) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo < 1e-13 {
            break;
        }
    }
    (0.5 * (lo + hi)).exp()
}

/// The weak hyperprior of the empirical-Bayes fit: `logit π ~ N(logit_empty_mean,
/// logit_empty_sd²)`, `ln α ~ N(ln_shape_mean, ln_shape_sd²)` and
/// `ln(α/β) ~ N(ln_density_mean, ln_density_sd²)`, the mean density α/β in items per m².
/// It keeps the fit proper when the zones say little (few zones, or no finds: then the
/// density is as low as the area seen allows, and the share of empty zones as high, but
/// neither to the limit).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Hyperprior {
    /// Mean of logit π, π the share of zones with no item at all.
    pub logit_empty_mean: f64,
    /// Standard deviation of logit π.
    pub logit_empty_sd: f64,
    /// Mean of ln α.
    pub ln_shape_mean: f64,
    /// Standard deviation of ln α.
    pub ln_shape_sd: f64,
    /// Mean of ln(mean density per m²).
    pub ln_density_mean: f64,
    /// Standard deviation of ln(mean density per m²).
    pub ln_density_sd: f64,
}

impl Default for Hyperprior {
    /// π centred on 1/2 within odds of e² = 7.4 at one standard deviation; α centred on 1
    /// (an exponential spread of densities) within a factor e² = 7.4 at one
    /// standard deviation; mean density centred on 0.01 per m² (100 per ha) within a
    /// factor e³ = 20 at one standard deviation (5 to 2000 per ha).
    fn default() -> Self {
        Hyperprior {
            logit_empty_mean: 0.0,
            logit_empty_sd: 2.0,
            ln_shape_mean: 0.0,
            ln_shape_sd: 2.0,
            ln_density_mean: 0.01f64.ln(),
            ln_density_sd: 3.0,
        }
    }
}

impl Hyperprior {
    /// The log density of the hyperprior at `[logit π, ln α, ln mean density]`, up to a
    /// constant.
    pub(super) fn log_density(&self, theta: &[f64; 3]) -> f64 {
        let ze = (theta[0] - self.logit_empty_mean) / self.logit_empty_sd;
        let zs = (theta[1] - self.ln_shape_mean) / self.ln_shape_sd;
        let zd = (theta[2] - self.ln_density_mean) / self.ln_density_sd;
        -0.5 * (ze * ze + zs * zs + zd * zd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_density_range_is_read_as_the_gamma_holding_it_and_bad_text_names_the_fix() {
        let g = DensityGamma::parse_range_per_ha(" 5 - 200").unwrap();
        assert!((g.quantile_per_ha(0.05) - 5.0).abs() < 1e-6);
        assert!((g.quantile_per_ha(0.95) - 200.0).abs() < 1e-4);
        for text in ["200", "a-5", "5-b"] {
            let e = DensityGamma::parse_range_per_ha(text).unwrap_err();
            assert!(
                e.starts_with(&format!("--density-prior {text}: give a range")),
                "{e}"
            );
        }
        let e = DensityGamma::parse_range_per_ha("200-5").unwrap_err();
        assert!(
            e.starts_with("--density-prior 200-5: ") && !e.contains("LOW-HIGH"),
            "{e}"
        );
    }

    #[test]
    fn a_distribution_given_back_as_options_reads_as_itself() {
        // A pooled fit: 37 % of zones empty, the others spread as Gamma(0.7, ·).
        let g = DensityGamma::new(0.7, 0.7 / 0.0123)
            .unwrap()
            .with_empty(0.372)
            .unwrap();
        let options = g.report_options();
        assert_eq!(options[0], "--density-prior");
        assert_eq!(options[2..], ["--density-empty", "0.37"]);
        let back = DensityGamma::parse_prior(&options[1], Some(0.37)).unwrap();
        for p in [0.05, 0.5, 0.95] {
            let (a, b) = (g.quantile_per_ha(p), back.quantile_per_ha(p));
            assert!((a - b).abs() < 0.005 * a, "{p}: {a} against {b}");
        }
        assert_eq!(back.empty, 0.37);
        // Three significant digits, whatever the size.
        assert_eq!(significant(0.012345), "0.0123");
        assert_eq!(significant(12.345), "12.3");
        assert_eq!(significant(12345.0), "12300");
        assert_eq!(significant(99.96), "100");
        // A share near 1 keeps enough decimals to stay below it, and near 0 to stay
        // itself; one too small to matter is left out.
        assert_eq!(empty_text(0.997).as_deref(), Some("0.997"));
        assert_eq!(empty_text(0.9996).as_deref(), Some("0.9996"));
        assert_eq!(empty_text(0.0123).as_deref(), Some("0.0123"));
        assert_eq!(empty_text(0.37).as_deref(), Some("0.37"));
        assert_eq!(empty_text(1e-9), None);
        for e in [0.995, 0.9996, 0.5, 0.004] {
            let text = empty_text(e).unwrap();
            let back = DensityGamma::parse_prior("5-200", Some(text.parse().unwrap())).unwrap();
            assert!((back.empty - e).abs() <= 0.02 * e, "{e}: {text}");
            assert!(
                ((1.0 - back.empty) - (1.0 - e)).abs() <= 0.02 * (1.0 - e),
                "{e}: {text}"
            );
        }
        // No zone empty: no --density-empty.
        assert_eq!(
            DensityGamma::new(2.0, 100.0)
                .unwrap()
                .report_options()
                .len(),
            2
        );
        let e = DensityGamma::parse_prior("5-200", Some(1.0)).unwrap_err();
        assert!(e.starts_with("--density-empty 1: "), "{e}");
    }
}
