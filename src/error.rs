//! The library's error type: every variant names the file or parameter at fault and,
//! where there is one, the fix.

use std::path::PathBuf;

/// Errors from clearsight's library functions.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened as a raster.
    #[error("{path}: cannot open as a raster ({message}); give a GeoTIFF or another GDAL-readable raster")]
    NotARaster {
        /// The file.
        path: PathBuf,
        /// What GDAL said.
        message: String,
    },
    /// A folder was given where a raster file belongs.
    #[error("{path}: is a folder, not a raster; {hint}")]
    Folder {
        /// The folder.
        path: PathBuf,
        /// Which file inside to give ([`crate::io::raster::project::folder_hint`]).
        hint: String,
    },
    /// A signing key or signature that cannot be used, or a signature that fails.
    #[error("{path}: {message}")]
    Signature {
        /// The key, signature or manifest at fault.
        path: PathBuf,
        /// What is wrong and the fix.
        message: String,
    },
    /// The file does not exist.
    #[error("{path}: no such file")]
    Missing {
        /// The file.
        path: PathBuf,
    },
    /// The raster has no geotransform.
    #[error("{path}: {what}; assign one, e.g. `gdal_edit.py -a_srs EPSG:32636 -a_ullr ...` or export the DSM as a georeferenced GeoTIFF")]
    NoGeoreference {
        /// The file.
        path: PathBuf,
        /// What is missing.
        what: String,
    },
    /// The raster has a geotransform but no coordinate reference system.
    #[error("{path}: no coordinate reference system (CRS); assign the survey's projected CRS in place with `gdal_edit.py -a_srs EPSG:<code> {path}`, or to a copy with `gdal_translate -a_srs EPSG:<code> {path} with_crs.tif` (e.g. EPSG:32636 for UTM zone 36N; a Metashape or Pix4D export names it in its .prj: `gdal_edit.py -a_srs FILE.prj {path}`)")]
    NoCrs {
        /// The file.
        path: PathBuf,
    },
    /// The raster's CRS is geographic (degrees), so pixel sizes are not metres.
    #[error("{path}: CRS '{crs}' is geographic (degrees), so its pixel sizes are not lengths; reproject it to a metric CRS first{fix}")]
    GeographicCrs {
        /// The file.
        path: PathBuf,
        /// CRS name.
        crs: String,
        /// The command that reprojects it ([`reproject_fix`]): the UTM zone of its
        /// centre, its own file name.
        fix: String,
    },
    /// The CRS's scale varies across the raster beyond what one factor can stand for.
    #[error("{path}: the scale of its CRS '{crs}' varies from {lo:.4} to {hi:.4} ground metres per unit across the raster (directions and corners), more than one correction can stand for; reproject it to the site's UTM zone first{fix}")]
    NonUniformScale {
        /// The file.
        path: PathBuf,
        /// CRS name.
        crs: String,
        /// Smallest scale found.
        lo: f64,
        /// Largest scale found.
        hi: f64,
        /// The command that reprojects it ([`reproject_fix`]).
        fix: String,
    },
    /// A band's vertical unit is not a length clearsight knows, or contradicts the CRS.
    #[error("{path}: {problem}")]
    VerticalUnit {
        /// The file.
        path: PathBuf,
        /// What is wrong and the fix.
        problem: String,
    },
    /// The geotransform is rotated or sheared.
    #[error("{path}: the raster is rotated (geotransform {geotransform:?}); warp it north-up first, e.g. `gdalwarp {path} north_up.tif`")]
    Rotated {
        /// The file.
        path: PathBuf,
        /// The geotransform.
        geotransform: [f64; 6],
    },
    /// Pixels are not square.
    #[error("{path}: pixels are not square ({dx} m × {dy} m); resample to square pixels, e.g. `gdalwarp -tr {dx} {dx} {path} square.tif`")]
    NonSquarePixels {
        /// The file.
        path: PathBuf,
        /// Pixel width.
        dx: f64,
        /// Pixel height.
        dy: f64,
    },
    /// The raster holds no valid pixel at all (or no cell with enough valid pixels).
    #[error(
        "{path}: {what}; check the nodata value (gdalinfo shows it) or the --min-valid setting"
    )]
    NoValidData {
        /// The file.
        path: PathBuf,
        /// What was found.
        what: String,
    },
    /// A band could not be read.
    #[error(
        "{path}: cannot read band {band}: {message} (a damaged or incomplete file? `gdalinfo -checksum {path}` reads every block and names the first it cannot)"
    )]
    RasterRead {
        /// The file.
        path: PathBuf,
        /// Band number (1-based).
        band: usize,
        /// What GDAL said.
        message: String,
    },
    /// An output could not be written.
    #[error("{path}: cannot write: {message}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An output would replace one of the run's inputs.
    #[error("{output}: refusing to write over the input given as {role} ({input}); choose another output")]
    OverInput {
        /// The output.
        output: PathBuf,
        /// The input it names.
        input: PathBuf,
        /// The option or argument that gave the input.
        role: String,
    },
    /// An output exists and `--force` was not given.
    #[error("{path} exists; pass --force to replace it (it is replaced only once the new file is complete)")]
    OutputExists {
        /// The output.
        path: PathBuf,
    },
    /// A manifest cannot be read or is malformed.
    #[error("{path}: {message}")]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A parameter is out of range.
    #[error("{name} = {value}: {problem}")]
    Parameter {
        /// The parameter (as the CLI names it).
        name: String,
        /// The value given.
        value: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
    /// The recall model is unusable.
    #[error(transparent)]
    Model(#[from] crate::model::ModelError),
    /// A vector file (GeoJSON, CSV) is unusable.
    #[error("{path}: {message}")]
    Vector {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the feature and field, and the fix.
        message: String,
    },
    /// A coordinate reference system could not be read or used.
    #[error("{what}: {message}")]
    Crs {
        /// Which CRS (file or option).
        what: String,
        /// What GDAL said.
        message: String,
    },
    /// A raster meant to lie under the map is in another CRS than the map.
    #[error("{path}: its CRS '{found}' is not the map's CRS '{expected}' (that of the detectability raster); reproject it to the map's CRS first, e.g. `gdalwarp -t_srs {target} {path} ortho_same_crs.tif`")]
    CrsMismatch {
        /// The file.
        path: PathBuf,
        /// Its CRS name.
        found: String,
        /// The map's CRS name.
        expected: String,
        /// The map's CRS as `gdalwarp -t_srs` takes it (`EPSG:32636`).
        target: String,
    },
    /// An orthomosaic cannot be drawn under the map.
    #[error("{path}: {problem}")]
    Ortho {
        /// The file.
        path: PathBuf,
        /// What is wrong and the fix.
        problem: String,
    },
    /// A request that cannot be carried out as given: what is wrong, naming the input
    /// or option, and the fix.
    #[error("{0}")]
    Refused(String),
    /// Plain I/O failure on a path.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// An error with what was being done when it happened ([`Context::context`]). Its
    /// message is the context alone and the cause is its source: printed with its chain
    /// (as `clearsight` prints errors, anyhow's `{:#}`), `context: cause`.
    #[error("{context}")]
    Context {
        /// What was being done (`computing detectability from DSM.tif`).
        context: String,
        /// The cause.
        #[source]
        source: Box<Error>,
    },
    /// GDAL failed (the caller's [`Error::Context`] names the file).
    #[error(transparent)]
    Gdal(#[from] gdal::errors::GdalError),
    /// A JSON document could not be made or read.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// A page template could not be rendered.
    #[error(transparent)]
    Render(#[from] askama::Error),
    /// Grass parameters out of range.
    #[error(transparent)]
    GrassParams(#[from] crate::calibrate::params::ParamError),
    /// Grass could not be grown or painted on an image.
    #[error(transparent)]
    Occlusion(#[from] crate::calibrate::occlusion::OcclusionError),
    /// No recall curve can be fitted to a detector's outcomes.
    #[error(transparent)]
    Fit(#[from] crate::calibrate::FitError),
    /// No field calibration can be fitted to the QA sites' truth.
    #[error(transparent)]
    Field(#[from] crate::field::FieldError),
    /// An image or mask could not be read.
    #[error(transparent)]
    Image(#[from] crate::io::images::ImageError),
    /// A table (a site list, detector results) is unusable.
    #[error(transparent)]
    Table(#[from] crate::io::outcomes::TableError),
    /// A CSV table could not be read or written.
    #[error(transparent)]
    Csv(#[from] csv::Error),
    /// An image could not be encoded.
    #[error(transparent)]
    Png(#[from] png::EncodingError),
    /// An I/O failure the caller's [`Error::Context`] places.
    #[error(transparent)]
    IoBare(#[from] std::io::Error),
}

/// Returns early with [`Error::Refused`], the message formatted as by `format!`.
macro_rules! refuse {
    ($($t:tt)*) => {
        return Err($crate::Error::Refused(format!($($t)*)))
    };
}
pub(crate) use refuse;

/// Adds what was being done to an error, as `anyhow::Context` does, keeping the cause.
pub trait Context<T> {
    /// The error, inside [`Error::Context`] with `context`.
    ///
    /// # Errors
    /// The error given, with its context.
    fn context(self, context: impl Into<String>) -> Result<T>;
    /// As [`Context::context`], the text made only on error.
    ///
    /// # Errors
    /// The error given, with its context.
    fn with_context<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T>;
}

impl<T, E: Into<Error>> Context<T> for std::result::Result<T, E> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.map_err(|e| Error::Context {
            context: context.into(),
            source: Box::new(e.into()),
        })
    }

    fn with_context<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T> {
        self.map_err(|e| Error::Context {
            context: f().into(),
            source: Box::new(e.into()),
        })
    }
}

impl<T> Context<T> for Option<T> {
    fn context(self, context: impl Into<String>) -> Result<T> {
        self.ok_or_else(|| Error::Refused(context.into()))
    }

    fn with_context<S: Into<String>>(self, f: impl FnOnce() -> S) -> Result<T> {
        self.ok_or_else(|| Error::Refused(f().into()))
    }
}

/// Result with the library's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The end of a refusal that asks for a metric CRS: `: its centre (…) lies in UTM zone
/// 32N, so `gdalwarp -t_srs EPSG:32632 -r bilinear DSM.tif DSM_utm32n.tif``, for the
/// raster `path` whose centre is at longitude/latitude `centre`; without a centre that
/// UTM covers, the same command with the zone left to fill in.
pub fn reproject_fix(path: &std::path::Path, centre: Option<(f64, f64)>) -> String {
    let zone = centre
        .and_then(|(lon, lat)| crate::geometry::utm::UtmZone::at(lon, lat).map(|z| (lon, lat, z)));
    let stem = path
        .file_stem()
        .map_or_else(|| "raster".into(), |s| s.to_string_lossy().into_owned());
    let out = |suffix: &str| path.with_file_name(format!("{stem}_{suffix}.tif"));
    match zone {
        Some((lon, lat, z)) => {
            let target = out(&format!("utm{}", z.label().to_lowercase()));
            format!(
                ": its centre ({:.2}° {}, {:.2}° {}) lies in UTM zone {}, so `gdalwarp -t_srs EPSG:{} -r bilinear {} {}`, then give {}",
                lon.abs(),
                if lon < 0.0 { 'W' } else { 'E' },
                lat.abs(),
                if lat < 0.0 { 'S' } else { 'N' },
                z.label(),
                z.epsg(),
                path.display(),
                target.display(),
                target.display()
            )
        }
        None => format!(
            ", e.g. `gdalwarp -t_srs EPSG:<the site's UTM zone: 326zz north, 327zz south> -r bilinear {} {}`",
            path.display(),
            out("utm").display()
        ),
    }
}

impl Error {
    /// Builds a [`Error::Parameter`].
    pub fn parameter(
        name: &str,
        value: impl std::fmt::Display,
        problem: impl Into<String>,
    ) -> Self {
        Error::Parameter {
            name: name.to_string(),
            value: value.to_string(),
            problem: problem.into(),
        }
    }
}
