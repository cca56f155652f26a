//! The reference elevation of a DSM: one altitude the fast filter subtracts from every
//! height, so that its `f32` arithmetic works on metres of relief rather than hundreds
//! of metres of altitude (an `f32` holds 300 m to 30 µm, and the recursions add their
//! rounding at that scale; relative to the site's own level they add it at the relief's).
//!
//! It must be one number for the whole raster, whatever the tiling, or strips of other
//! widths would round otherwise: the median of the valid heights in a small window at the
//! raster's centre, or, where that is all nodata, in windows on a 3 × 3 grid, rounded to
//! whole metres. A raster with no valid height in any of them gets 0, the altitude itself.

use super::RowSource;
use crate::error::Result;

/// Side of each sampled window, pixels.
const SAMPLE_PX: usize = 64;

/// `metres` as a filter's reference elevation: rounded to whole metres (which `f32`
/// holds exactly), 0 when not finite.
pub fn whole_metres(metres: f64) -> f64 {
    if metres.is_finite() {
        metres.round()
    } else {
        0.0
    }
}

/// The reference elevation of `source`, metres (see the module docs).
///
/// # Errors
/// Whatever reading the source fails with.
pub fn reference_elevation(source: &mut dyn RowSource) -> Result<f64> {
    let (width, height) = source.size();
    let centre = [(1, 1, 2)];
    let grid: Vec<(usize, usize, usize)> = (1..=3)
        .flat_map(|i| (1..=3).map(move |j| (i, j, 4)))
        .collect();
    for points in [&centre[..], &grid[..]] {
        let mut values = Vec::new();
        for &(i, j, parts) in points {
            let rows = around(height * i / parts, height);
            let cols = around(width * j / parts, width);
            if rows.0 == rows.1 || cols.0 == cols.1 {
                continue;
            }
            let window = source.read_window(rows, cols)?;
            values.extend(window.iter().copied().filter(|v| v.is_finite()));
        }
        if let Some(m) = median(&mut values) {
            return Ok(m.round());
        }
    }
    Ok(0.0)
}

/// The window of [`SAMPLE_PX`] (or the whole axis, when shorter) around `at` on an axis
/// `n` long.
fn around(at: usize, n: usize) -> (usize, usize) {
    let side = SAMPLE_PX.min(n);
    let lo = at.saturating_sub(side / 2).min(n - side);
    (lo, lo + side)
}

/// The median (the upper one of an even count) of `values`, none when empty.
fn median(values: &mut [f32]) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mid = values.len() / 2;
    let (_, m, _) = values.select_nth_unstable_by(mid, f32::total_cmp);
    Some(f64::from(*m))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::ArraySource;
    use ndarray::Array2;

    #[test]
    fn the_centre_windows_median_rounded() {
        // Heights 412.0 + row/1000: the centre window's rows 68..132 of 200 give a
        // median near 412.1, which rounds to 412.
        let dsm = Array2::from_shape_fn((200, 300), |(y, _)| 412.0 + y as f32 / 1000.0);
        let got = reference_elevation(&mut ArraySource(dsm)).unwrap();
        assert_eq!(got, 412.0);
    }

    #[test]
    fn a_nodata_centre_falls_back_to_the_grid() {
        // Nodata in the middle third; the grid's windows at a quarter and three quarters
        // of the rows find as many heights of 95 m as of 105 m: the upper median is 105.
        let dsm = Array2::from_shape_fn((300, 300), |(y, _)| match y {
            100..=199 => f32::NAN,
            0..=99 => 95.0,
            _ => 105.0,
        });
        let got = reference_elevation(&mut ArraySource(dsm)).unwrap();
        assert_eq!(got, 105.0);
        // All nodata: 0.
        let empty = Array2::from_elem((50, 40), f32::NAN);
        assert_eq!(reference_elevation(&mut ArraySource(empty)).unwrap(), 0.0);
    }

    #[test]
    fn rasters_smaller_than_a_window_are_read_whole() {
        let dsm = Array2::from_shape_fn((3, 5), |(y, x)| (10 * y + x) as f32);
        // Heights 0–4, 10–14 and 20–24: the 8th of the 15, 12.
        assert_eq!(reference_elevation(&mut ArraySource(dsm)).unwrap(), 12.0);
    }
}
