//! The report's map settings against those its field calibration was fitted with: a
//! calibration fitted on 0.5 m cells corrects 0.5 m cells' predictions, not 1 m ones'.

use std::path::Path;

use crate::field::settings::MapSettings;
use crate::geometry::grid::Grid;
use crate::io::raster::open_raster;
use crate::model::RecallModel;
use gdal::Metadata;

use crate::{Error, Result};

/// The settings of the detectability raster at `raster` (cells of `grid`, σ and valid
/// share from its `SIGMA_M` and `MIN_VALID_FRAC` metadata) for `model`'s classes.
///
/// # Errors
/// The raster cannot be opened.
pub(super) fn map_settings(raster: &Path, grid: &Grid, model: &RecallModel) -> Result<MapSettings> {
    let ds = open_raster(raster)?;
    let number = |key: &str| {
        ds.metadata_item(key, "")
            .and_then(|v| v.trim().parse::<f64>().ok())
    };
    Ok(MapSettings::new(
        grid.pixel_size_m(),
        number("SIGMA_M"),
        number("MIN_VALID_FRAC"),
        model,
    ))
}

/// Refuses a report whose map settings differ from its field calibration's, naming
/// each difference and the fix; with `allow` (`--allow-calibration-mismatch`) returns
/// one warning per difference instead. A calibration that records no settings (a
/// field table's, or an older one) is not compared.
///
/// # Errors
/// The settings differ and `allow` is false.
pub(super) fn check_calibration(
    model: &RecallModel,
    model_path: Option<&Path>,
    here: &MapSettings,
    allow: bool,
) -> Result<Vec<String>> {
    let Some(cal) = model
        .field_calibration
        .as_ref()
        .and_then(|c| c.settings.as_ref())
    else {
        return Ok(vec![]);
    };
    let shifts = cal.shifts(here);
    if shifts.is_empty() {
        return Ok(vec![]);
    }
    if !allow {
        return Err(Error::Refused(format!(
            "{}: its field calibration was fitted on maps made with other settings than this report's: {}. Make the report with the calibration's settings (--cell {} m{}), recalibrate on QA reports made with this report's settings, or give --allow-calibration-mismatch to run with a warning",
            model_path.map_or("the model".into(), |p| p.display().to_string()),
            shifts.join("; "),
            cal.cell_m,
            cal.sigma_m.map_or(String::new(), |s| format!(" --sigma {s} m")),
        )));
    }
    Ok(shifts
        .into_iter()
        .map(|s| format!("the field calibration was fitted with other map settings than this report's, so its figures may not hold here: {s}"))
        .collect())
}
