//! Reading a band at a detection: the value under a point (a box centre) and the
//! area-weighted mean over a box footprint (issue 3: "its detectability at the box centre
//! and the box-footprint mean").

use ndarray::ArrayView2;

use crate::geometry::grid::Grid;

/// The value of the pixel of `band` (rows × cols, NaN = nodata) that contains the world
/// point `(x, y)`. `None` when the point lies outside the grid or the band, or the pixel
/// is nodata (NaN), or the point lies on the unimaged part of a partial edge pixel
/// ([`Grid::extent_px`]). A point on a pixel edge belongs to the pixel to its right /
/// below.
pub fn point_value(grid: &Grid, band: ArrayView2<f32>, x: f64, y: f64) -> Option<f32> {
    let (c, r) = grid.to_pixel(x, y);
    if !grid.holds_px(c, r) {
        return None;
    }
    let v = *band.get((r.floor() as usize, c.floor() as usize))?;
    v.is_finite().then_some(v)
}

/// The area-weighted mean of `band` over the world box `[xmin, xmax] × [ymin, ymax]`
/// (corners in either order): each pixel counts with the area of its overlap with the
/// box; nodata pixels and the part outside the data ([`Grid::extent_px`]) take no
/// part. A box of zero width or height reads the value at its centre ([`point_value`]).
/// `None` when the box touches no valid pixel or a corner is not finite.
///
/// # Runtime
/// O(pixels overlapped).
pub fn box_mean(
    grid: &Grid,
    band: ArrayView2<f32>,
    xmin: f64,
    ymin: f64,
    xmax: f64,
    ymax: f64,
) -> Option<f64> {
    if ![xmin, ymin, xmax, ymax].iter().all(|v| v.is_finite()) {
        return None;
    }
    let (ca, ra) = grid.to_pixel(xmin, ymin);
    let (cb, rb) = grid.to_pixel(xmax, ymax);
    let (ew, eh) = grid.extent_px();
    let (c_lo, c_hi) = (ca.min(cb), ca.max(cb).min(ew));
    let (r_lo, r_hi) = (ra.min(rb), ra.max(rb).min(eh));
    if !(ca.max(cb) > c_lo && ra.max(rb) > r_lo) {
        let cx = (xmin + xmax) / 2.0;
        let cy = (ymin + ymax) / 2.0;
        return point_value(grid, band, cx, cy).map(f64::from);
    }
    let span = |lo: f64, hi: f64, n: usize| {
        let a = lo.floor().clamp(0.0, n as f64) as usize;
        let b = hi.ceil().clamp(0.0, n as f64) as usize;
        a..b
    };
    let overlap = |i: usize, lo: f64, hi: f64| (hi.min(i as f64 + 1.0) - lo.max(i as f64)).max(0.0);
    let (mut sum, mut weight) = (0.0, 0.0);
    for r in span(r_lo, r_hi, grid.height) {
        let wy = overlap(r, r_lo, r_hi);
        for c in span(c_lo, c_hi, grid.width) {
            let w = wy * overlap(c, c_lo, c_hi);
            match band.get((r, c)) {
                Some(v) if v.is_finite() && w > 0.0 => {
                    sum += w * *v as f64;
                    weight += w;
                }
                _ => {}
            }
        }
    }
    (weight > 0.0).then(|| sum / weight)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    fn grid(width: usize, height: usize) -> Grid {
        Grid {
            width,
            height,
            geotransform: [100.0, 0.5, 0.0, 200.0, 0.0, -0.5],
            crs_wkt: String::new(),
            partial_px: None,
            metres_per_unit: 1.0,
        }
    }

    #[test]
    fn point_value_picks_the_containing_pixel() {
        let g = grid(3, 2);
        let band = array![[1.0f32, 2.0, f32::NAN], [4.0, 5.0, 6.0]];
        // Pixel (row 1, col 1) spans x 100.5–101.0, y 199.0–199.5.
        assert_eq!(point_value(&g, band.view(), 100.7, 199.2), Some(5.0));
        assert_eq!(point_value(&g, band.view(), 100.0, 200.0), Some(1.0));
        assert_eq!(point_value(&g, band.view(), 101.2, 199.9), None, "nodata");
        assert_eq!(
            point_value(&g, band.view(), 101.5, 199.9),
            None,
            "right edge"
        );
        assert_eq!(
            point_value(&g, band.view(), 99.9, 199.9),
            None,
            "left of grid"
        );
        assert_eq!(point_value(&g, band.view(), f64::NAN, 199.9), None);
        // A band smaller than its grid: pixels past the band are nodata.
        assert_eq!(
            point_value(&g, band.slice(ndarray::s![..1, ..]), 100.7, 199.2),
            None
        );
    }

    #[test]
    fn box_mean_weights_by_overlap() {
        let g = grid(3, 2);
        let band = array![[1.0f32, 2.0, f32::NAN], [4.0, 5.0, 6.0]];
        // Whole first pixel plus half of the second, in the top row: (1·1 + 2·0.5) / 1.5.
        let m = box_mean(&g, band.view(), 100.0, 199.5, 100.75, 200.0).unwrap();
        assert!((m - 4.0 / 3.0).abs() < 1e-12, "{m}");
        // Corners swapped give the same.
        let m2 = box_mean(&g, band.view(), 100.75, 200.0, 100.0, 199.5).unwrap();
        assert!((m - m2).abs() < 1e-15);
        // A quarter of each of the four left pixels: (1 + 2 + 4 + 5) / 4.
        let m = box_mean(&g, band.view(), 100.25, 199.25, 100.75, 199.75).unwrap();
        assert!((m - 3.0).abs() < 1e-12, "{m}");
        // The nodata pixel takes no part; the part outside the grid neither.
        let m = box_mean(&g, band.view(), 100.75, 199.5, 110.0, 300.0).unwrap();
        assert!((m - 2.0).abs() < 1e-12, "{m}");
        assert_eq!(box_mean(&g, band.view(), 101.1, 199.6, 101.4, 199.9), None);
        assert_eq!(box_mean(&g, band.view(), 0.0, 0.0, 1.0, 1.0), None);
        assert_eq!(box_mean(&g, band.view(), f64::NAN, 0.0, 1.0, 1.0), None);
        // Zero-area box: the value at its centre.
        assert_eq!(
            box_mean(&g, band.view(), 100.7, 199.2, 100.7, 199.2),
            Some(5.0)
        );
    }
}
