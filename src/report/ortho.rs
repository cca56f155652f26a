//! The orthomosaic under the map: pixels already read at map size
//! ([`crate::io::raster::ortho`]), stretched to 8 bits when they are not, and embedded as a
//! JPEG (opaque) or PNG (with transparent nodata) `data:` URI.

use base64::Engine;
use image::ImageEncoder;

/// An orthomosaic read at map size: RGBA pixels and the world extent they cover.
#[derive(Debug, Clone, PartialEq)]
pub struct OrthoImage {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Row-major RGBA, 4 bytes a pixel; alpha 0 where the orthomosaic has no data.
    pub rgba: Vec<u8>,
    /// World extent `(xmin, ymin, xmax, ymax)` the pixels cover (the part of the map the
    /// orthomosaic overlaps, snapped outwards to its pixels).
    pub extent: (f64, f64, f64, f64),
}

/// JPEG quality of an opaque orthomosaic: small files, no visible blocks at map size.
pub const JPEG_QUALITY: u8 = 85;

impl OrthoImage {
    /// Whether any pixel is transparent.
    pub fn has_transparency(&self) -> bool {
        self.rgba.chunks_exact(4).any(|p| p[3] < 255)
    }

    /// The image as a `data:` URI: JPEG when opaque (a fraction of a PNG's size for
    /// photographs), PNG when some pixels are transparent (JPEG has no alpha).
    ///
    /// # Errors
    /// The encoder's error (a zero-sized image, or allocation failure).
    pub fn data_uri(&self) -> Result<String, image::ImageError> {
        let (w, h) = (self.width as u32, self.height as u32);
        let mut out = Vec::new();
        let mime = if self.has_transparency() {
            image::codecs::png::PngEncoder::new(&mut out).write_image(
                &self.rgba,
                w,
                h,
                image::ExtendedColorType::Rgba8,
            )?;
            "png"
        } else {
            let rgb: Vec<u8> = self
                .rgba
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, JPEG_QUALITY).encode(
                &rgb,
                w,
                h,
                image::ExtendedColorType::Rgb8,
            )?;
            "jpeg"
        };
        Ok(format!(
            "data:image/{mime};base64,{}",
            base64::engine::general_purpose::STANDARD.encode(out)
        ))
    }

    /// The share (0–1) of `extent`'s area that the image covers with data: the share its
    /// extent overlaps, times the share of its pixels that are not transparent.
    pub fn coverage(&self, extent: (f64, f64, f64, f64)) -> f64 {
        let pixels = self.rgba.len() / 4;
        let opaque = self.rgba.chunks_exact(4).filter(|p| p[3] > 0).count();
        let share = if pixels > 0 {
            opaque as f64 / pixels as f64
        } else {
            0.0
        };
        share * self.overlap(extent)
    }

    fn overlap(&self, extent: (f64, f64, f64, f64)) -> f64 {
        let (a, b, c, d) = extent;
        let (e, f, g, h) = self.extent;
        let w = (c.min(g) - a.max(e)).max(0.0);
        let hh = (d.min(h) - b.max(f)).max(0.0);
        let area = (c - a) * (d - b);
        if area > 0.0 {
            (w * hh / area).clamp(0.0, 1.0)
        } else {
            0.0
        }
    }
}

/// Stretches values of a band that is not 8-bit (UInt16, Float32 …) to 0–255: linear
/// between its 2nd and 98th percentiles over the valid pixels, as GIS viewers show
/// such imagery. `valid[i]` says whether `values[i]` is data; NaN is never data.
pub fn stretch_to_u8(values: &[f32], valid: &[bool]) -> Vec<u8> {
    let mut sorted: Vec<f32> = values
        .iter()
        .zip(valid)
        .filter(|(v, ok)| **ok && v.is_finite())
        .map(|(v, _)| *v)
        .collect();
    if sorted.is_empty() {
        return vec![0; values.len()];
    }
    sorted.sort_by(f32::total_cmp);
    let at = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize];
    let (lo, hi) = (at(0.02), at(0.98));
    let span = hi - lo;
    values
        .iter()
        .map(|&v| {
            if !v.is_finite() {
                0
            } else if span > 0.0 {
                (255.0 * ((v - lo) / span).clamp(0.0, 1.0)).round() as u8
            } else {
                128
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(uri: &str) -> image::RgbaImage {
        let b64 = uri.split_once(',').unwrap().1;
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .unwrap();
        image::load_from_memory(&bytes).unwrap().to_rgba8()
    }

    fn half_red_half_blue(w: usize, h: usize, alpha: u8) -> OrthoImage {
        let mut rgba = Vec::new();
        for _ in 0..h {
            for c in 0..w {
                let px = if c < w / 2 { [255, 0, 0] } else { [0, 0, 255] };
                rgba.extend(px);
                rgba.push(if c == 0 { alpha } else { 255 });
            }
        }
        OrthoImage {
            width: w,
            height: h,
            rgba,
            extent: (0.0, 0.0, w as f64, h as f64),
        }
    }

    #[test]
    fn opaque_images_are_jpeg_and_keep_their_colours() {
        let img = half_red_half_blue(32, 16, 255);
        let uri = img.data_uri().unwrap();
        assert!(uri.starts_with("data:image/jpeg;base64,"));
        let d = decode(&uri);
        assert_eq!(d.dimensions(), (32, 16));
        let left = d.get_pixel(4, 8).0;
        let right = d.get_pixel(28, 8).0;
        assert!(left[0] > 200 && left[2] < 60, "{left:?}");
        assert!(right[2] > 200 && right[0] < 60, "{right:?}");
    }

    #[test]
    fn transparent_pixels_make_a_png_that_keeps_them() {
        let img = half_red_half_blue(8, 4, 0);
        let uri = img.data_uri().unwrap();
        assert!(uri.starts_with("data:image/png;base64,"));
        let d = decode(&uri);
        assert_eq!(d.get_pixel(0, 0).0[3], 0);
        assert_eq!(d.get_pixel(7, 0).0, [0, 0, 255, 255]);
    }

    #[test]
    fn coverage_is_the_overlapping_share() {
        let img = half_red_half_blue(8, 4, 255); // extent 0..8 × 0..4
        assert_eq!(img.coverage((0.0, 0.0, 8.0, 4.0)), 1.0);
        assert_eq!(img.coverage((4.0, 0.0, 12.0, 4.0)), 0.5);
        assert_eq!(img.coverage((20.0, 0.0, 30.0, 4.0)), 0.0);
        // Column 0 of 8 transparent: 7/8 of the image has data.
        let img = half_red_half_blue(8, 4, 0);
        assert_eq!(img.coverage((0.0, 0.0, 8.0, 4.0)), 0.875);
    }

    #[test]
    fn stretch_spans_the_2_to_98_percentiles() {
        // 0..=100: the 2nd percentile is 2, the 98th is 98.
        let v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        let mut valid = vec![true; v.len()];
        let s = stretch_to_u8(&v, &valid);
        assert_eq!((s[0], s[2], s[50], s[98], s[100]), (0, 0, 128, 255, 255));
        // Invalid pixels do not count: with the top half masked, 49 is near the top.
        for ok in valid.iter_mut().skip(51) {
            *ok = false;
        }
        let s = stretch_to_u8(&v, &valid);
        assert_eq!(s[49], 255);
        assert_eq!(stretch_to_u8(&[3.0, 3.0], &[true, true]), vec![128, 128]);
        assert_eq!(stretch_to_u8(&[f32::NAN], &[true]), vec![0]);
    }
}
