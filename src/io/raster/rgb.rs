//! Writing RGB imagery: a streamed, JPEG-compressed RGB GeoTIFF (an orthomosaic), and
//! image tiles as a UAV pipeline hands them to a detector (JPEG with a world file and
//! a GDAL `.aux.xml` holding the CRS). Every file is staged and committed by the caller.

use std::path::Path;

use gdal::cpl::CslStringList;
use gdal::raster::Buffer;
use gdal::{Dataset, DriverManager};

use crate::error::{Error, Result};
use crate::geometry::grid::Grid;
use crate::io::atomic::{stage, PendingFile};

/// A 3-band Byte GeoTIFF being written strip by strip (tiled 256², JPEG-compressed in
/// YCbCr, as photogrammetry suites export orthomosaics).
pub struct RgbTiffWriter {
    ds: Dataset,
    pending: PendingFile,
    width: usize,
}

fn werr(path: &Path) -> impl Fn(gdal::errors::GdalError) -> Error + '_ {
    move |e| Error::Write {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

impl RgbTiffWriter {
    /// Creates the file (at a temporary path until committed).
    ///
    /// # Errors
    /// [`Error::Write`] when GDAL cannot create it.
    pub fn create(target: &Path, grid: &Grid) -> Result<Self> {
        let pending = PendingFile::new(target)?;
        let e = werr(target);
        let driver = DriverManager::get_driver_by_name("GTiff").map_err(&e)?;
        let mut opts = CslStringList::new();
        for (k, v) in [
            ("TILED", "YES"),
            ("BLOCKXSIZE", "256"),
            ("BLOCKYSIZE", "256"),
            ("COMPRESS", "JPEG"),
            ("PHOTOMETRIC", "YCBCR"),
            ("JPEG_QUALITY", "85"),
            ("BIGTIFF", "IF_SAFER"),
        ] {
            opts.set_name_value(k, v).map_err(&e)?;
        }
        let mut ds = driver
            .create_with_band_type_with_options::<u8, _>(
                pending.path(),
                grid.width,
                grid.height,
                3,
                &opts,
            )
            .map_err(&e)?;
        ds.set_geo_transform(&grid.geotransform).map_err(&e)?;
        ds.set_projection(&grid.crs_wkt).map_err(&e)?;
        Ok(RgbTiffWriter {
            ds,
            pending,
            width: grid.width,
        })
    }

    /// Writes whole rows from `row0`: `rgb` interleaved, 3 bytes per pixel.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn write_rows(&mut self, row0: usize, rgb: &[u8]) -> Result<()> {
        let target = self.pending.target().to_path_buf();
        let e = werr(&target);
        let rows = rgb.len() / (3 * self.width);
        for band in 0..3 {
            let plane: Vec<u8> = rgb.iter().skip(band).step_by(3).copied().collect();
            let mut buf = Buffer::new((self.width, rows), plane);
            self.ds
                .rasterband(band + 1)
                .map_err(&e)?
                .write((0, row0 as isize), (self.width, rows), &mut buf)
                .map_err(&e)?;
        }
        Ok(())
    }

    /// Flushes and closes the file, leaving it at its temporary path to be committed.
    ///
    /// # Errors
    /// [`Error::Write`].
    pub fn close(self) -> Result<PendingFile> {
        let target = self.pending.target().to_path_buf();
        self.ds.close().map_err(werr(&target))?;
        Ok(self.pending)
    }
}

/// An ESRI world file: pixel size, rotations, and the centre of the top-left pixel.
pub fn world_file_text(gt: &[f64; 6]) -> String {
    format!(
        "{}\n{}\n{}\n{}\n{}\n{}\n",
        gt[1],
        gt[4],
        gt[2],
        gt[5],
        gt[0] + 0.5 * gt[1] + 0.5 * gt[2],
        gt[3] + 0.5 * gt[4] + 0.5 * gt[5]
    )
}

/// A GDAL PAM `.aux.xml` that gives an image its CRS.
pub fn pam_srs_xml(wkt: &str) -> String {
    let esc = wkt
        .replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;");
    format!("<PAMDataset>\n  <SRS dataAxisToSRSAxisMapping=\"1,2\">{esc}</SRS>\n</PAMDataset>\n")
}

/// Stages an image tile: `target` (a `.jpg`) from interleaved RGB rows, its world file
/// (`.jgw`) and its `.jpg.aux.xml` with the CRS.
///
/// # Errors
/// [`Error::Write`].
pub fn stage_jpeg_tile(
    target: &Path,
    rgb: Vec<u8>,
    (width, height): (usize, usize),
    geotransform: &[f64; 6],
    crs_wkt: &str,
) -> Result<Vec<PendingFile>> {
    let img = image::RgbImage::from_raw(width as u32, height as u32, rgb).ok_or_else(|| {
        Error::Write {
            path: target.to_path_buf(),
            message: "tile buffer does not match its size".into(),
        }
    })?;
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 88)
        .encode_image(&img)
        .map_err(|e| Error::Write {
            path: target.to_path_buf(),
            message: e.to_string(),
        })?;
    let world = target.with_extension("jgw");
    let aux = std::path::PathBuf::from(format!("{}.aux.xml", target.display()));
    Ok(vec![
        stage(target, &jpeg)?,
        stage(&world, world_file_text(geotransform).as_bytes())?,
        stage(&aux, pam_srs_xml(crs_wkt).as_bytes())?,
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_world_file_names_the_top_left_pixel_centre() {
        let t = world_file_text(&[1000.0, 0.02, 0.0, 2000.0, 0.0, -0.02]);
        let v: Vec<f64> = t.lines().map(|l| l.parse().unwrap()).collect();
        let want = [0.02, 0.0, 0.0, -0.02, 1000.01, 1999.99];
        assert_eq!(v.len(), 6);
        for (a, b) in v.iter().zip(want) {
            assert!((a - b).abs() < 1e-9, "{v:?}");
        }
        assert!(pam_srs_xml("A[\"x\"]").contains("A[&quot;x&quot;]"));
    }
}
