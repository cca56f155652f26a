//! Lengths with unit suffixes, as users type them: `0.02`, `2cm`, `20mm`, `0.5m`.
//!
//! Every length in clearsight is carried in metres; this module is the one place
//! where text becomes metres, so the CLI and the model file agree on the syntax.

use std::fmt;

/// Why a length could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LengthError {
    /// The text is empty.
    #[error(
        "empty length: give a number of metres, or a number with a unit (e.g. 0.02, 2cm, 20mm)"
    )]
    Empty,
    /// The unit is not one of m, cm, mm.
    #[error("unknown unit '{unit}' in '{text}': use m, cm or mm (e.g. 2cm)")]
    UnknownUnit {
        /// The full text given.
        text: String,
        /// The unit part that was not understood.
        unit: String,
    },
    /// The number part could not be parsed.
    #[error("'{text}' is not a length: give a number of metres, or a number with a unit (e.g. 0.02, 2cm, 20mm)")]
    NotANumber {
        /// The full text given.
        text: String,
    },
    /// The number is NaN or infinite.
    #[error("'{text}' is not a finite length")]
    NotFinite {
        /// The full text given.
        text: String,
    },
}

/// A length in metres, parsed from text with an optional unit suffix.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Length(pub f64);

impl Length {
    /// The length in metres.
    pub fn metres(self) -> f64 {
        self.0
    }
}

impl fmt::Display for Length {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} m", self.0)
    }
}

impl std::str::FromStr for Length {
    type Err = LengthError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_length_m(s).map(Length)
    }
}

/// Parses a length into metres. A bare number is metres; `m`, `cm`, `mm` suffixes
/// (case-insensitive, optional space) scale it.
///
/// # Errors
/// [`LengthError`] when the text is empty, not a number, not finite, or has another unit.
///
/// ```
/// use clearsight::units::parse_length_m;
/// assert_eq!(parse_length_m("2cm").unwrap(), 0.02);
/// assert_eq!(parse_length_m("20 mm").unwrap(), 0.02);
/// assert_eq!(parse_length_m("0.125").unwrap(), 0.125);
/// ```
pub fn parse_length_m(text: &str) -> Result<f64, LengthError> {
    let t = text.trim();
    if t.is_empty() {
        return Err(LengthError::Empty);
    }
    let lower = t.to_ascii_lowercase();
    let (num, scale) = if let Some(n) = lower.strip_suffix("mm") {
        (n, 0.001)
    } else if let Some(n) = lower.strip_suffix("cm") {
        (n, 0.01)
    } else if let Some(n) = lower.strip_suffix('m') {
        (n, 1.0)
    } else {
        (lower.as_str(), 1.0)
    };
    let value: f64 = match num.trim().parse() {
        Ok(v) => v,
        Err(_) => {
            let unit: String = lower
                .chars()
                .rev()
                .take_while(|c| c.is_ascii_alphabetic())
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect();
            let number_part = &lower[..lower.len() - unit.len()];
            return Err(
                if !unit.is_empty() && number_part.trim().parse::<f64>().is_ok() {
                    LengthError::UnknownUnit {
                        text: text.to_string(),
                        unit,
                    }
                } else {
                    LengthError::NotANumber {
                        text: text.to_string(),
                    }
                },
            );
        }
    };
    if !value.is_finite() {
        return Err(LengthError::NotFinite {
            text: text.to_string(),
        });
    }
    Ok(value * scale)
}

/// Formats a height in metres as centimetres for band names: `0.02` → `2cm`, `0.025` → `2.5cm`.
pub fn cm_label(height_m: f64) -> String {
    let cm = (height_m * 100.0 * 1000.0).round() / 1000.0;
    format!("{cm}cm")
}

/// The unit a DSM's heights are stored in, as `--z-unit` gives it: it overrides the
/// band's unit tag and the CRS's vertical unit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ZUnit {
    /// Metres.
    M,
    /// Centimetres.
    Cm,
    /// Millimetres.
    Mm,
    /// International feet (0.3048 m).
    Ft,
    /// US survey feet (1200/3937 m).
    UsFt,
}

impl ZUnit {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            ZUnit::M => 1.0,
            ZUnit::Cm => 0.01,
            ZUnit::Mm => 0.001,
            ZUnit::Ft => 0.3048,
            ZUnit::UsFt => 1200.0 / 3937.0,
        }
    }

    /// The unit's name in words (`metre`, `centimetre`, …).
    pub fn long_name(self) -> &'static str {
        match self {
            ZUnit::M => "metre",
            ZUnit::Cm => "centimetre",
            ZUnit::Mm => "millimetre",
            ZUnit::Ft => "foot",
            ZUnit::UsFt => "US survey foot",
        }
    }

    /// The name as `--z-unit` spells it.
    pub fn name(self) -> &'static str {
        match self {
            ZUnit::M => "m",
            ZUnit::Cm => "cm",
            ZUnit::Mm => "mm",
            ZUnit::Ft => "ft",
            ZUnit::UsFt => "us-ft",
        }
    }
}

impl std::str::FromStr for ZUnit {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "m" => Ok(ZUnit::M),
            "cm" => Ok(ZUnit::Cm),
            "mm" => Ok(ZUnit::Mm),
            "ft" => Ok(ZUnit::Ft),
            "us-ft" => Ok(ZUnit::UsFt),
            _ => Err(format!(
                "'{}': give the unit the DSM's heights are in: m, cm, mm, ft or us-ft",
                crate::text::short(s, 20)
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_scale_to_metres() {
        assert_eq!(parse_length_m("0.02").unwrap(), 0.02);
        assert_eq!(parse_length_m("2cm").unwrap(), 0.02);
        assert_eq!(parse_length_m("2 CM").unwrap(), 0.02);
        assert_eq!(parse_length_m("20mm").unwrap(), 0.02);
        assert_eq!(parse_length_m("0.5m").unwrap(), 0.5);
        assert_eq!(parse_length_m("1e-2").unwrap(), 0.01);
        assert_eq!(parse_length_m("-3cm").unwrap(), -0.03);
    }

    #[test]
    fn bad_lengths_are_errors() {
        assert_eq!(parse_length_m(""), Err(LengthError::Empty));
        assert!(matches!(
            parse_length_m("2in"),
            Err(LengthError::UnknownUnit { .. })
        ));
        assert!(matches!(
            parse_length_m("abc"),
            Err(LengthError::NotANumber { .. })
        ));
        assert!(matches!(
            parse_length_m("cm"),
            Err(LengthError::NotANumber { .. })
        ));
        assert!(matches!(
            parse_length_m("inf"),
            Err(LengthError::NotFinite { .. })
        ));
        assert!(matches!(
            parse_length_m("NaN cm"),
            Err(LengthError::NotFinite { .. })
        ));
    }

    #[test]
    fn z_units_read_as_they_are_spelled() {
        for (text, m) in [("m", 1.0), ("CM", 0.01), ("mm", 0.001), ("ft", 0.3048)] {
            assert_eq!(text.parse::<ZUnit>().unwrap().metres(), m);
        }
        let us: ZUnit = "us-ft".parse().unwrap();
        assert_eq!(us.name(), "us-ft");
        assert!((us.metres() - 0.3048006096).abs() < 1e-9);
        assert!("inch"
            .parse::<ZUnit>()
            .unwrap_err()
            .contains("m, cm, mm, ft or us-ft"));
    }

    #[test]
    fn labels_in_centimetres() {
        assert_eq!(cm_label(0.02), "2cm");
        assert_eq!(cm_label(0.04), "4cm");
        assert_eq!(cm_label(0.025), "2.5cm");
        assert_eq!(cm_label(0.054), "5.4cm");
    }
}
