//! A rectangular window of a DSM, placed in its raster.

use ndarray::ArrayView2;

/// Rows `row0..row0 + data.nrows()` and columns `col0..col0 + data.ncols()` of a DSM
/// `height × width` pixels, NaN for nodata.
#[derive(Debug, Clone, Copy)]
pub struct DsmWindow<'a> {
    /// The pixels.
    pub data: ArrayView2<'a, f32>,
    /// Raster row of `data`'s first row.
    pub row0: usize,
    /// Raster column of `data`'s first column.
    pub col0: usize,
    /// Raster height, pixels.
    pub height: usize,
    /// Raster width, pixels.
    pub width: usize,
}
