//! Georeferencing that travels with raster data: size, geotransform and CRS.

use serde::Serialize;

/// A north-up raster grid: `width × height` pixels, GDAL geotransform, CRS as WKT.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Grid {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// GDAL geotransform `[x0, dx, 0, y0, 0, dy]` (dy negative for north-up).
    pub geotransform: [f64; 6],
    /// CRS as WKT (empty when unknown).
    pub crs_wkt: String,
}

impl Grid {
    /// Pixel side in CRS units (metres for the grids clearsight accepts).
    pub fn pixel_size(&self) -> f64 {
        self.geotransform[1]
    }

    /// The grid of `block × block` pixel cells aligned to this grid's origin; partial
    /// cells at the right and bottom edges are included.
    pub fn coarsen(&self, block: usize) -> Grid {
        let g = self.geotransform;
        Grid {
            width: self.width.div_ceil(block),
            height: self.height.div_ceil(block),
            geotransform: [
                g[0],
                g[1] * block as f64,
                0.0,
                g[3],
                0.0,
                g[5] * block as f64,
            ],
            crs_wkt: self.crs_wkt.clone(),
        }
    }

    /// World coordinates of a (fractional) pixel position `(col, row)`.
    pub fn to_world(&self, col: f64, row: f64) -> (f64, f64) {
        let g = self.geotransform;
        (
            g[0] + col * g[1] + row * g[2],
            g[3] + col * g[4] + row * g[5],
        )
    }

    /// Fractional pixel position `(col, row)` of world coordinates (north-up grids).
    pub fn to_pixel(&self, x: f64, y: f64) -> (f64, f64) {
        let g = self.geotransform;
        ((x - g[0]) / g[1], (y - g[3]) / g[5])
    }

    /// World bounds `(xmin, ymin, xmax, ymax)`.
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let (xa, ya) = self.to_world(0.0, 0.0);
        let (xb, yb) = self.to_world(self.width as f64, self.height as f64);
        (xa.min(xb), ya.min(yb), xa.max(xb), ya.max(yb))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarsen_keeps_origin_and_partial_cells() {
        let g = Grid {
            width: 101,
            height: 50,
            geotransform: [500.0, 0.01, 0.0, 6000.0, 0.0, -0.01],
            crs_wkt: String::new(),
        };
        let c = g.coarsen(50);
        assert_eq!((c.width, c.height), (3, 1));
        assert_eq!(c.geotransform, [500.0, 0.5, 0.0, 6000.0, 0.0, -0.5]);
        let (x, y) = g.to_world(10.0, 20.0);
        let (col, row) = g.to_pixel(x, y);
        assert!((col - 10.0).abs() < 1e-9 && (row - 20.0).abs() < 1e-9);
        assert_eq!(g.bounds(), (500.0, 6000.0 - 0.5, 500.0 + 1.01, 6000.0));
    }
}
