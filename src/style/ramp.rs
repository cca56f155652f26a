//! The detectability colour ramp: viridis (van der Walt & Smith), perceptually ordered
//! and readable with every common colour-vision deficiency and in grey, over 0–1.
//!
//! It is defined once, as stops interpolated linearly in RGB between them, which is
//! exactly what QGIS's interpolated colour-ramp shader does with the same stops: a
//! raster drawn by QGIS from the `.qml` and the report's embedded map have the same
//! colour at every value.

/// The ramp's stops: value (0–1) and colour, viridis sampled at every tenth.
pub const STOPS: [(f64, [u8; 3]); 11] = [
    (0.0, [68, 1, 84]),
    (0.1, [72, 36, 117]),
    (0.2, [65, 68, 135]),
    (0.3, [53, 95, 141]),
    (0.4, [42, 120, 142]),
    (0.5, [33, 145, 140]),
    (0.6, [34, 168, 132]),
    (0.7, [68, 191, 112]),
    (0.8, [122, 209, 81]),
    (0.9, [189, 223, 38]),
    (1.0, [253, 231, 37]),
];

/// The ramp's name, as legends and style descriptions give it.
pub const NAME: &str = "viridis";

/// The colour of detectability `v` (clamped to 0–1): linear interpolation between the
/// two [`STOPS`] around it, rounded to the nearest integer per channel.
pub fn colour(v: f64) -> [u8; 3] {
    let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
    let i = STOPS
        .windows(2)
        .position(|w| v <= w[1].0)
        .unwrap_or(STOPS.len() - 2);
    let ((a, ca), (b, cb)) = (STOPS[i], STOPS[i + 1]);
    let t = if b > a { (v - a) / (b - a) } else { 0.0 };
    let mix = |x: u8, y: u8| (f64::from(x) + t * (f64::from(y) - f64::from(x))).round() as u8;
    [mix(ca[0], cb[0]), mix(ca[1], cb[1]), mix(ca[2], cb[2])]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stops_are_the_colours_at_the_stops() {
        for (v, c) in STOPS {
            assert_eq!(colour(v), c, "{v}");
        }
        assert_eq!(colour(-1.0), STOPS[0].1);
        assert_eq!(colour(2.0), STOPS[10].1);
        assert_eq!(colour(f64::NAN), STOPS[0].1);
    }

    #[test]
    fn between_stops_is_the_linear_mix() {
        // Halfway between 0.9 (189, 223, 38) and 1.0 (253, 231, 37).
        assert_eq!(colour(0.95), [221, 227, 38]);
        // The stops are viridis itself.
        for (v, c) in STOPS {
            let ref_c = colorous::VIRIDIS.eval_continuous(v);
            let d = |a: u8, b: u8| (i16::from(a) - i16::from(b)).abs();
            assert!(
                d(c[0], ref_c.r) <= 2 && d(c[1], ref_c.g) <= 2 && d(c[2], ref_c.b) <= 2,
                "{v}: {c:?} vs {ref_c:?}"
            );
        }
    }

    #[test]
    fn lightness_rises_along_the_ramp() {
        let luma = |c: [u8; 3]| {
            0.2126 * f64::from(c[0]) + 0.7152 * f64::from(c[1]) + 0.0722 * f64::from(c[2])
        };
        for w in STOPS.windows(2) {
            assert!(luma(w[1].1) > luma(w[0].1), "{w:?}");
        }
    }
}
