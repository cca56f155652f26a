//! What the report's manifest records of its parameters, and the site's name.

use std::path::Path;

use serde::Serialize;

use crate::survey::site::SiteParams;

use super::request::{OutputCrs, ReportRequest, TerrainRecord, ZoneSource};

/// The `parameters` of the report's manifest.json.
#[derive(Debug, Serialize)]
pub(super) struct ManifestParameters<'a> {
    /// The analysis's parameters.
    site: &'a SiteParams,
    /// `--band`.
    band: Option<usize>,
    /// `--grid`, metres (none when not given).
    grid_m: Option<f64>,
    /// `--site`.
    site_name: Option<&'a str>,
    /// `--vector-crs`.
    vector_crs: Option<&'a str>,
    /// `--native-crs`.
    native_crs: bool,
    /// `--window`.
    window: usize,
    /// `--match-distance`, metres.
    match_distance_m: f64,
    /// The settings of the map made from the DSM, when one was.
    dsm_terrain: Option<TerrainRecord>,
}

impl<'a> ManifestParameters<'a> {
    /// The parameters of `req`, analysed with `params`.
    pub(super) fn of(req: &'a ReportRequest, params: &'a SiteParams) -> Self {
        ManifestParameters {
            site: params,
            band: req.band,
            grid_m: match &req.zones {
                ZoneSource::Grid(side) => side.map(|s| s.metres()),
                _ => None,
            },
            site_name: req.site.as_deref(),
            vector_crs: req.input_crs.vector.as_deref(),
            native_crs: req.output_crs == OutputCrs::Native,
            window: req.window,
            match_distance_m: req.match_distance.metres(),
            dsm_terrain: req.dsm().map(|d| TerrainRecord::from(&d.method)),
        }
    }
}

/// The site's name: given, else the folder of the detections, else of the raster
/// (tiles sit in sub-folders), else "survey site".
pub(super) fn site_name(req: &ReportRequest) -> String {
    if let Some(s) = &req.site {
        return s.clone();
    }
    let named = req
        .detections_file()
        .or(req.dsm().map(|d| d.dsm.as_path()))
        .or(req.detectability());
    named.map_or_else(|| "survey site".into(), folder_name)
}

/// The name of the folder `file` is in, else "survey site".
fn folder_name(file: &Path) -> String {
    file.parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "survey site".into())
}
