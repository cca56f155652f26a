//! GDAL raster I/O: the DSM reader (strip-wise, any numeric type, nodata and scale/offset
//! applied) and tiled, compressed GeoTIFF writers that commit atomically.

pub mod blocks;
pub mod companions;
pub mod ground_scale;
pub mod mosaic;
pub mod ortho;
pub mod project;
pub mod rgb;

use std::path::{Path, PathBuf};

use gdal::cpl::CslStringList;
use gdal::raster::Buffer;
use gdal::spatial_ref::SpatialRef;
use gdal::{Dataset, DriverManager, Metadata};
use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::geometry::grid::Grid;
use crate::io::atomic::PendingFile;
use crate::io::raster::blocks::{f32_nodata, fits, mark_nodata, BlockReads};
use crate::io::raster::mosaic::MosaicReads;
use crate::terrain::{regular_starts, CellSink, RowSource};
use crate::units::ZUnit;

/// Nodata value written to clearsight's float rasters.
pub const NODATA: f64 = -9999.0;

/// Opens a raster with a clear error for missing files, folders (saying which file
/// inside to give) and non-rasters.
///
/// # Errors
/// [`Error::Missing`], [`Error::Folder`], [`Error::NotARaster`].
pub fn open_raster(path: &Path) -> Result<Dataset> {
    if !path.exists() {
        return Err(Error::Missing {
            path: path.to_path_buf(),
        });
    }
    if path.is_dir() {
        return Err(Error::Folder {
            path: path.to_path_buf(),
            hint: crate::io::raster::project::folder_hint(path),
        });
    }
    let ds = Dataset::open(path).map_err(|e| Error::NotARaster {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    if ds.raster_count() == 0 {
        return Err(Error::NotARaster {
            path: path.to_path_buf(),
            message: "the file has no raster band".into(),
        });
    }
    Ok(ds)
}

/// Reads and checks a raster's georeferencing: a geotransform, a projected CRS, north-up,
/// square pixels; and measures the ground metres per CRS unit at the site
/// ([`crate::io::raster::ground_scale`]), so that a CRS in feet or Web Mercator is read in
/// ground metres.
///
/// # Errors
/// [`Error::NoGeoreference`], [`Error::NoCrs`], [`Error::GeographicCrs`],
/// [`Error::Rotated`], [`Error::NonSquarePixels`], [`Error::NonUniformScale`].
pub fn metric_grid(path: &Path, ds: &Dataset) -> Result<Grid> {
    let no_geo = |what: &str| Error::NoGeoreference {
        path: path.to_path_buf(),
        what: what.into(),
    };
    let gt = ds
        .geo_transform()
        .map_err(|_| no_geo("no geotransform (pixel positions unknown)"))?;
    let wkt = raster_crs_wkt(path, ds);
    if wkt.trim().is_empty() {
        return Err(Error::NoCrs {
            path: path.to_path_buf(),
        });
    }
    let srs = SpatialRef::from_wkt(&wkt).map_err(|e| Error::Crs {
        what: path.display().to_string(),
        message: format!("unreadable CRS: {e}"),
    })?;
    let name = srs.name().unwrap_or_else(|| "unnamed".into());
    if srs.is_geographic() {
        let (w, h) = ds.raster_size();
        // GDAL's geotransform of a geographic raster is in longitude, latitude.
        let centre = (
            gt[0] + 0.5 * (w as f64 * gt[1] + h as f64 * gt[2]),
            gt[3] + 0.5 * (w as f64 * gt[4] + h as f64 * gt[5]),
        );
        return Err(Error::GeographicCrs {
            path: path.to_path_buf(),
            crs: name,
            fix: crate::error::reproject_fix(path, Some(centre)),
        });
    }
    if gt[2] != 0.0 || gt[4] != 0.0 {
        return Err(Error::Rotated {
            path: path.to_path_buf(),
            geotransform: gt,
        });
    }
    let (dx, dy) = (gt[1], -gt[5]);
    if !(dx > 0.0 && dy > 0.0) || ((dx - dy).abs() > 1e-6 * dx) {
        return Err(Error::NonSquarePixels {
            path: path.to_path_buf(),
            dx,
            dy,
        });
    }
    let (width, height) = ds.raster_size();
    let grid = Grid::new(width, height, gt, wkt);
    let mut srs = srs;
    srs.set_axis_mapping_strategy(gdal::spatial_ref::AxisMappingStrategy::TraditionalGisOrder);
    let scale = crate::io::raster::ground_scale::ground_scale(path, &srs, &grid)?;
    Ok(grid.with_metres_per_unit(scale.metres_per_unit))
}

/// The `.prj` beside a raster (`DSM.prj` for `DSM.tif`, any case of the extension), as
/// Metashape, Pix4D and ArcGIS write it with a world file; GDAL's GeoTIFF driver reads
/// the world file (`.tfw`) but not the `.prj`.
pub fn prj_sidecar(path: &Path) -> Option<PathBuf> {
    ["prj", "PRJ"]
        .iter()
        .map(|e| path.with_extension(e))
        .find(|p| p.is_file())
}

/// A raster's CRS as WKT: its own, else that of its [`prj_sidecar`] (ESRI or OGC WKT);
/// empty when it has neither (or the `.prj` cannot be read as a CRS).
pub fn raster_crs_wkt(path: &Path, ds: &Dataset) -> String {
    let own = ds.projection();
    if !own.trim().is_empty() {
        return own;
    }
    prj_sidecar(path)
        .and_then(|p| std::fs::read_to_string(p).ok())
        .and_then(|text| {
            let text = text.trim().to_string();
            SpatialRef::from_esri(&text)
                .or_else(|_| SpatialRef::from_definition(&text))
                .ok()
        })
        .and_then(|srs| srs.to_wkt().ok())
        .unwrap_or_default()
}

/// Metres per unit of a band's vertical unit name (`m`, `metre`, `ft`, `foot`, `US
/// survey foot`, `ftUS`, `cm`, `mm`, …, case-insensitive); `None` when unknown.
pub fn vertical_unit_metres(unit: &str) -> Option<f64> {
    let u = unit.trim().to_ascii_lowercase().replace(['_', '-'], " ");
    let us_foot = 1200.0 / 3937.0;
    match u.as_str() {
        "m" | "metre" | "meter" | "metres" | "meters" => Some(1.0),
        "ft" | "foot" | "feet" | "international foot" | "foot (international)" | "intl foot" => {
            Some(0.3048)
        }
        "us survey foot" | "us foot" | "ftus" | "us ft" | "survey foot" | "foot us"
        | "us survey feet" => Some(us_foot),
        "cm" | "centimetre" | "centimeter" => Some(0.01),
        "mm" | "millimetre" | "millimeter" => Some(0.001),
        _ => None,
    }
}

/// The vertical unit of a compound CRS (PROJJSON: the vertical component's axis unit),
/// as metres per unit and its name; `None` when the CRS has no vertical part.
fn vertical_crs_unit(srs: &SpatialRef) -> Option<(f64, String)> {
    if !srs.is_compound() {
        return None;
    }
    let json: serde_json::Value = serde_json::from_str(&srs.to_projjson().ok()?).ok()?;
    let vertical = json["components"]
        .as_array()?
        .iter()
        .find(|c| c["type"] == "VerticalCRS")?;
    let unit = &vertical["coordinate_system"]["axis"][0]["unit"];
    match unit {
        serde_json::Value::String(name) => Some((vertical_unit_metres(name)?, name.clone())),
        serde_json::Value::Object(o) => Some((
            o.get("conversion_factor")?.as_f64()?,
            o.get("name")?.as_str()?.to_string(),
        )),
        _ => None,
    }
}

/// The DSM's heights in metres per stored unit: from the band's unit type, else from a
/// compound CRS's vertical unit, else the horizontal unit when that is a foot (a State
/// Plane DSM in feet has heights in feet), else metres. A band unit clearsight does not
/// know, or one that contradicts the vertical CRS, is refused: heights 3.3 × too high
/// must never pass silently.
///
/// # Errors
/// [`Error::VerticalUnit`] naming the unit and the fix.
pub fn vertical_metres(path: &Path, band_unit: &str, srs: &SpatialRef) -> Result<(f64, String)> {
    let verr = |problem: String| Error::VerticalUnit {
        path: path.to_path_buf(),
        problem,
    };
    let from_band = if band_unit.trim().is_empty() {
        None
    } else {
        Some((
            vertical_unit_metres(band_unit).ok_or_else(|| {
                verr(format!(
                    "the band's unit '{}' is not a length clearsight knows (m, ft, US survey foot, cm, mm); set it, e.g. `gdal_edit.py -units m {}`",
                    crate::text::short(band_unit, 40),
                    path.display()
                ))
            })?,
            format!("{} (the band's unit)", band_unit.trim()),
        ))
    };
    let from_crs = vertical_crs_unit(srs).map(|(m, n)| (m, format!("{n} (the vertical CRS)")));
    match (from_band, from_crs) {
        (Some(b), Some(c)) if (b.0 - c.0).abs() > 1e-9 * b.0 => Err(verr(format!(
            "the band's unit says {} but its vertical CRS says {}; fix one, e.g. `gdal_edit.py -units m {}`",
            b.1, c.1, path.display()
        ))),
        (Some(b), _) => Ok(b),
        (None, Some(c)) => Ok(c),
        (None, None) => {
            let lin = srs.linear_units();
            if (lin - 0.3048).abs() < 1e-6 || (lin - 1200.0 / 3937.0).abs() < 1e-9 {
                Ok((
                    lin,
                    format!(
                        "{} (no vertical unit given: taken as the horizontal unit)",
                        srs.linear_units_name().unwrap_or_else(|| "foot".into())
                    ),
                ))
            } else {
                Ok((1.0, "metre (no vertical unit given)".into()))
            }
        }
    }
}

/// Whether a band has a mask of its own to honour besides its nodata value: an
/// internal or external mask (`.msk`), a per-dataset mask or an alpha band. GDAL
/// derives the mask from the nodata value otherwise, which the readers apply directly.
fn has_own_mask(band: &gdal::raster::RasterBand) -> bool {
    band.mask_flags()
        .is_ok_and(|f| !f.is_all_valid() && !f.is_nodata())
}

/// Sets to NaN every value whose mask pixel is 0 (masked), reading the band's mask over
/// the same window.
fn apply_mask(
    band: &gdal::raster::RasterBand,
    origin: (usize, usize),
    size: (usize, usize),
    values: &mut [f32],
) -> gdal::errors::Result<()> {
    let mask = band.open_mask_band()?;
    let m = mask.read_as::<u8>((origin.0 as isize, origin.1 as isize), size, size, None)?;
    for (v, &keep) in values.iter_mut().zip(m.data()) {
        if keep == 0 {
            *v = f32::NAN;
        }
    }
    Ok(())
}

/// A DSM opened for strip-wise reading. Values are metres after the band's scale and
/// offset and its vertical unit ([`vertical_metres`]); the band's nodata value,
/// non-finite values and pixels its mask band hides (internal or external mask, alpha
/// band) become NaN.
pub struct DsmReader {
    ds: Dataset,
    path: PathBuf,
    grid: Grid,
    band: usize,
    nodata: Option<f64>,
    scale: f64,
    offset: f64,
    masked: bool,
    vertical_unit: String,
    /// Block-by-block reads past GDAL's cache, for Float32 in metres.
    direct: Direct,
}

/// How a Float32 band in metres is read.
#[derive(Debug)]
enum Direct {
    /// Through GDAL's `RasterIO`.
    None,
    /// A GeoTIFF's blocks, past GDAL's cache.
    Blocks(BlockReads),
    /// A VRT mosaic of GeoTIFFs, from its sources' blocks.
    Mosaic(MosaicReads),
}

impl DsmReader {
    /// Opens band `band` (1-based) of a DSM and checks its georeferencing.
    ///
    /// # Errors
    /// As [`open_raster`] and [`metric_grid`]; [`Error::Parameter`] for a band that does not exist.
    pub fn open(path: &Path, band: usize) -> Result<Self> {
        Self::open_as(path, band, None)
    }

    /// As [`DsmReader::open`], with the heights' unit given (`--z-unit`): it overrides
    /// the band's unit tag and the CRS's vertical unit, which are not read.
    ///
    /// # Errors
    /// As [`DsmReader::open`].
    pub fn open_as(path: &Path, band: usize, z_unit: Option<ZUnit>) -> Result<Self> {
        let ds = open_raster(path)?;
        if band == 0 || band > ds.raster_count() {
            return Err(Error::parameter(
                "--band",
                band,
                format!("{} has {} band(s)", path.display(), ds.raster_count()),
            ));
        }
        let grid = metric_grid(path, &ds)?;
        let b = ds.rasterband(band).map_err(|e| read_err(path, band, e))?;
        let nodata = b.no_data_value();
        let srs = SpatialRef::from_wkt(&grid.crs_wkt).map_err(|e| Error::Crs {
            what: path.display().to_string(),
            message: format!("unreadable CRS: {e}"),
        })?;
        let (vertical, vertical_unit) = match z_unit {
            Some(z) => (z.metres(), format!("{} (--z-unit)", z.long_name())),
            None => vertical_metres(path, &b.unit(), &srs)?,
        };
        let scale = b.scale().unwrap_or(1.0) * vertical;
        let offset = b.offset().unwrap_or(0.0) * vertical;
        let masked = has_own_mask(&b);
        // A GeoTIFF decodes whole blocks, each once per strip: read them past the cache,
        // and a mosaic of them from its sources.
        let metres_f32 =
            b.band_type() == gdal::raster::GdalDataType::Float32 && scale == 1.0 && offset == 0.0;
        let direct = match ds.driver().short_name().as_str() {
            "GTiff" if metres_f32 && fits(b.block_size()) => {
                Direct::Blocks(BlockReads::new(b.block_size(), ds.raster_size()))
            }
            "VRT" if metres_f32 && !masked => {
                MosaicReads::of(&ds, path, band).map_or(Direct::None, Direct::Mosaic)
            }
            _ => Direct::None,
        };
        Ok(DsmReader {
            ds,
            path: path.to_path_buf(),
            grid,
            band,
            nodata,
            scale,
            offset,
            masked,
            vertical_unit,
            direct,
        })
    }

    /// The same band through a dataset handle of its own (GDAL handles are not
    /// thread-safe; separate handles to one file are). What [`DsmReader::open`] checked
    /// and measured (georeferencing, ground scale, units, nodata, mask) is taken over,
    /// not looked up again: that is PROJ's database, tens of milliseconds a handle.
    ///
    /// # Errors
    /// As [`open_raster`]; [`Error::NotARaster`] when the file no longer has the size
    /// and band it had.
    pub fn reopened(&self) -> Result<Self> {
        let ds = open_raster(&self.path)?;
        if ds.raster_size() != (self.grid.width, self.grid.height) || ds.raster_count() < self.band
        {
            return Err(Error::NotARaster {
                path: self.path.clone(),
                message: "the file changed while it was being read".into(),
            });
        }
        let direct = match (&self.direct, ds.rasterband(self.band)) {
            (Direct::Blocks(_), Ok(b)) if fits(b.block_size()) => {
                Direct::Blocks(BlockReads::new(b.block_size(), ds.raster_size()))
            }
            (Direct::Mosaic(m), _) => Direct::Mosaic(m.fresh()),
            _ => Direct::None,
        };
        Ok(DsmReader {
            ds,
            path: self.path.clone(),
            grid: self.grid.clone(),
            band: self.band,
            nodata: self.nodata,
            scale: self.scale,
            offset: self.offset,
            masked: self.masked,
            vertical_unit: self.vertical_unit.clone(),
            direct,
        })
    }

    /// The DSM's grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The band's storage block, `(columns, rows)`.
    pub fn block_size(&self) -> (usize, usize) {
        self.ds.rasterband(self.band).map_or((1, 1), |b| {
            let (w, h) = b.block_size();
            (w.max(1), h.max(1))
        })
    }

    /// The declared nodata value, if any.
    pub fn nodata(&self) -> Option<f64> {
        self.nodata
    }

    /// The unit its heights were read in, and why (they are converted to metres).
    pub fn vertical_unit(&self) -> &str {
        &self.vertical_unit
    }
}

fn read_err(path: &Path, band: usize, e: gdal::errors::GdalError) -> Error {
    let message = match e {
        gdal::errors::GdalError::CplError { msg, .. } => msg,
        other => other.to_string(),
    };
    Error::RasterRead {
        path: path.to_path_buf(),
        band,
        message,
    }
}

impl DsmReader {
    /// Reads a window as `T` and turns it into metres, NaN for nodata.
    fn read_as<T: Copy + gdal::raster::GdalType + Into<f64>>(
        &self,
        rows: (usize, usize),
        cols: (usize, usize),
    ) -> Result<Vec<f32>> {
        let band = self
            .ds
            .rasterband(self.band)
            .map_err(|e| read_err(&self.path, self.band, e))?;
        let (w, h) = (cols.1 - cols.0, rows.1 - rows.0);
        let buf = band
            .read_as::<T>((cols.0 as isize, rows.0 as isize), (w, h), (w, h), None)
            .map_err(|e| read_err(&self.path, self.band, e))?;
        let (_, data) = buf.into_shape_and_vec();
        let (nodata, scale, offset) = (self.nodata, self.scale, self.offset);
        let mut values: Vec<f32> = data
            .into_iter()
            .map(|v| {
                let v: f64 = v.into();
                if !v.is_finite() || nodata.is_some_and(|n| v == n) {
                    f32::NAN
                } else {
                    (v * scale + offset) as f32
                }
            })
            .collect();
        if self.masked {
            apply_mask(&band, (cols.0, rows.0), (w, h), &mut values)
                .map_err(|e| read_err(&self.path, self.band, e))?;
        }
        Ok(values)
    }
}

impl RowSource for DsmReader {
    fn size(&self) -> (usize, usize) {
        (self.grid.width, self.grid.height)
    }

    fn read_window(&mut self, rows: (usize, usize), cols: (usize, usize)) -> Result<Array2<f32>> {
        use gdal::raster::GdalDataType as T;
        let band_type = self
            .ds
            .rasterband(self.band)
            .map_err(|e| read_err(&self.path, self.band, e))?
            .band_type();
        // Types whose every value is exact in f32 are read as f32 (half the memory
        // traffic); the rest as f64, as before. Either way the value compared with the
        // nodata value and scaled is the stored one, exactly.
        let values = match band_type {
            T::UInt8 | T::UInt16 | T::Int16 | T::Float32 => self.read_as::<f32>(rows, cols)?,
            _ => self.read_as::<f64>(rows, cols)?,
        };
        Ok(
            Array2::from_shape_vec((rows.1 - rows.0, cols.1 - cols.0), values)
                .expect("GDAL returned the requested window"),
        )
    }

    fn read_window_into(
        &mut self,
        rows: (usize, usize),
        cols: (usize, usize),
        out: &mut [f32],
    ) -> Result<()> {
        let band = self
            .ds
            .rasterband(self.band)
            .map_err(|e| read_err(&self.path, self.band, e))?;
        let exact_f32 = band.band_type() == gdal::raster::GdalDataType::Float32
            && self.scale == 1.0
            && self.offset == 0.0;
        if !exact_f32 {
            let data = self.read_window(rows, cols)?;
            out.iter_mut().zip(data.iter()).for_each(|(o, &v)| *o = v);
            return Ok(());
        }
        // Float32 in metres: read straight into the caller's buffer and mark nodata in
        // place (the same values `read_window` gives, without its copies).
        let (w, h) = (cols.1 - cols.0, rows.1 - rows.0);
        let nodata = self.nodata;
        match &mut self.direct {
            Direct::Blocks(blocks) => blocks.read(&band, rows, cols, nodata, out),
            Direct::Mosaic(mosaic) => mosaic.read(rows, cols, out),
            Direct::None => band
                .read_into_slice::<f32>(
                    (cols.0 as isize, rows.0 as isize),
                    (w, h),
                    (w, h),
                    out,
                    None,
                )
                .map(|()| mark_nodata(out, f32_nodata(nodata))),
        }
        .map_err(|e| read_err(&self.path, self.band, e))?;
        if self.masked {
            apply_mask(&band, (cols.0, rows.0), (w, h), out)
                .map_err(|e| read_err(&self.path, self.band, e))?;
        }
        Ok(())
    }

    fn block_rows(&self) -> usize {
        self.ds
            .rasterband(self.band)
            .map_or(1, |b| b.block_size().1.max(1))
    }

    fn block_cols(&self) -> usize {
        self.ds
            .rasterband(self.band)
            .map_or(1, |b| b.block_size().0.max(1))
    }

    fn row_starts(&self) -> Vec<usize> {
        match &self.direct {
            Direct::Mosaic(m) => m.row_starts(),
            _ => regular_starts(self.grid.height, self.block_rows()),
        }
    }

    fn col_starts(&self) -> Vec<usize> {
        match &self.direct {
            Direct::Mosaic(m) => m.col_starts(),
            _ => regular_starts(self.grid.width, self.block_cols()),
        }
    }

    fn reopen(&self) -> Option<Box<dyn RowSource + Send>> {
        // A dataset handle of its own per thread: GDAL handles are not thread-safe,
        // separate handles to one file are.
        self.reopened()
            .ok()
            .map(|r| Box::new(r) as Box<dyn RowSource + Send>)
    }
}

/// What a new GeoTIFF holds besides pixels.
#[derive(Debug, Clone)]
pub struct RasterSpec {
    /// Georeferencing.
    pub grid: Grid,
    /// One description per band.
    pub band_names: Vec<String>,
    /// Per-band metadata items (same length as `band_names`, may be empty vectors).
    pub band_metadata: Vec<Vec<(String, String)>>,
    /// Dataset metadata items.
    pub metadata: Vec<(String, String)>,
}

/// The side of the square tiles of a `width × height` GeoTIFF clearsight writes: 256 px,
/// or the raster's larger side rounded up to TIFF's multiple of 16 when that is less.
/// A 20 × 20 cell map in 256² tiles made each band's tile 160 times its pixels,
/// padding DEFLATE compressed for nothing (about 1 ms a band).
fn tile_side(width: usize, height: usize) -> usize {
    width.max(height).max(1).next_multiple_of(16).min(256)
}

/// A Float32 GeoTIFF being written (tiled, DEFLATE, nodata [`NODATA`]); committed
/// atomically by [`GeoTiffWriter::finish`].
pub struct GeoTiffWriter {
    ds: Dataset,
    pending: PendingFile,
}

impl GeoTiffWriter {
    /// Creates the file (at a temporary path until [`GeoTiffWriter::finish`]).
    ///
    /// # Errors
    /// [`Error::Write`] when GDAL cannot create it.
    pub fn create(target: &Path, spec: &RasterSpec) -> Result<Self> {
        let pending = PendingFile::new(target)?;
        let werr = |e: gdal::errors::GdalError| Error::Write {
            path: target.to_path_buf(),
            message: e.to_string(),
        };
        let driver = DriverManager::get_driver_by_name("GTiff").map_err(werr)?;
        let mut opts = CslStringList::new();
        let side = tile_side(spec.grid.width, spec.grid.height).to_string();
        for (k, v) in [
            ("TILED", "YES"),
            ("BLOCKXSIZE", side.as_str()),
            ("BLOCKYSIZE", side.as_str()),
            ("COMPRESS", "DEFLATE"),
            ("PREDICTOR", "3"),
            ("BIGTIFF", "IF_SAFER"),
        ] {
            opts.set_name_value(k, v).map_err(werr)?;
        }
        let g = &spec.grid;
        let mut ds = driver
            .create_with_band_type_with_options::<f32, _>(
                pending.path(),
                g.width,
                g.height,
                spec.band_names.len(),
                &opts,
            )
            .map_err(werr)?;
        ds.set_geo_transform(&g.geotransform).map_err(werr)?;
        ds.set_projection(&g.crs_wkt).map_err(werr)?;
        for (k, v) in &spec.metadata {
            ds.set_metadata_item(k, v, "").map_err(werr)?;
        }
        for (i, name) in spec.band_names.iter().enumerate() {
            let mut band = ds.rasterband(i + 1).map_err(werr)?;
            band.set_description(name).map_err(werr)?;
            band.set_no_data_value(Some(NODATA)).map_err(werr)?;
            for (k, v) in spec.band_metadata.get(i).into_iter().flatten() {
                band.set_metadata_item(k, v, "").map_err(werr)?;
            }
        }
        Ok(GeoTiffWriter { ds, pending })
    }

    /// Writes rows starting at `row0` of band `band` (0-based); NaN becomes nodata.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn write_rows(&mut self, band: usize, row0: usize, data: ArrayView2<f32>) -> Result<()> {
        self.write_window(band, row0, 0, data)
    }

    /// Writes a block with its top-left pixel at (`row0`, `col0`) of band `band`
    /// (0-based); NaN becomes nodata.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn write_window(
        &mut self,
        band: usize,
        row0: usize,
        col0: usize,
        data: ArrayView2<f32>,
    ) -> Result<()> {
        let target = self.pending.target().to_path_buf();
        let werr = |e: gdal::errors::GdalError| Error::Write {
            path: target.clone(),
            message: e.to_string(),
        };
        let (h, w) = data.dim();
        let values: Vec<f32> = data
            .iter()
            .map(|&v| if v.is_nan() { NODATA as f32 } else { v })
            .collect();
        let mut buf = Buffer::new((w, h), values);
        let mut b = self.ds.rasterband(band + 1).map_err(werr)?;
        b.write((col0 as isize, row0 as isize), (w, h), &mut buf)
            .map_err(werr)
    }

    /// Flushes, closes and renames the file onto its target.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn finish(self) -> Result<()> {
        self.close()?.commit()
    }

    /// Flushes and closes the file, leaving it at its temporary path to be committed.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn close(self) -> Result<PendingFile> {
        let target = self.pending.target().to_path_buf();
        let (w, h) = self.ds.raster_size();
        self.ds.close().map_err(|e| Error::Write {
            path: target.clone(),
            message: format!("{e}; check the folder is writable and the disk has space"),
        })?;
        if w.max(h) > COG_MIN_SIDE {
            to_cog(self.pending.path(), &target)?;
        }
        Ok(self.pending)
    }
}

/// Rasters with a side longer than this many pixels are written as Cloud-Optimized
/// GeoTIFFs with overviews, so that GIS and web viewers open them at any zoom without
/// reading them whole; smaller ones stay plain tiled GeoTIFFs.
pub const COG_MIN_SIDE: usize = 2048;

/// Rewrites the finished GeoTIFF at `tmp` as a COG (same bands, metadata and nodata;
/// DEFLATE, 256² tiles, averaged overviews), in place.
fn to_cog(tmp: &Path, target: &Path) -> Result<()> {
    let werr = |e: gdal::errors::GdalError| Error::Write {
        path: target.to_path_buf(),
        message: format!("writing it as a Cloud-Optimized GeoTIFF: {e}"),
    };
    // Staged beside the plain file (and removed on an interrupt like it), then renamed
    // over it.
    let cog = PendingFile::new(tmp)?;
    let src = Dataset::open(tmp).map_err(werr)?;
    let driver = DriverManager::get_driver_by_name("COG").map_err(werr)?;
    let mut opts = CslStringList::new();
    for (k, v) in [
        ("COMPRESS", "DEFLATE"),
        ("PREDICTOR", "YES"),
        ("BLOCKSIZE", "256"),
        ("RESAMPLING", "AVERAGE"),
        ("OVERVIEWS", "IGNORE_EXISTING"),
        ("BIGTIFF", "IF_SAFER"),
    ] {
        opts.set_name_value(k, v).map_err(werr)?;
    }
    let out = src.create_copy(&driver, cog.path(), &opts).map_err(werr)?;
    drop(src);
    out.close().map_err(werr)?;
    cog.commit()
}

/// Writes the cell raster and, optionally, the full-resolution vegetation height.
pub struct DetectabilityWriter {
    /// The cell raster.
    pub cells: GeoTiffWriter,
    /// The vegetation-height raster, when asked for.
    pub veg: Option<GeoTiffWriter>,
}

impl CellSink for DetectabilityWriter {
    fn write_cells(
        &mut self,
        cell_row0: usize,
        cell_col0: usize,
        bands: &[Array2<f32>],
    ) -> Result<()> {
        for (i, b) in bands.iter().enumerate() {
            self.cells.write_window(i, cell_row0, cell_col0, b.view())?;
        }
        Ok(())
    }

    fn wants_veg(&self) -> bool {
        self.veg.is_some()
    }

    fn write_veg(&mut self, row0: usize, col0: usize, veg: ArrayView2<f32>) -> Result<()> {
        match &mut self.veg {
            Some(w) => w.write_window(0, row0, col0, veg),
            None => Ok(()),
        }
    }
}

impl DetectabilityWriter {
    /// Commits every file.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn finish(self) -> Result<()> {
        crate::io::atomic::commit_all(self.close()?)
    }

    /// Closes every file, leaving them to be committed: the cell raster first.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn close(self) -> Result<Vec<PendingFile>> {
        let mut files = vec![self.cells.close()?];
        if let Some(v) = self.veg {
            files.push(v.close()?);
        }
        Ok(files)
    }
}

/// A raster band read whole into memory (small rasters: cell maps), NaN for nodata.
#[derive(Debug, Clone)]
pub struct BandData {
    /// Georeferencing (any CRS).
    pub grid: Grid,
    /// Values, `rows × cols`.
    pub values: Array2<f32>,
    /// Band description.
    pub description: String,
    /// Band metadata items (default domain), e.g. `CLASS`, `OBJECT_HEIGHT_M`.
    pub metadata: Vec<(String, String)>,
}

impl BandData {
    /// A metadata item's value.
    pub fn meta(&self, key: &str) -> Option<&str> {
        self.metadata
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// The size in pixels of the DSM a cell raster was made from, and the cell side in its
/// pixels, from clearsight's `SOURCE_SIZE_PX` and `CELL_PX` metadata.
fn source_size(ds: &Dataset) -> Option<((usize, usize), usize)> {
    let size = ds.metadata_item(SOURCE_SIZE_KEY, "")?;
    let mut it = size.split_whitespace().map(str::parse::<usize>);
    let (Some(Ok(w)), Some(Ok(h)), None) = (it.next(), it.next(), it.next()) else {
        return None;
    };
    let block = ds.metadata_item("CELL_PX", "")?.parse().ok()?;
    Some(((w, h), block))
}

/// Metadata key of a cell raster that records its DSM's size in pixels, `"W H"`, so
/// that partial edge cells are known to be partial ([`Grid::extent_px`]).
pub const SOURCE_SIZE_KEY: &str = "SOURCE_SIZE_PX";

/// Reads every band of a (small) raster with descriptions. Nodata, NaN and masked
/// pixels become NaN; a clearsight cell raster's partial edge cells are recorded in its
/// grid ([`Grid::extent_px`]).
///
/// # Errors
/// As [`open_raster`] and [`metric_grid`]; [`Error::RasterRead`].
pub fn read_all_bands(path: &Path) -> Result<Vec<BandData>> {
    let ds = open_raster(path)?;
    let grid = metric_grid(path, &ds)?;
    let grid = match source_size(&ds) {
        Some((size, block)) => grid.with_source_size(size, block),
        None => grid,
    };
    let (w, h) = ds.raster_size();
    let mut out = Vec::new();
    for i in 1..=ds.raster_count() {
        let band = ds.rasterband(i).map_err(|e| read_err(path, i, e))?;
        let nodata = band.no_data_value();
        let buf = band
            .read_as::<f64>((0, 0), (w, h), (w, h), None)
            .map_err(|e| read_err(path, i, e))?;
        let (_, data) = buf.into_shape_and_vec();
        let mut values: Vec<f32> = data
            .into_iter()
            .map(|v| {
                if !v.is_finite() || nodata.is_some_and(|n| v == n) {
                    f32::NAN
                } else {
                    v as f32
                }
            })
            .collect();
        if has_own_mask(&band) {
            apply_mask(&band, (0, 0), (w, h), &mut values).map_err(|e| read_err(path, i, e))?;
        }
        out.push(BandData {
            grid: grid.clone(),
            values: Array2::from_shape_vec((h, w), values)
                .expect("GDAL returned the requested window"),
            description: band.description().unwrap_or_default(),
            metadata: band.metadata().map(|e| (e.key, e.value)).collect(),
        });
    }
    Ok(out)
}
