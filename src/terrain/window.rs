//! A rectangular window of a DSM, placed in its raster, and rows of pixels as slices.

use std::borrow::Cow;

use ndarray::{ArrayView1, ArrayView2};

/// A row of pixels as a slice: borrowed when it lies contiguous in memory (a row of a
/// row-major array or of a view of its columns), else copied.
pub fn row_slice(row: ArrayView1<'_, f32>) -> Cow<'_, [f32]> {
    row.to_slice()
        .map_or_else(|| Cow::Owned(row.to_vec()), Cow::Borrowed)
}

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

impl<'a> DsmWindow<'a> {
    /// The window that is the whole raster `data`.
    pub fn whole(data: ArrayView2<'a, f32>) -> Self {
        DsmWindow {
            data,
            row0: 0,
            col0: 0,
            height: data.nrows(),
            width: data.ncols(),
        }
    }
}
