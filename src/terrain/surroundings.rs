//! The vegetation around a cell: the median Hv of its eight neighbours. A calibration
//! uses it rather than the cell's own Hv because a reference item raises the Hv of the
//! cell it lies in (a 6 cm mine is 6 cm of "vegetation" to the high-pass), while its
//! neighbours show the ground it was laid in (grass, road, flowers).

use ndarray::{Array2, ArrayView2};

/// For every cell, the median of the valid (non-NaN) values among its eight neighbours
/// (the mean of the two middle ones for an even count); NaN when none is valid.
pub fn neighbour_median(band: ArrayView2<f32>) -> Array2<f32> {
    let (h, w) = band.dim();
    let mut out = Array2::from_elem((h, w), f32::NAN);
    let mut vals = Vec::with_capacity(8);
    for r in 0..h {
        for c in 0..w {
            vals.clear();
            for dr in -1i64..=1 {
                for dc in -1i64..=1 {
                    if dr == 0 && dc == 0 {
                        continue;
                    }
                    let (rr, cc) = (r as i64 + dr, c as i64 + dc);
                    if rr < 0 || cc < 0 || rr >= h as i64 || cc >= w as i64 {
                        continue;
                    }
                    let v = band[(rr as usize, cc as usize)];
                    if !v.is_nan() {
                        vals.push(v);
                    }
                }
            }
            if vals.is_empty() {
                continue;
            }
            vals.sort_by(f32::total_cmp);
            let n = vals.len();
            out[(r, c)] = if n % 2 == 1 {
                vals[n / 2]
            } else {
                0.5 * (vals[n / 2 - 1] + vals[n / 2])
            };
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_the_neighbours_by_hand() {
        let nan = f32::NAN;
        let b = ndarray::arr2(&[[1.0, 2.0, 3.0], [4.0, 100.0, 6.0], [7.0, 8.0, nan]]);
        let m = neighbour_median(b.view());
        // Centre: 1 2 3 4 6 7 8 (the NaN and the centre itself left out) → 4.
        assert_eq!(m[(1, 1)], 4.0);
        // Corner (0, 0): 2, 4, 100 → 4.
        assert_eq!(m[(0, 0)], 4.0);
        // Corner (2, 2): 100, 6, 8 → 8; even count at (0, 1): 1 3 4 100 6 → 4.
        assert_eq!(m[(2, 2)], 8.0);
        assert_eq!(m[(0, 1)], 4.0);
        // (2, 0): 4, 100, 8 → 8.
        assert_eq!(m[(2, 0)], 8.0);
        // (1, 2): 2 3 100 8 nan → 2 3 8 100 → (3 + 8) / 2.
        assert_eq!(m[(1, 2)], 5.5);
        let lone = ndarray::arr2(&[[5.0f32]]);
        assert!(neighbour_median(lone.view())[(0, 0)].is_nan());
    }
}
