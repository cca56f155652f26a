//! Reading a window of a Float32 GeoTIFF band block by block, straight from the
//! driver into a buffer of the reader's own, without GDAL's block cache.
//!
//! Through `RasterIO`, every block GDAL decodes lands in its block cache, in memory
//! freshly allocated until the cache is full (a page fault and a zeroing per page), and
//! is then copied to the caller. The strip pipeline reads each storage block of a tiled
//! or striped GeoTIFF exactly once per strip (its batches are whole blocks), so the
//! cache only costs there. [`BlockReads`] asks the driver for each block
//! (`GDALReadBlock`, which does not go through the cache) into one buffer it keeps, and
//! copies the window's part of it out while it marks nodata: the same values as
//! `RasterIO` gives, read once into memory already in the CPU's caches.
//!
//! The nodata rule both paths apply to Float32 values ([`f32_nodata`], [`mark_nodata`])
//! is here too.

use gdal::errors::GdalError;
use gdal::raster::RasterBand;

/// The largest block, in pixels, read block by block (16 MB of Float32): a file stored
/// in larger blocks (a compressed GeoTIFF in one strip) is read through `RasterIO`, so
/// that a reader never holds a block of the raster's size.
pub const MAX_BLOCK_PX: usize = 1 << 22;

/// Whether blocks of `block` (columns, rows) are read block by block: no larger than
/// [`MAX_BLOCK_PX`].
pub fn fits(block: (usize, usize)) -> bool {
    block.0.max(1) * block.1.max(1) <= MAX_BLOCK_PX
}

/// One reader's block buffer and its band's block size.
#[derive(Debug)]
pub struct BlockReads {
    block: (usize, usize),
    size: (usize, usize),
    buf: Vec<f32>,
}

impl BlockReads {
    /// For a band of `size` (columns, rows) stored in blocks of `block` (columns, rows).
    pub fn new(block: (usize, usize), size: (usize, usize)) -> Self {
        BlockReads {
            block: (block.0.max(1), block.1.max(1)),
            size,
            buf: Vec::new(),
        }
    }

    /// Reads rows `rows` and columns `cols` (half-open) of `band`, a Float32 band, into
    /// `out` (row-major, `cols.1 - cols.0` wide), with NaN for non-finite values and
    /// for `nodata`.
    ///
    /// # Errors
    /// GDAL's, when a block cannot be read.
    pub fn read(
        &mut self,
        band: &RasterBand,
        rows: (usize, usize),
        cols: (usize, usize),
        nodata: Option<f64>,
        out: &mut [f32],
    ) -> Result<(), GdalError> {
        let w = cols.1 - cols.0;
        assert!(
            out.len() == w * (rows.1 - rows.0),
            "a buffer of the window's size"
        );
        let n = f32_nodata(nodata).unwrap_or(f32::NAN);
        read_blocks(
            band,
            (self.block, self.size),
            (rows, cols),
            &mut self.buf,
            (out, w),
            |src, dst| copy_marked(src, dst, n),
        )
    }
}

/// Reads rows `rows` and columns `cols` (half-open) of `band`, a Float32 band of `size`
/// (columns, rows) stored in blocks of `block` (columns, rows), block by block into
/// `buf`, and hands each block's part of each row to `copy` with where it goes in
/// `out`: pixel (row `r`, column `c`) is `out.0[(r - rows.0) * out.1 + c - cols.0]`.
///
/// # Errors
/// GDAL's, when a block cannot be read, naming the block.
pub fn read_blocks(
    band: &RasterBand,
    (block, size): ((usize, usize), (usize, usize)),
    (rows, cols): ((usize, usize), (usize, usize)),
    buf: &mut Vec<f32>,
    (out, stride): (&mut [f32], usize),
    mut copy: impl FnMut(&[f32], &mut [f32]),
) -> Result<(), GdalError> {
    let (bw, bh) = (block.0.max(1), block.1.max(1));
    assert!(
        cols.1 <= size.0
            && rows.1 <= size.1
            && (rows.1 <= rows.0
                || cols.1 <= cols.0
                || (rows.1 - rows.0 - 1) * stride + cols.1 - cols.0 <= out.len()),
        "window within the band and a buffer that holds it"
    );
    if cols.1 <= cols.0 || rows.1 <= rows.0 {
        return Ok(());
    }
    buf.resize(bw * bh, 0.0);
    for by in rows.0 / bh..=(rows.1 - 1) / bh {
        for bx in cols.0 / bw..=(cols.1 - 1) / bw {
            read_block(band, (bx, by), (bw, bh), buf).map_err(|e| {
                noted(
                    e,
                    format_args!(
                        "in the block of rows {}..{}, columns {}..{}",
                        by * bh,
                        ((by + 1) * bh).min(size.1),
                        bx * bw,
                        ((bx + 1) * bw).min(size.0)
                    ),
                )
            })?;
            let (r0, r1) = (rows.0.max(by * bh), rows.1.min((by + 1) * bh));
            let (c0, c1) = (cols.0.max(bx * bw), cols.1.min((bx + 1) * bw));
            for r in r0..r1 {
                let src = &buf[(r - by * bh) * bw + (c0 - bx * bw)..][..c1 - c0];
                let dst = &mut out[(r - rows.0) * stride + (c0 - cols.0)..][..c1 - c0];
                copy(src, dst);
            }
        }
    }
    Ok(())
}

/// The value a Float32 pixel equals exactly when it is `nodata`: `v as f64 == n` holds
/// for an `f32` `v` only when `n` is itself an `f32`; `None` when no pixel can be.
pub fn f32_nodata(nodata: Option<f64>) -> Option<f32> {
    nodata
        .filter(|&n| f64::from(n as f32) == n)
        .map(|n| n as f32)
}

/// `v`, or NaN when it is not finite or is `nodata` (NaN for none: nothing equals it).
#[inline(always)]
pub fn marked(v: f32, nodata: f32) -> f32 {
    if v.is_finite() && v != nodata {
        v
    } else {
        f32::NAN
    }
}

/// Copies `src` to `dst` as [`marked`] with `nodata` leaves each value.
#[inline]
pub fn copy_marked(src: &[f32], dst: &mut [f32], nodata: f32) {
    for (d, &v) in dst.iter_mut().zip(src) {
        *d = marked(v, nodata);
    }
}

/// `e` with `note` after its message, as GDAL's failure it stays (another kind of
/// error becomes one, with its text).
pub(super) fn noted(e: GdalError, note: impl std::fmt::Display) -> GdalError {
    let (class, number, msg) = match e {
        GdalError::CplError { class, number, msg } => (class, number, msg),
        other => (gdal_sys::CPLErr::CE_Failure, 1, other.to_string()),
    };
    GdalError::CplError {
        class,
        number,
        msg: format!("{} {note}", msg.trim_end_matches('.')),
    }
}

/// NaN in place of every non-finite value and every `nodata` ([`f32_nodata`]).
pub fn mark_nodata(values: &mut [f32], nodata: Option<f32>) {
    let n = nodata.unwrap_or(f32::NAN);
    for v in values {
        *v = marked(*v, n);
    }
}

/// `GDALReadBlock`, which the `gdal` crate wraps only into a buffer of its own making,
/// into `buf`, one whole `block` (columns, rows) of the band's Float32 values.
#[allow(unsafe_code)]
fn read_block(
    band: &RasterBand,
    at: (usize, usize),
    block: (usize, usize),
    buf: &mut [f32],
) -> Result<(), GdalError> {
    // What GDALReadBlock writes is one block of the band's own type and size: refuse
    // anything else rather than let it write past the buffer or be read with the wrong
    // stride (a file replaced while it was read).
    let (w, h) = band.block_size();
    if (w, h) != block
        || buf.len() < w * h
        || band.band_type() != gdal::raster::GdalDataType::Float32
    {
        return Err(refused(format!(
            "the band is no longer Float32 in blocks of {} × {}: was the file replaced while it was read?",
            block.0, block.1
        )));
    }
    let (Ok(x), Ok(y)) = (i32::try_from(at.0), i32::try_from(at.1)) else {
        return Err(refused(format!("block {at:?} is out of GDAL's range")));
    };
    // SAFETY: `buf` holds at least one whole block of the band's Float32 values, all that
    // GDALReadBlock writes; the band handle is alive for the call.
    let err =
        unsafe { gdal_sys::GDALReadBlock(band.c_rasterband(), x, y, buf.as_mut_ptr().cast()) };
    if err == gdal_sys::CPLErr::CE_None {
        Ok(())
    } else {
        Err(last_error(err))
    }
}

/// A read refused before GDAL is asked, reported as GDAL's failures are.
pub(super) fn refused(msg: String) -> GdalError {
    GdalError::CplError {
        class: gdal_sys::CPLErr::CE_Failure,
        number: 1, // CPLE_AppDefined
        msg,
    }
}

/// GDAL's last error, as the gdal crate reports its own.
#[allow(unsafe_code)]
fn last_error(class: gdal_sys::CPLErr::Type) -> GdalError {
    // SAFETY: CPLGetLastErrorMsg returns a valid C string owned by GDAL's thread-local
    // error context, copied before any other GDAL call.
    let (number, msg) = unsafe {
        let msg = std::ffi::CStr::from_ptr(gdal_sys::CPLGetLastErrorMsg())
            .to_string_lossy()
            .into_owned();
        let number = gdal_sys::CPLGetLastErrorNo();
        gdal_sys::CPLErrorReset();
        (number, msg)
    };
    GdalError::CplError { class, number, msg }
}
