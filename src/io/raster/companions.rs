//! The files GDAL reads for a raster besides the one named: a VRT mosaic's source
//! tiles, a GeoTIFF's external mask or overviews, an `.aux.xml` with its nodata or
//! scale. A manifest that records only a VRT's few lines of XML would not pin the data
//! it stands for; these files are recorded and hashed beside it.

use std::ffi::CStr;
use std::path::{Path, PathBuf};

use gdal::{Dataset, DatasetOptions, GdalOpenFlags};

/// The files GDAL reads for the raster at `path`, other than `path` itself, each once,
/// in GDAL's order (for a VRT, its sources' order). Empty when `path` is not a raster
/// GDAL opens (a GeoJSON, a CSV, a model file) or its files are not on disk (`/vsi…`).
pub fn companion_files(path: &Path) -> Vec<PathBuf> {
    let options = DatasetOptions {
        open_flags: GdalOpenFlags::GDAL_OF_RASTER | GdalOpenFlags::GDAL_OF_READONLY,
        ..Default::default()
    };
    let Ok(ds) = Dataset::open_ex(path, options) else {
        return Vec::new();
    };
    let mut seen: Vec<PathBuf> = path.canonicalize().into_iter().collect();
    let mut out = Vec::new();
    for name in file_list(&ds) {
        let file = PathBuf::from(name);
        let Ok(canonical) = file.canonicalize() else {
            continue;
        };
        if !seen.contains(&canonical) {
            seen.push(canonical);
            out.push(file);
        }
    }
    // A world file's CRS, which clearsight reads itself (crate::io::raster::raster_crs_wkt).
    if ds.projection().trim().is_empty() {
        out.extend(crate::io::raster::prj_sidecar(path));
    }
    out
}

/// `GDALGetFileList`, which the `gdal` crate does not wrap.
#[allow(unsafe_code)]
fn file_list(ds: &Dataset) -> Vec<String> {
    let mut names = Vec::new();
    // SAFETY: `ds` is an open dataset for the whole call. GDAL returns a NULL-terminated
    // array of NUL-terminated strings that the caller owns (or NULL); each string is
    // copied before the array is freed with CSLDestroy, once.
    unsafe {
        let list = gdal_sys::GDALGetFileList(ds.c_dataset());
        if list.is_null() {
            return names;
        }
        let mut i = 0;
        while !(*list.add(i)).is_null() {
            names.push(CStr::from_ptr(*list.add(i)).to_string_lossy().into_owned());
            i += 1;
        }
        gdal_sys::CSLDestroy(list);
    }
    names
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small Float32 GeoTIFF at `path`.
    fn tiff(path: &Path) {
        let driver = gdal::DriverManager::get_driver_by_name("GTiff").unwrap();
        let mut ds = driver
            .create_with_band_type::<f32, _>(path, 4, 3, 1)
            .unwrap();
        ds.set_geo_transform(&[500000.0, 0.5, 0.0, 5600000.0, 0.0, -0.5])
            .unwrap();
        let mut band = ds.rasterband(1).unwrap();
        let mut buf = gdal::raster::Buffer::new((4, 3), vec![1.0f32; 12]);
        band.write((0, 0), (4, 3), &mut buf).unwrap();
    }

    #[test]
    fn a_vrt_names_its_sources_once_and_a_plain_file_names_none() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.tif"), dir.path().join("b.tif"));
        tiff(&a);
        tiff(&b);
        assert!(companion_files(&a).is_empty());
        // Two tiles side by side, `a` placed twice (as a mosaic may repeat a file).
        let source = |file: &str, x: usize| {
            format!(
                r#"<SimpleSource><SourceFilename relativeToVRT="1">{file}</SourceFilename><SourceBand>1</SourceBand><SrcRect xOff="0" yOff="0" xSize="4" ySize="3"/><DstRect xOff="{x}" yOff="0" xSize="4" ySize="3"/></SimpleSource>"#
            )
        };
        let vrt = dir.path().join("m.vrt");
        std::fs::write(
            &vrt,
            format!(
                r#"<VRTDataset rasterXSize="12" rasterYSize="3"><GeoTransform>500000, 0.5, 0, 5600000, 0, -0.5</GeoTransform><VRTRasterBand dataType="Float32" band="1">{}{}{}</VRTRasterBand></VRTDataset>"#,
                source("a.tif", 0),
                source("b.tif", 4),
                source("a.tif", 8)
            ),
        )
        .unwrap();
        let got: Vec<PathBuf> = companion_files(&vrt)
            .iter()
            .map(|p| p.canonicalize().unwrap())
            .collect();
        assert_eq!(
            got,
            vec![a.canonicalize().unwrap(), b.canonicalize().unwrap()]
        );
    }

    #[test]
    fn what_gdal_cannot_open_as_a_raster_has_no_companions() {
        let dir = tempfile::tempdir().unwrap();
        let json = dir.path().join("d.geojson");
        std::fs::write(&json, r#"{"type":"FeatureCollection","features":[]}"#).unwrap();
        assert!(companion_files(&json).is_empty());
        assert!(companion_files(&dir.path().join("missing.tif")).is_empty());
    }
}
