//! How a vector input is read: the options (target CRS, the CRS assumed for a file that
//! declares none, axes swapped), the choice of a file's CRS, and what reading noted.
//! Shared by the GeoJSON/OGR reader ([`super::features`]) and the CSV one
//! ([`super::items_csv`]).

use std::path::Path;

use gdal::spatial_ref::SpatialRef;

use crate::error::{Error, Result};
use crate::io::vector::{spatial_ref, wgs84, Reprojector};

/// How to read a vector file.
#[derive(Clone, Copy)]
pub struct ReadOptions<'a> {
    /// The CRS to reproject into (the raster's).
    pub target: &'a SpatialRef,
    /// The CRS to take for a file that declares none: a per-input flag
    /// (`--detections-crs`, …) or `--vector-crs`.
    pub assumed_crs: Option<AssumedCrs<'a>>,
    /// The per-input flag that would give this file a CRS (for messages).
    pub flag: &'a str,
    /// Read every position as `(y, x)`: to find out whether a file that misses the
    /// raster would meet it with latitude and longitude the other way round.
    pub swap_axes: bool,
}

impl<'a> ReadOptions<'a> {
    /// Options for one input: `flag` its per-input CRS flag and `given` its value, and
    /// `default` the `--vector-crs` for every input.
    pub fn new(
        target: &'a SpatialRef,
        flag: &'a str,
        given: Option<&'a str>,
        default: Option<&'a str>,
    ) -> Self {
        let assumed_crs = match (given, default) {
            (Some(d), _) => Some(AssumedCrs {
                definition: d,
                flag,
                per_input: true,
            }),
            (None, Some(d)) => Some(AssumedCrs {
                definition: d,
                flag: "--vector-crs",
                per_input: false,
            }),
            (None, None) => None,
        };
        ReadOptions {
            target,
            assumed_crs,
            flag,
            swap_axes: false,
        }
    }

    /// The same options, reading every position as `(y, x)`.
    pub fn with_axes_swapped(self) -> Self {
        ReadOptions {
            swap_axes: true,
            ..self
        }
    }

    /// The transform from a file's CRS `from` to the target, swapping axes first when
    /// these options say so.
    ///
    /// # Errors
    /// [`Error::Crs`].
    pub fn reprojector(&self, from: &SpatialRef) -> Result<Reprojector> {
        Ok(Reprojector::new(from, self.target)?.swapping_axes(self.swap_axes))
    }
}

/// The CRS a source declares, if any, with a note saying where it came from.
pub(crate) type OwnCrs = Option<(SpatialRef, String)>;

/// A CRS given on the command line for files without one.
#[derive(Clone, Copy, Debug)]
pub struct AssumedCrs<'a> {
    /// The definition (`EPSG:32636`, WKT, PROJ).
    pub definition: &'a str,
    /// The flag that gave it.
    pub flag: &'a str,
    /// Whether it is this input's own flag: then a file that declares another CRS is
    /// refused, since one of the two is wrong.
    pub per_input: bool,
}

/// What was read, besides the items.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ReadNotes {
    /// The CRS the file was read in, and why.
    pub crs: String,
    /// Problems that did not stop the report.
    pub warnings: Vec<String>,
}

pub(crate) fn verr(path: &Path, message: impl Into<String>) -> Error {
    Error::Vector {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The CRS to read a source in: its own, or the one assumed for it, or (GeoJSON) RFC
/// 7946 WGS84. Returns the CRS, a note saying why, and whether its coordinates must be
/// longitude/latitude (the RFC 7946 default, checked so that projected coordinates in
/// a file without a `crs` member are caught).
///
/// # Errors
/// [`Error::Crs`] for an unreadable definition; [`Error::Vector`] when the source's own
/// CRS differs from its per-input flag's, or an OGR source declares none and none is
/// given.
pub(crate) fn choose_crs(
    path: &Path,
    own: OwnCrs,
    opts: ReadOptions,
    rfc7946: bool,
) -> Result<(SpatialRef, String, bool)> {
    let assumed = match opts.assumed_crs {
        Some(a) => Some((spatial_ref(a.definition, a.flag)?, a)),
        None => None,
    };
    match (own, assumed) {
        (Some((o, _)), Some((a, given))) if given.per_input && o != a => Err(verr(
            path,
            format!(
                "declares its own CRS ({}), which differs from {} {}; fix the file (e.g. `ogr2ogr -a_srs {} out.gpkg {}`) or drop {}",
                o.name().unwrap_or_default(),
                given.flag,
                given.definition,
                given.definition,
                path.display(),
                given.flag
            ),
        )),
        (Some((o, label)), _) => Ok((o, label, false)),
        (None, Some((a, given))) => Ok((a, format!("{} ({})", given.definition, given.flag), false)),
        (None, None) if rfc7946 => Ok((
            wgs84()?,
            "WGS84 longitude/latitude (RFC 7946 default)".to_string(),
            true,
        )),
        (None, None) => Err(verr(
            path,
            format!(
                "declares no CRS (a Shapefile without its .prj?): give it with {} EPSG:<code> (or --vector-crs for every input)",
                opts.flag
            ),
        )),
    }
}

/// A CRS to name where a file's coordinates are no longitude/latitude: the raster's
/// (`target`) when it has an EPSG code, which projected coordinates of the same site
/// most likely are in (`most likely the raster's, EPSG:32632`); else an example.
pub(crate) fn crs_example(target: &SpatialRef) -> String {
    let mut t = target.clone();
    match t
        .auto_identify_epsg()
        .ok()
        .and_then(|()| t.auth_code().ok())
    {
        Some(code) => format!("most likely the raster's, EPSG:{code}"),
        None => "e.g. EPSG:32636".into(),
    }
}
