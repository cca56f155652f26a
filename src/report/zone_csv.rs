//! `zones.csv`: the page's zone table for a spreadsheet. One row per zone in the
//! clearance order, then the ground outside every zone and the site (their sum), with
//! the headline figures under the names the GeoJSON and the GeoPackage give them, each
//! rounded to what it means (a tenth of a square metre, a tenth of a percent, a
//! hundredth of an item).

use crate::survey::site::{SiteAnalysis, ZoneResult};

/// The columns, in order.
pub const COLUMNS: [&str; 14] = [
    "id",
    "name",
    "rank",
    "remaining_status",
    "remaining_expected",
    "remaining_lo_95",
    "remaining_hi_95",
    "remaining_p_any",
    "remaining_expected_per_ha",
    "area_m2",
    "imaged_fraction",
    "n_found",
    "mean_detectability",
    "calibrated_detectability",
];

/// `x` with `decimals` decimals, trailing zeros dropped; empty for none.
fn rounded(x: Option<f64>, decimals: usize) -> String {
    match x.filter(|v| v.is_finite()) {
        Some(v) => match crate::text::number(v, decimals) {
            s if s == "-0" => "0".into(),
            s => s,
        },
        None => String::new(),
    }
}

/// One zone's cells, in [`COLUMNS`]' order; `rank` empty for the outside and site rows.
fn row(z: &ZoneResult, rank: Option<usize>) -> Vec<String> {
    let e = &z.estimate;
    let r = e.remaining.as_ref();
    let status = r.map_or(String::new(), |r| {
        serde_json::to_value(r.status)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default()
    });
    vec![
        z.id.clone(),
        z.name.clone(),
        rank.map_or(String::new(), |k| k.to_string()),
        status,
        rounded(r.and_then(|r| r.expected), 2),
        r.and_then(|r| r.interval_95)
            .map_or(String::new(), |i| i[0].to_string()),
        r.and_then(|r| r.interval_95)
            .map_or(String::new(), |i| i[1].to_string()),
        rounded(r.and_then(|r| r.p_any), 3),
        rounded(r.and_then(|r| r.expected_per_ha), 1),
        rounded(Some(e.area_m2), 1),
        rounded(e.imaged_fraction, 3),
        e.n_found.to_string(),
        rounded(e.mean_detectability, 3),
        rounded(e.calibrated.as_ref().map(|c| c.mean_detectability), 3),
    ]
}

/// The zone table as CSV text (RFC 4180, a header row first).
///
/// # Errors
/// None in practice: the CSV writer writes into memory.
pub fn zones_csv(a: &SiteAnalysis) -> Result<String, csv::Error> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS)?;
    for z in &a.zones {
        w.write_record(row(z, Some(z.rank)))?;
    }
    if let Some(o) = &a.outside {
        w.write_record(row(o, None))?;
    }
    w.write_record(row(&a.site, None))?;
    let bytes = w
        .into_inner()
        .map_err(|e| csv::Error::from(e.into_error()))?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figures_are_rounded_to_what_they_mean() {
        assert_eq!(rounded(Some(90.749_999_997_8), 1), "90.7");
        assert_eq!(rounded(Some(0.054_000_000_000_000_006), 3), "0.054");
        assert_eq!(rounded(Some(2.0), 2), "2");
        assert_eq!(rounded(Some(-0.000_01), 2), "0");
        assert_eq!(rounded(Some(12.0), 0), "12");
        assert_eq!(rounded(None, 2), "");
        assert_eq!(rounded(Some(f64::NAN), 2), "");
    }
}
