//! A raster band as a colour-mapped PNG, embedded in the report as a `data:` URI.

use base64::Engine;
use ndarray::ArrayView2;

/// RGBA colour for a detectability value in 0–1 on the detectability ramp
/// ([`crate::style::ramp`]: dark purple = poorly seen, yellow = well seen, as QGIS draws
/// the rasters); transparent for nodata.
pub fn detectability_rgba(v: f32) -> [u8; 4] {
    if v.is_nan() {
        return [0, 0, 0, 0];
    }
    let [r, g, b] = crate::style::ramp::colour(f64::from(v));
    [r, g, b, 255]
}

/// CSS colour for a detectability value (legend, table cells).
pub fn detectability_css(v: f64) -> String {
    let [r, g, b, _] = detectability_rgba(v as f32);
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// Encodes values as an RGBA PNG through `colour`.
///
/// # Errors
/// The PNG encoder's error (only on allocation failure in practice).
pub fn png_bytes(
    values: ArrayView2<f32>,
    colour: impl Fn(f32) -> [u8; 4],
) -> Result<Vec<u8>, png::EncodingError> {
    let (h, w) = values.dim();
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w as u32, h as u32);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        let data: Vec<u8> = values.iter().flat_map(|&v| colour(v)).collect();
        writer.write_image_data(&data)?;
    }
    Ok(out)
}

/// A `data:image/png;base64,…` URI.
pub fn data_uri(png: &[u8]) -> String {
    format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(png)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_decodes_back_to_the_colours() {
        let v = ndarray::arr2(&[[0.0f32, 1.0, f32::NAN], [0.5, 0.25, 0.75]]);
        let bytes = png_bytes(v.view(), detectability_rgba).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (3, 2));
        assert_eq!(&buf[8..12], &[0, 0, 0, 0], "nodata is transparent");
        assert_eq!(&buf[0..4], &detectability_rgba(0.0));
        assert_eq!(
            &buf[0..3],
            &crate::style::ramp::STOPS[0].1,
            "0 is the ramp's dark end"
        );
        assert_eq!(
            &buf[4..7],
            &crate::style::ramp::STOPS[10].1,
            "1 is its light end"
        );
        assert!(data_uri(&[1, 2, 3]).starts_with("data:image/png;base64,AQID"));
    }
}
