//! What a forecast is asked for: the typed request [`ForecastRequest`] that
//! [`super::run::run`] carries out (its checks live there).

use std::path::PathBuf;

use crate::forecast::growth::Growth;
use crate::terrain::job::Method;
use crate::units::Length;

/// What a forecast is asked for, as the command line gives it.
#[derive(Debug, Clone)]
pub struct ForecastRequest {
    /// Today's DSM.
    pub dsm: PathBuf,
    /// Its band.
    pub band: usize,
    /// The output folder.
    pub output: PathBuf,
    /// The growth of vegetated pixels (or `earlier` to measure it).
    pub growth: Option<Growth>,
    /// Days from today, increasing.
    pub days: Vec<u32>,
    /// A zones file, or `None` for a grid.
    pub zones: Option<PathBuf>,
    /// The grid's side (default 10 m).
    pub grid: Option<Length>,
    /// CRS of a zones file that declares none.
    pub zones_crs: Option<String>,
    /// A recall model.
    pub model: Option<PathBuf>,
    /// Object heights (the paper's curve).
    pub object_heights: Vec<Length>,
    /// Bare ground is at or below this height.
    pub vegetated_above: Length,
    /// The detectability a zone should be flown before falling below (0–1).
    pub threshold: f64,
    /// What-if: vegetation cut to this height today.
    pub cut_to: Option<Length>,
    /// An earlier DSM of the site, to measure growth.
    pub earlier: Option<PathBuf>,
    /// Its date, `YYYY-MM-DD`.
    pub earlier_date: Option<String>,
    /// Today's DSM's date, `YYYY-MM-DD`.
    pub date: Option<String>,
    /// The day whose map the page opens on.
    pub map_day: Option<u32>,
    /// The site's name for the page.
    pub site: Option<String>,
    /// The method's settings.
    pub method: Method,
    /// The key the bundle will be signed with (an input outputs must not replace).
    pub sign_key: Option<PathBuf>,
    /// Replace outputs that exist.
    pub force: bool,
}
