//! Georeferencing that travels with raster data: size, geotransform, CRS and the extent
//! the data really cover.
//!
//! A cell grid coarsened from a DSM whose size is not a whole number of cells has
//! partial cells at its right and bottom edges: the GeoTIFF stores them as whole pixels,
//! but only the part over the DSM was imaged. [`Grid::extent_px`] keeps that part, so
//! that areas, the site's bounds and "is this point on the raster" never count ground
//! beyond the DSM (issue 10, item 4).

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
    /// The data's extent in pixels `(columns, rows)` from the top-left corner, when the
    /// last column or row is only partly covered (`None`: every pixel is whole).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub partial_px: Option<(f64, f64)>,
    /// Ground metres per CRS unit at the site ([`crate::io::raster::ground_scale`]): 1 for a
    /// metre CRS whose scale there is near 1; 0.3048 for feet; cos φ for Web Mercator.
    pub metres_per_unit: f64,
}

impl Grid {
    /// A grid of whole pixels.
    pub fn new(width: usize, height: usize, geotransform: [f64; 6], crs_wkt: String) -> Self {
        Grid {
            width,
            height,
            geotransform,
            crs_wkt,
            partial_px: None,
            metres_per_unit: 1.0,
        }
    }

    /// The data's extent in (fractional) pixels `(columns, rows)`: `(width, height)`
    /// unless the last column or row is partial.
    pub fn extent_px(&self) -> (f64, f64) {
        self.partial_px
            .unwrap_or((self.width as f64, self.height as f64))
    }

    /// Whether the fractional pixel position `(col, row)` lies on the data: `0 ≤ col <
    /// columns` and `0 ≤ row < rows` of [`Grid::extent_px`] (half-open, as pixels are).
    pub fn holds_px(&self, col: f64, row: f64) -> bool {
        let (w, h) = self.extent_px();
        col >= 0.0 && col < w && row >= 0.0 && row < h
    }

    /// Whether the world point `(x, y)` lies on the data (see [`Grid::holds_px`]).
    pub fn holds(&self, x: f64, y: f64) -> bool {
        let (c, r) = self.to_pixel(x, y);
        self.holds_px(c, r)
    }

    /// The same grid with its data extent set from the size of the finer grid it was
    /// coarsened from (`source_px` pixels, `block` of them a cell).
    pub fn with_source_size(mut self, source_px: (usize, usize), block: usize) -> Self {
        let b = block.max(1) as f64;
        let (w, h) = (source_px.0 as f64 / b, source_px.1 as f64 / b);
        let whole = w == self.width as f64 && h == self.height as f64;
        let fits = w <= self.width as f64 && h <= self.height as f64 && w > 0.0 && h > 0.0;
        self.partial_px = (!whole && fits).then_some((w, h));
        self
    }

    /// Pixel side in ground metres (see [`Grid::metres_per_unit`]).
    pub fn pixel_size_m(&self) -> f64 {
        self.geotransform[1] * self.metres_per_unit
    }

    /// Pixel side in CRS units.
    pub fn pixel_size(&self) -> f64 {
        self.geotransform[1]
    }

    /// The grid of `block × block` pixel cells aligned to this grid's origin; partial
    /// cells at the right and bottom edges are included, and the data extent
    /// ([`Grid::extent_px`]) stays this grid's.
    pub fn coarsen(&self, block: usize) -> Grid {
        let g = self.geotransform;
        let block = block.max(1);
        Grid::new(
            self.width.div_ceil(block),
            self.height.div_ceil(block),
            [
                g[0],
                g[1] * block as f64,
                0.0,
                g[3],
                0.0,
                g[5] * block as f64,
            ],
            self.crs_wkt.clone(),
        )
        .with_source_size((self.width, self.height), block)
        .with_metres_per_unit(self.metres_per_unit)
    }

    /// The same grid with its ground metres per CRS unit set.
    pub fn with_metres_per_unit(mut self, m: f64) -> Self {
        self.metres_per_unit = m;
        self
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

    /// World bounds `(xmin, ymin, xmax, ymax)` of the data ([`Grid::extent_px`]).
    pub fn bounds(&self) -> (f64, f64, f64, f64) {
        let (w, h) = self.extent_px();
        let (xa, ya) = self.to_world(0.0, 0.0);
        let (xb, yb) = self.to_world(w, h);
        (xa.min(xb), ya.min(yb), xa.max(xb), ya.max(yb))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarsen_keeps_origin_and_partial_cells() {
        let g = Grid::new(
            101,
            50,
            [500.0, 0.01, 0.0, 6000.0, 0.0, -0.01],
            String::new(),
        );
        let c = g.coarsen(50);
        assert_eq!((c.width, c.height), (3, 1));
        assert_eq!(c.geotransform, [500.0, 0.5, 0.0, 6000.0, 0.0, -0.5]);
        let (x, y) = g.to_world(10.0, 20.0);
        let (col, row) = g.to_pixel(x, y);
        assert!((col - 10.0).abs() < 1e-9 && (row - 20.0).abs() < 1e-9);
        assert_eq!(g.bounds(), (500.0, 6000.0 - 0.5, 500.0 + 1.01, 6000.0));
        // The cell grid's bounds are the DSM's, not those of three whole cells.
        assert_eq!(c.partial_px, Some((2.02, 1.0)));
        let (xmin, ymin, xmax, ymax) = c.bounds();
        assert!((xmax - 501.01).abs() < 1e-9, "{xmax}");
        assert_eq!((xmin, ymin, ymax), (500.0, 5999.5, 6000.0));
        assert!(c.holds(501.0, 5999.9) && !c.holds(501.02, 5999.9));
        // A whole number of cells leaves nothing partial.
        assert_eq!(g.coarsen(1).partial_px, None);
        let even = Grid::new(100, 50, g.geotransform, String::new()).coarsen(50);
        assert_eq!(even.partial_px, None);
    }
}
