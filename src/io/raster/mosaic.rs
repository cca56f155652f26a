//! Reading a window of a VRT mosaic of Float32 GeoTIFFs straight from its sources,
//! block by block, past GDAL's VRT layer and its block cache.
//!
//! A survey's DSM often comes as tiles and a VRT that lays them side by side
//! (`gdalbuildvrt`). Through `RasterIO`, every source block GDAL decodes lands in its
//! block cache and is copied out of it; the cache must hold a row of blocks across a
//! strip, or blocks that straddle two reads are decoded twice. [`MosaicReads`] reads a
//! mosaic that only places sources (each source's pixels copied one to one, a
//! `SimpleSource`, or a `ComplexSource` whose only option is `NODATA`) by reading the
//! sources' own blocks ([`crate::io::raster::blocks::read_blocks`]), and tells the strip
//! pipeline where those blocks begin ([`MosaicReads::row_starts`],
//! [`MosaicReads::col_starts`]), so that its reads are whole source blocks, each
//! decoded once per strip. The values are those `RasterIO` gives: what no source
//! covers is the VRT's nodata (0 without one); sources are laid in the VRT's order, a
//! later one over an earlier one, and a `ComplexSource`'s `NODATA` pixels leave what is
//! under them. Any other VRT is read through GDAL as before ([`MosaicReads::of`]
//! returns `None`).

use std::path::{Path, PathBuf};

use gdal::errors::GdalError;
use gdal::{Dataset, Metadata};

use crate::io::raster::blocks::{
    copy_marked, f32_nodata, fits, marked, noted, read_blocks, refused,
};

/// Source files a reader keeps open at most; the least recently read is closed first.
/// An open GeoTIFF keeps the largest compressed block it read (about a megabyte for
/// 512² Float32 blocks of a rough DSM), and a reader's part of a batch lies on two or
/// three tiles at a time: on a mosaic of 100 tiles of 1000², 16 open files a reader
/// held 12 MB more than 4, for the same decoding time.
const MAX_OPEN: usize = 6;

/// One source of the mosaic: a rectangle of a file's band, placed one to one.
#[derive(Debug, Clone)]
struct Source {
    /// Index into [`MosaicReads::files`].
    file: usize,
    /// Top-left pixel of the source rectangle in the file (column, row).
    src: (usize, usize),
    /// Where that pixel lands in the mosaic (column, row).
    dst: (i64, i64),
    /// Columns and rows of the rectangle.
    len: (usize, usize),
    /// A `ComplexSource`'s `NODATA`: its pixels equal to it leave what is under them.
    transparent: Option<f64>,
}

/// A file sources read from, with its handle while open.
#[derive(Debug)]
struct File {
    path: PathBuf,
    band: usize,
    /// Block size and raster size, (columns, rows).
    block: (usize, usize),
    size: (usize, usize),
    open: Option<Dataset>,
    last_read: u64,
}

/// A VRT mosaic of Float32 GeoTIFFs read from its sources (see the module docs).
#[derive(Debug)]
pub struct MosaicReads {
    size: (usize, usize),
    /// The VRT band's nodata value.
    nodata: Option<f64>,
    sources: Vec<Source>,
    files: Vec<File>,
    /// One block of any file.
    buf: Vec<f32>,
    reads: u64,
}

/// An error of one source file, named.
fn in_file(path: &Path, e: GdalError) -> GdalError {
    noted(e, format_args!("(source {})", path.display()))
}

impl MosaicReads {
    /// The mosaic reads of band `band` (1-based) of `ds`, opened from `path`, when it is
    /// a VRT these reads give `RasterIO`'s values for: a plain `VRTRasterBand` of
    /// Float32 without scale, offset or mask of its own, whose sources all place a
    /// Float32 GeoTIFF band's pixels one to one. `None` for any other dataset, and
    /// when a source file does not open as such: GDAL reads it, and reports it.
    pub fn of(ds: &Dataset, path: &Path, band: usize) -> Option<Self> {
        if ds.driver().short_name() != "VRT" {
            return None;
        }
        let xml = ds.metadata_domain("xml:VRT")?.join("\n");
        // GDAL resolves relative sources from the VRT file itself, a link followed.
        let real = std::fs::canonicalize(path).ok()?;
        let placed = placements(&xml, band, real.parent()?)?;
        let mut files: Vec<File> = Vec::new();
        let mut index = std::collections::HashMap::new();
        let mut sources = Vec::with_capacity(placed.len());
        for (source, file) in placed {
            let i = match index.get(&file) {
                Some(&i) => i,
                None => {
                    files.push(check_file(file.0.clone(), file.1)?);
                    index.insert(file, files.len() - 1);
                    files.len() - 1
                }
            };
            let size = files[i].size;
            if source.src.0 + source.len.0 > size.0 || source.src.1 + source.len.1 > size.1 {
                return None;
            }
            sources.push(Source { file: i, ..source });
        }
        Some(MosaicReads {
            size: ds.raster_size(),
            nodata: ds.rasterband(band).ok()?.no_data_value(),
            sources,
            files,
            buf: Vec::new(),
            reads: 0,
        })
    }

    /// The same reads through handles of their own (opened as they are needed).
    pub fn fresh(&self) -> Self {
        MosaicReads {
            size: self.size,
            nodata: self.nodata,
            sources: self.sources.clone(),
            files: self
                .files
                .iter()
                .map(|f| File {
                    path: f.path.clone(),
                    band: f.band,
                    block: f.block,
                    size: f.size,
                    open: None,
                    last_read: 0,
                })
                .collect(),
            buf: Vec::new(),
            reads: 0,
        }
    }

    /// Where the sources' blocks begin down the mosaic, sorted, from row 0: a read
    /// between two of them decodes each block once.
    pub fn row_starts(&self) -> Vec<usize> {
        self.starts(self.size.1, |s| (s.src.1, s.dst.1, s.len.1), |f| f.block.1)
    }

    /// Where the sources' blocks begin across the mosaic, sorted, from column 0.
    pub fn col_starts(&self) -> Vec<usize> {
        self.starts(self.size.0, |s| (s.src.0, s.dst.0, s.len.0), |f| f.block.0)
    }

    fn starts(
        &self,
        end: usize,
        along: impl Fn(&Source) -> (usize, i64, usize),
        block: impl Fn(&File) -> usize,
    ) -> Vec<usize> {
        let mut starts = vec![0];
        for s in &self.sources {
            let (src, dst, len) = along(s);
            let b = block(&self.files[s.file]).max(1);
            let first = src.div_ceil(b) * b;
            let edges = [src, src + len]
                .into_iter()
                .chain((first..src + len).step_by(b));
            starts.extend(edges.filter_map(|e| {
                let at = dst + e as i64 - src as i64;
                (at > 0 && (at as usize) < end).then_some(at as usize)
            }));
        }
        starts.sort_unstable();
        starts.dedup();
        starts
    }

    /// Reads rows `rows` and columns `cols` (half-open) of the mosaic into `out`
    /// (row-major, `cols.1 - cols.0` wide), with NaN for non-finite values and for the
    /// VRT's nodata.
    ///
    /// # Errors
    /// GDAL's, naming the source file and block, when a source cannot be opened or read.
    pub fn read(
        &mut self,
        rows: (usize, usize),
        cols: (usize, usize),
        out: &mut [f32],
    ) -> Result<(), GdalError> {
        let w = cols.1 - cols.0;
        assert!(
            cols.1 <= self.size.0 && rows.1 <= self.size.1 && out.len() == w * (rows.1 - rows.0),
            "window within the mosaic and a buffer of its size"
        );
        let n = f32_nodata(self.nodata).unwrap_or(f32::NAN);
        // What no source covers: the VRT's nodata, or 0 without one, as GDAL fills it.
        out.fill(marked(self.nodata.map_or(0.0, |v| v as f32), n));
        for i in 0..self.sources.len() {
            let s = &self.sources[i];
            let lo = |dst: i64, win: usize| (win as i64).max(dst);
            let hi = |dst: i64, len: usize, win: usize| (win as i64).min(dst + len as i64);
            let (r0, r1) = (lo(s.dst.1, rows.0), hi(s.dst.1, s.len.1, rows.1));
            let (c0, c1) = (lo(s.dst.0, cols.0), hi(s.dst.0, s.len.0, cols.1));
            if r0 >= r1 || c0 >= c1 {
                continue;
            }
            // In the source file's pixels.
            let at = |v: i64, dst: i64, src: usize| (v - dst + src as i64) as usize;
            let srows = (at(r0, s.dst.1, s.src.1), at(r1, s.dst.1, s.src.1));
            let scols = (at(c0, s.dst.0, s.src.0), at(c1, s.dst.0, s.src.0));
            let offset = (r0 as usize - rows.0) * w + (c0 as usize - cols.0);
            let (transparent, file) = (s.transparent, s.file);
            let shape = (self.files[file].block, self.files[file].size);
            self.reads += 1;
            let copy = |src: &[f32], dst: &mut [f32]| match transparent {
                None => copy_marked(src, dst, n),
                Some(t) => {
                    for (d, &v) in dst.iter_mut().zip(src) {
                        if !is_transparent(v, t) {
                            *d = marked(v, n);
                        }
                    }
                }
            };
            let read = open_band(&mut self.files, file, self.reads).and_then(|band| {
                read_blocks(
                    &band,
                    shape,
                    (srows, scols),
                    &mut self.buf,
                    (&mut out[offset..], w),
                    copy,
                )
            });
            read.map_err(|e| in_file(&self.files[file].path, e))?;
        }
        Ok(())
    }
}

/// File `i`'s band, opening the file (and closing the least recently read one when
/// [`MAX_OPEN`] are open).
fn open_band(
    files: &mut [File],
    i: usize,
    now: u64,
) -> Result<gdal::raster::RasterBand<'_>, GdalError> {
    if files[i].open.is_none() {
        let open = files.iter().filter(|f| f.open.is_some()).count();
        if open >= MAX_OPEN {
            if let Some(oldest) = files
                .iter_mut()
                .filter(|f| f.open.is_some())
                .min_by_key(|f| f.last_read)
            {
                oldest.open = None;
            }
        }
        let ds = Dataset::open(&files[i].path).map_err(|e| {
            let cause = match e {
                GdalError::CplError { msg, .. } if !msg.is_empty() => format!(" ({msg})"),
                _ => String::new(),
            };
            refused(format!("the mosaic's source cannot be opened{cause}: was it moved, deleted or damaged since the mosaic was opened?"))
        })?;
        files[i].open = Some(ds);
    }
    let f = &mut files[i];
    f.last_read = now;
    f.open.as_ref().expect("opened above").rasterband(f.band)
}

/// Whether a `ComplexSource` leaves a pixel of value `v` transparent for its `NODATA`
/// `t`: NaN for NaN, and otherwise GDAL's float comparison (`ARE_REAL_EQUAL`: equal,
/// or within two float epsilons of their sum).
fn is_transparent(v: f32, t: f64) -> bool {
    if t.is_nan() {
        return v.is_nan();
    }
    // GDAL compares only a `NODATA` a float can hold (an infinity can).
    if t.is_finite() && t.abs() > f64::from(f32::MAX) {
        return false;
    }
    let t = t as f32;
    v == t || (v - t).abs() < f32::EPSILON * (v + t).abs() * 2.0
}

/// A number as the VRT writes it (`nan` and `inf` included).
fn parse_number(text: &str) -> Option<f64> {
    let t = text.trim();
    match t.to_ascii_lowercase().as_str() {
        "nan" | "-nan" => Some(f64::NAN),
        _ => t.parse().ok(),
    }
}

/// An integer attribute written as a number (`"512"` or `"512.0"`).
fn integer(node: roxmltree::Node, name: &str) -> Option<i64> {
    let v: f64 = node.attribute(name)?.trim().parse().ok()?;
    (v.fract() == 0.0 && v.abs() < 1e15).then_some(v as i64)
}

/// The sources of band `band` (1-based) of a VRT's XML, in order, each with its file
/// (path, band; relative paths from `base`), when the VRT only places pixels: a plain
/// Float32 `VRTRasterBand` whose every source places a rectangle one to one (see
/// [`source`]), and nothing else in the dataset or the band that changes values
/// (masks, scaling, colour tables, pixel functions, warping). `None` otherwise.
fn placements(xml: &str, band: usize, base: &Path) -> Option<Vec<(Source, (PathBuf, usize))>> {
    const DATASET_KEEPS: [&str; 5] = [
        "SRS",
        "GeoTransform",
        "Metadata",
        "VRTRasterBand",
        "OverviewList",
    ];
    const BAND_KEEPS: [&str; 9] = [
        "NoDataValue",
        "ColorInterp",
        "Description",
        "Metadata",
        "UnitType",
        "Histograms",
        "Overview",
        "SimpleSource",
        "ComplexSource",
    ];
    let doc = roxmltree::Document::parse(xml).ok()?;
    let root = doc.root_element();
    fn elements<'a, 'i>(n: roxmltree::Node<'a, 'i>) -> Vec<roxmltree::Node<'a, 'i>> {
        n.children().filter(|c| c.is_element()).collect()
    }
    if !root.has_tag_name("VRTDataset")
        || root.attribute("subClass").is_some()
        || !elements(root)
            .iter()
            .all(|n| DATASET_KEEPS.contains(&n.tag_name().name()))
    {
        return None;
    }
    let vrt_band = elements(root)
        .into_iter()
        .filter(|n| n.has_tag_name("VRTRasterBand"))
        .nth(band.checked_sub(1)?)?;
    if vrt_band.attribute("subClass").is_some()
        || vrt_band.attribute("dataType") != Some("Float32")
        || vrt_band
            .attribute("band")
            .is_some_and(|b| b != band.to_string())
    {
        return None;
    }
    let mut sources = Vec::new();
    for node in elements(vrt_band) {
        let tag = node.tag_name().name();
        if !BAND_KEEPS.contains(&tag) {
            return None;
        }
        if tag == "SimpleSource" || tag == "ComplexSource" {
            sources.push(source(node, tag == "ComplexSource", base)?);
        }
    }
    Some(sources)
}

/// A source element's placement and its file (path, band), when it places pixels
/// one to one and has no option but a `ComplexSource`'s `NODATA`.
fn source(node: roxmltree::Node, complex: bool, base: &Path) -> Option<(Source, (PathBuf, usize))> {
    let mut keeps = vec![
        "SourceFilename",
        "SourceBand",
        "SourceProperties",
        "SrcRect",
        "DstRect",
    ];
    if complex {
        keeps.push("NODATA");
    }
    let child = |name: &str| node.children().find(|n| n.has_tag_name(name));
    if !node
        .children()
        .filter(|n| n.is_element())
        .all(|n| keeps.contains(&n.tag_name().name()))
    {
        return None;
    }
    let name = child("SourceFilename")?;
    // As GDAL takes it: spaces around the name are part of it.
    let file = PathBuf::from(name.text()?);
    let file = if name.attribute("relativeToVRT") == Some("1") {
        base.join(file)
    } else {
        file
    };
    let band = match child("SourceBand") {
        Some(b) => b.text()?.trim().parse().ok()?,
        None => 1,
    };
    let (src, dst) = (child("SrcRect")?, child("DstRect")?);
    let rect = |n| {
        Some([
            integer(n, "xOff")?,
            integer(n, "yOff")?,
            integer(n, "xSize")?,
            integer(n, "ySize")?,
        ])
    };
    let (s, d) = (rect(src)?, rect(dst)?);
    if s[2] != d[2] || s[3] != d[3] || s[0] < 0 || s[1] < 0 || s[2] <= 0 || s[3] <= 0 {
        return None;
    }
    let transparent = match child("NODATA") {
        Some(n) => Some(parse_number(n.text()?)?),
        None => None,
    };
    Some((
        Source {
            file: 0,
            src: (s[0] as usize, s[1] as usize),
            dst: (d[0], d[1]),
            len: (s[2] as usize, s[3] as usize),
            transparent,
        },
        (file, band),
    ))
}

/// A source file, when its band is a Float32 GeoTIFF band without scale or offset.
fn check_file(path: PathBuf, band: usize) -> Option<File> {
    let ds = Dataset::open(&path).ok()?;
    if ds.driver().short_name() != "GTiff" {
        return None;
    }
    let b = ds.rasterband(band).ok()?;
    if b.band_type() != gdal::raster::GdalDataType::Float32
        || b.scale().is_some_and(|s| s != 1.0)
        || b.offset().is_some_and(|o| o != 0.0)
    {
        return None;
    }
    let block = b.block_size();
    if !fits(block) {
        return None;
    }
    Some(File {
        path,
        band,
        block: (block.0.max(1), block.1.max(1)),
        size: ds.raster_size(),
        open: None,
        last_read: 0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A VRT of `bands` (each a band's inner XML), as `gdalbuildvrt` writes them.
    fn vrt(dataset_extra: &str, bands: &[&str]) -> String {
        let bands: String = bands
            .iter()
            .enumerate()
            .map(|(i, b)| {
                format!(
                    "<VRTRasterBand dataType=\"Float32\" band=\"{}\">{b}</VRTRasterBand>",
                    i + 1
                )
            })
            .collect();
        format!(
            "<VRTDataset rasterXSize=\"100\" rasterYSize=\"80\"><SRS>x</SRS>{dataset_extra}{bands}</VRTDataset>"
        )
    }

    fn complex(file: &str, rel: u8, src: &str, dst: &str, extra: &str) -> String {
        format!(
            "<ComplexSource><SourceFilename relativeToVRT=\"{rel}\">{file}</SourceFilename>\
             <SourceBand>1</SourceBand>\
             <SourceProperties RasterXSize=\"50\" RasterYSize=\"50\" DataType=\"Float32\" BlockXSize=\"16\" BlockYSize=\"16\"/>\
             <SrcRect {src}/><DstRect {dst}/>{extra}</ComplexSource>"
        )
    }

    const RECT: &str = "xOff=\"0\" yOff=\"0\" xSize=\"50\" ySize=\"50\"";

    #[test]
    fn a_gdalbuildvrt_mosaic_is_its_placements() {
        let band = format!(
            "<NoDataValue>-9999</NoDataValue><ColorInterp>Gray</ColorInterp>{}{}",
            complex("a.tif", 1, RECT, RECT, "<NODATA>-9999</NODATA>"),
            complex(
                "/data/b.tif",
                0,
                "xOff=\"2\" yOff=\"3\" xSize=\"40.0\" ySize=\"30\"",
                "xOff=\"-5\" yOff=\"60\" xSize=\"40\" ySize=\"30\"",
                "<NODATA>nan</NODATA>"
            )
        );
        let p = placements(&vrt("", &[&band]), 1, Path::new("/site")).unwrap();
        assert_eq!(p.len(), 2);
        let (a, (a_path, a_band)) = &p[0];
        assert_eq!((a_path.as_path(), *a_band), (Path::new("/site/a.tif"), 1));
        assert_eq!(
            (a.src, a.dst, a.len, a.transparent),
            ((0, 0), (0, 0), (50, 50), Some(-9999.0))
        );
        let (b, (b_path, _)) = &p[1];
        assert_eq!(b_path, Path::new("/data/b.tif"));
        assert_eq!((b.src, b.dst, b.len), ((2, 3), (-5, 60), (40, 30)));
        assert!(b.transparent.is_some_and(f64::is_nan));
    }

    #[test]
    fn anything_but_placing_pixels_is_left_to_gdal() {
        let ok = complex("a.tif", 1, RECT, RECT, "");
        assert!(placements(&vrt("", &[&ok]), 1, Path::new("")).is_some());
        let with = |extra: &str| vrt("", &[&complex("a.tif", 1, RECT, RECT, extra)]);
        let placed_at = |dst: &str| vrt("", &[&complex("a.tif", 1, RECT, dst, "")]);
        let refused = [
            // Scaling, a lookup table, a mask used, another size, a fractional offset,
            // no rectangles.
            with("<ScaleRatio>2</ScaleRatio>"),
            with("<LUT>0:0,1:2</LUT>"),
            with("<UseMaskBand>true</UseMaskBand>"),
            placed_at("xOff=\"0\" yOff=\"0\" xSize=\"100\" ySize=\"100\""),
            placed_at("xOff=\"0.5\" yOff=\"0\" xSize=\"50\" ySize=\"50\""),
            vrt("", &[&ok.replace(&format!("<SrcRect {RECT}/>"), "")]),
            // A mask band, a band that computes or scales, another type.
            vrt("<MaskBand/>", &[&ok]),
            vrt("", &[&format!("<Scale>2</Scale>{ok}")]),
            vrt(
                "",
                &[&format!("<PixelFunctionType>sum</PixelFunctionType>{ok}")],
            ),
            vrt("", &[&ok]).replace("band=\"1\"", "band=\"1\" subClass=\"VRTDerivedRasterBand\""),
            vrt("", &[&ok]).replace("Float32\" band", "Int16\" band"),
            vrt("", &[&ok]).replace("<VRTDataset ", "<VRTDataset subClass=\"VRTWarpedDataset\" "),
            "<VRTDataset".to_string(),
        ];
        for xml in refused {
            assert!(placements(&xml, 1, Path::new("")).is_none(), "{xml}");
        }
        // The band asked for: the second has a source, a third does not exist.
        let two = vrt("", &[&ok, &complex("b.tif", 1, RECT, RECT, "")]);
        let second = placements(&two, 2, Path::new("")).unwrap();
        assert_eq!(second[0].1 .0, Path::new("b.tif"));
        assert!(placements(&two, 3, Path::new("")).is_none());
        assert!(placements(&two, 0, Path::new("")).is_none());
    }

    #[test]
    fn nodata_comparison_is_gdals() {
        assert!(is_transparent(-9999.0, -9999.0));
        // Within two float epsilons of the sum (about 4.8 mm at -9999).
        assert!(is_transparent(-9999.004, -9999.0));
        assert!(!is_transparent(-9999.01, -9999.0));
        assert!(is_transparent(f32::NAN, f64::NAN));
        assert!(!is_transparent(1.0, f64::NAN));
        assert!(!is_transparent(f32::NAN, -9999.0));
        assert!(is_transparent(0.0, 0.0) && !is_transparent(1e-30, 0.0));
        // A NODATA no float can hold matches nothing, not the infinities it rounds to.
        assert!(!is_transparent(f32::INFINITY, 1e39) && !is_transparent(f32::MAX, 1e39));
        assert!(is_transparent(f32::INFINITY, f64::INFINITY));
    }
}
