//! Reading an orthomosaic at map size, for the report's backdrop.
//!
//! Only the window over the map's extent is read, and GDAL decimates it while reading
//! (`RasterIO` into a smaller buffer, averaging; it uses the file's overviews when it
//! has them), so a 50 000 × 50 000 px mosaic costs about as much as the map's own
//! pixels. RGB(A), grey, and grey + alpha rasters of any numeric type are read; bands
//! that are not 8-bit are stretched between their 2nd and 98th percentiles. Pixels the
//! mosaic marks as no data (alpha band, mask, nodata value) are transparent.

use std::path::Path;

use gdal::raster::{ColorInterpretation, GdalDataType, RasterBand, ResampleAlg};
use gdal::spatial_ref::{AxisMappingStrategy, SpatialRef};
use gdal::Dataset;

use crate::error::{Error, Result};
use crate::geometry::grid::Grid;
use crate::io::raster::open_raster;
use crate::report::ortho::{stretch_to_u8, OrthoImage};

/// A pixel window `(col, row)` + `(cols, rows)` of a raster.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// First column.
    pub col: usize,
    /// First row.
    pub row: usize,
    /// Columns.
    pub cols: usize,
    /// Rows.
    pub rows: usize,
}

/// The pixels of a raster (geotransform `gt`, `size` = (columns, rows)) that cover the
/// world `extent` `(xmin, ymin, xmax, ymax)`, snapped outwards to whole pixels and
/// clipped to the raster; `None` when they do not overlap.
pub fn window(gt: [f64; 6], size: (usize, usize), extent: (f64, f64, f64, f64)) -> Option<Window> {
    let (xmin, ymin, xmax, ymax) = extent;
    let span = |a: f64, b: f64, n: usize| {
        let (lo, hi) = (a.min(b).floor().max(0.0), a.max(b).ceil().min(n as f64));
        (hi > lo).then_some((lo as usize, (hi - lo) as usize))
    };
    let (col, cols) = span((xmin - gt[0]) / gt[1], (xmax - gt[0]) / gt[1], size.0)?;
    let (row, rows) = span((ymax - gt[3]) / gt[5], (ymin - gt[3]) / gt[5], size.1)?;
    Some(Window {
        col,
        row,
        cols,
        rows,
    })
}

/// The buffer to read `win` into: its ground size at `px_per_unit` screen pixels per
/// world unit (rounded down), shrunk so the long side is at most `max_px`, and never
/// more pixels than the window has (no upsampling).
pub fn buffer_size(win: &Window, gt: [f64; 6], px_per_unit: f64, max_px: usize) -> (usize, usize) {
    let w = win.cols as f64 * gt[1].abs() * px_per_unit;
    let h = win.rows as f64 * gt[5].abs() * px_per_unit;
    let f = (max_px as f64 / w.max(h)).min(1.0);
    // Down, so the window snapped outwards to whole pixels is never wider than the map.
    let fit = |v: f64, n: usize| ((v * f + 1e-6).floor() as usize).clamp(1, n);
    (fit(w, win.cols), fit(h, win.rows))
}

/// Which bands make the picture: red, green, blue (the same band thrice for grey).
fn colour_bands(ds: &Dataset, path: &Path) -> Result<[usize; 3]> {
    let interp: Vec<ColorInterpretation> = (1..=ds.raster_count())
        .map(|i| {
            ds.rasterband(i)
                .map(|b| b.color_interpretation())
                .unwrap_or(ColorInterpretation::Undefined)
        })
        .collect();
    if interp[0] == ColorInterpretation::PaletteIndex {
        return Err(Error::Ortho {
            path: path.to_path_buf(),
            problem: "band 1 holds palette indices; expand it to RGB first, e.g. `gdal_translate -expand rgb in.tif ortho_rgb.tif`".into(),
        });
    }
    let find = |c: ColorInterpretation| interp.iter().position(|i| *i == c).map(|i| i + 1);
    if let (Some(r), Some(g), Some(b)) = (
        find(ColorInterpretation::RedBand),
        find(ColorInterpretation::GreenBand),
        find(ColorInterpretation::BlueBand),
    ) {
        return Ok([r, g, b]);
    }
    let colour: Vec<usize> = (1..=interp.len())
        .filter(|&i| interp[i - 1] != ColorInterpretation::AlphaBand)
        .collect();
    match colour.as_slice() {
        [] => Err(Error::Ortho {
            path: path.to_path_buf(),
            problem: "no colour or grey band, only alpha".into(),
        }),
        [g] | [g, _] => Ok([*g; 3]),
        [r, g, b, ..] => Ok([*r, *g, *b]),
    }
}

/// Reads the part of the orthomosaic at `path` under the map of `grid` at map size:
/// `px_per_unit` screen pixels per world unit, at most `max_px` on the long side.
///
/// # Errors
/// [`Error::Missing`], [`Error::NotARaster`], [`Error::NoGeoreference`],
/// [`Error::NoCrs`], [`Error::Rotated`], [`Error::CrsMismatch`] (another CRS than the
/// map's), [`Error::Ortho`] (no overlap with the map, a paletted raster),
/// [`Error::RasterRead`].
pub fn read_ortho(path: &Path, grid: &Grid, px_per_unit: f64, max_px: usize) -> Result<OrthoImage> {
    let ds = open_raster(path)?;
    let gt = ds.geo_transform().map_err(|_| Error::NoGeoreference {
        path: path.to_path_buf(),
        what: "no geotransform (where its pixels lie is unknown)".into(),
    })?;
    if gt[2] != 0.0 || gt[4] != 0.0 {
        return Err(Error::Rotated {
            path: path.to_path_buf(),
            geotransform: gt,
        });
    }
    if !(gt[1].is_finite() && gt[5].is_finite() && gt[1] != 0.0 && gt[5] != 0.0) {
        return Err(Error::NoGeoreference {
            path: path.to_path_buf(),
            what: format!("a geotransform with zero or invalid pixel size ({gt:?})"),
        });
    }
    same_crs(path, &ds, &grid.crs_wkt)?;
    let extent = grid.bounds();
    let win = window(gt, ds.raster_size(), extent).ok_or_else(|| Error::Ortho {
        path: path.to_path_buf(),
        problem: format!(
            "does not overlap the map (it covers x {:.2}–{:.2}, y {:.2}–{:.2}; the map x {:.2}–{:.2}, y {:.2}–{:.2}); give the orthomosaic of this site",
            gt[0].min(gt[0] + gt[1] * ds.raster_size().0 as f64),
            gt[0].max(gt[0] + gt[1] * ds.raster_size().0 as f64),
            gt[3].min(gt[3] + gt[5] * ds.raster_size().1 as f64),
            gt[3].max(gt[3] + gt[5] * ds.raster_size().1 as f64),
            extent.0,
            extent.2,
            extent.1,
            extent.3
        ),
    })?;
    let buf = buffer_size(&win, gt, px_per_unit, max_px);
    let bands = colour_bands(&ds, path)?;
    let read_err = |band: usize, e: gdal::errors::GdalError| Error::RasterRead {
        path: path.to_path_buf(),
        band,
        message: e.to_string(),
    };
    let first = ds.rasterband(bands[0]).map_err(|e| read_err(bands[0], e))?;
    let alpha = read_mask(&first, &win, buf).map_err(|e| read_err(bands[0], e))?;
    let mut channels: Vec<Vec<u8>> = Vec::with_capacity(3);
    for (i, &b) in bands.iter().enumerate() {
        if let Some(j) = bands[..i].iter().position(|&p| p == b) {
            channels.push(channels[j].clone());
            continue;
        }
        let band = ds.rasterband(b).map_err(|e| read_err(b, e))?;
        channels.push(read_u8(&band, &win, buf, alpha.as_deref()).map_err(|e| read_err(b, e))?);
    }
    let n = buf.0 * buf.1;
    let mut rgba = Vec::with_capacity(4 * n);
    for i in 0..n {
        rgba.extend([channels[0][i], channels[1][i], channels[2][i]]);
        rgba.push(alpha.as_ref().map_or(255, |a| a[i]));
    }
    let x = |c: usize| gt[0] + c as f64 * gt[1];
    let y = |r: usize| gt[3] + r as f64 * gt[5];
    let (xa, xb) = (x(win.col), x(win.col + win.cols));
    let (ya, yb) = (y(win.row), y(win.row + win.rows));
    Ok(OrthoImage {
        width: buf.0,
        height: buf.1,
        rgba,
        extent: (xa.min(xb), ya.min(yb), xa.max(xb), ya.max(yb)),
    })
}

/// Checks, before any other work, that the orthomosaic at `path` has the CRS `map_wkt`
/// (the detectability raster's or the DSM's).
///
/// # Errors
/// [`Error::Missing`], [`Error::NotARaster`], [`Error::NoCrs`], [`Error::CrsMismatch`].
pub fn check_crs(path: &Path, map_wkt: &str) -> Result<()> {
    same_crs(path, &open_raster(path)?, map_wkt)
}

/// Refuses an orthomosaic without a CRS or in another CRS than the map's.
fn same_crs(path: &Path, ds: &Dataset, map_wkt: &str) -> Result<()> {
    let own = crate::io::raster::raster_crs_wkt(path, ds);
    let Some(mut srs) = SpatialRef::from_wkt(&own)
        .ok()
        .filter(|_| !own.trim().is_empty())
    else {
        return Err(Error::NoCrs {
            path: path.to_path_buf(),
        });
    };
    let mut map = SpatialRef::from_wkt(map_wkt).map_err(|e| Error::Crs {
        what: "the map's CRS".into(),
        message: e.to_string(),
    })?;
    // Compare the CRSs, not how each maps data axes to them.
    srs.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
    map.set_axis_mapping_strategy(AxisMappingStrategy::TraditionalGisOrder);
    if srs == map {
        return Ok(());
    }
    let mut m = map.clone();
    let target = match m.auto_identify_epsg().ok().and_then(|_| m.auth_code().ok()) {
        Some(code) => format!("EPSG:{code}"),
        None => "<the map's CRS: gdalsrsinfo -o wkt detectability.tif>".into(),
    };
    Err(Error::CrsMismatch {
        path: path.to_path_buf(),
        found: srs.name().unwrap_or_else(|| "unnamed".into()),
        expected: map.name().unwrap_or_else(|| "unnamed".into()),
        target,
    })
}

/// The window's validity (0 = no data … 255 = data) at buffer size, from GDAL's mask
/// (alpha band, per-dataset mask or nodata value); `None` when every pixel is valid.
fn read_mask(
    band: &RasterBand,
    win: &Window,
    buf: (usize, usize),
) -> gdal::errors::Result<Option<Vec<u8>>> {
    if band.mask_flags()?.is_all_valid() {
        return Ok(None);
    }
    let mask = band.open_mask_band()?;
    let data = mask
        .read_as::<u8>(
            origin(win),
            (win.cols, win.rows),
            buf,
            Some(ResampleAlg::Average),
        )?
        .into_shape_and_vec()
        .1;
    Ok(Some(data))
}

/// One band of the window at buffer size, as 8-bit: Byte bands as stored, others
/// stretched over the valid pixels (`alpha` > 0).
fn read_u8(
    band: &RasterBand,
    win: &Window,
    buf: (usize, usize),
    alpha: Option<&[u8]>,
) -> gdal::errors::Result<Vec<u8>> {
    let size = (win.cols, win.rows);
    let avg = Some(ResampleAlg::Average);
    if band.band_type() == GdalDataType::UInt8 {
        return Ok(band
            .read_as::<u8>(origin(win), size, buf, avg)?
            .into_shape_and_vec()
            .1);
    }
    let values = band
        .read_as::<f32>(origin(win), size, buf, avg)?
        .into_shape_and_vec()
        .1;
    let valid: Vec<bool> = match alpha {
        Some(a) => a.iter().map(|&v| v > 0).collect(),
        None => vec![true; values.len()],
    };
    Ok(stretch_to_u8(&values, &valid))
}

fn origin(win: &Window) -> (isize, isize) {
    (win.col as isize, win.row as isize)
}

#[cfg(test)]
mod tests {
    use super::*;

    const GT: [f64; 6] = [1000.0, 0.5, 0.0, 2000.0, 0.0, -0.5];

    #[test]
    fn window_snaps_outwards_and_clips() {
        // A 100 × 100 px raster over x 1000–1050, y 1950–2000.
        let w = window(GT, (100, 100), (1010.2, 1960.0, 1020.0, 1990.1)).unwrap();
        // Columns 20.4 → 20 to 40; rows (2000 − 1990.1)/0.5 = 19.8 → 19 to 80.
        assert_eq!(
            w,
            Window {
                col: 20,
                row: 19,
                cols: 20,
                rows: 61
            }
        );
        // Partly off the raster: clipped to it.
        let w = window(GT, (100, 100), (1040.0, 1900.0, 1100.0, 1960.0)).unwrap();
        assert_eq!((w.col, w.cols, w.row, w.rows), (80, 20, 80, 20));
        // Beside it: none.
        assert_eq!(
            window(GT, (100, 100), (1050.0, 1950.0, 1060.0, 2000.0)),
            None
        );
        assert_eq!(
            window(GT, (100, 100), (900.0, 2001.0, 1100.0, 2100.0)),
            None
        );
    }

    #[test]
    fn buffer_is_map_size_capped_and_never_upsampled() {
        let win = Window {
            col: 0,
            row: 0,
            cols: 4000,
            rows: 2000,
        };
        // 2000 m × 1000 m at 0.5 px/m: 1000 × 500 px.
        assert_eq!(buffer_size(&win, GT, 0.5, 1600), (1000, 500));
        // At 2 px/m, 4000 × 2000 px would do, capped to 1600 on the long side.
        assert_eq!(buffer_size(&win, GT, 2.0, 1600), (1600, 800));
        // At 10 px/m the map is finer than the mosaic: its own pixels, capped.
        assert_eq!(buffer_size(&win, GT, 10.0, 8000), (4000, 2000));
        // A window one pixel wider than 1000 map px (snapped outwards) stays at 1000.
        let snapped = Window { cols: 2001, ..win };
        assert_eq!(buffer_size(&snapped, GT, 1.0, 1600).0, 1000);
    }
}
