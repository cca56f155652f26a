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

    /// Machado, Oliveira & Fernandes (2009), severity 1.0, on linear RGB.
    const DEUTERANOPIA: [[f64; 3]; 3] = [
        [0.367322, 0.860646, -0.227968],
        [0.280085, 0.672501, 0.047413],
        [-0.011820, 0.042940, 0.968881],
    ];
    const PROTANOPIA: [[f64; 3]; 3] = [
        [0.152286, 1.052583, -0.204868],
        [0.114503, 0.786281, 0.099216],
        [-0.003882, -0.048116, 1.051998],
    ];

    /// CIELAB (D65) of an sRGB colour as a reader with the deficiency `m` sees it.
    fn seen_lab(c: [u8; 3], m: &[[f64; 3]; 3]) -> [f64; 3] {
        let lin = |u: u8| {
            let v = f64::from(u) / 255.0;
            if v <= 0.04045 {
                v / 12.92
            } else {
                ((v + 0.055) / 1.055).powf(2.4)
            }
        };
        let rgb = [lin(c[0]), lin(c[1]), lin(c[2])];
        let sim: Vec<f64> = m
            .iter()
            .map(|row| (0..3).map(|k| row[k] * rgb[k]).sum::<f64>().clamp(0.0, 1.0))
            .collect();
        let x = 0.4124 * sim[0] + 0.3576 * sim[1] + 0.1805 * sim[2];
        let y = 0.2126 * sim[0] + 0.7152 * sim[1] + 0.0722 * sim[2];
        let z = 0.0193 * sim[0] + 0.1192 * sim[1] + 0.9505 * sim[2];
        let f = |t: f64| {
            if t > 216.0 / 24389.0 {
                t.cbrt()
            } else {
                (24389.0 / 27.0 * t + 16.0) / 116.0
            }
        };
        let (fx, fy, fz) = (f(x / 0.95047), f(y), f(z / 1.08883));
        [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
    }

    fn delta_e(a: [f64; 3], b: [f64; 3]) -> f64 {
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    }

    #[test]
    fn the_ramp_stays_distinguishable_to_red_green_colour_blind_readers() {
        for m in [&DEUTERANOPIA, &PROTANOPIA] {
            let at = |v: f64| seen_lab(colour(v), m);
            // Its ends and its middle far apart (ΔE*ab), neighbouring tenths apart, and
            // lightness still rising along it.
            assert!(delta_e(at(0.0), at(1.0)) > 60.0);
            assert!(delta_e(at(0.0), at(0.5)) > 30.0);
            assert!(delta_e(at(0.5), at(1.0)) > 30.0);
            for w in STOPS.windows(2) {
                let (a, b) = (seen_lab(w[0].1, m), seen_lab(w[1].1, m));
                assert!(delta_e(a, b) > 5.0, "{w:?}: ΔE {}", delta_e(a, b));
                assert!(b[0] > a[0], "{w:?}: L* {} then {}", a[0], b[0]);
            }
        }
        // The check can fail: a red–yellow–green ramp (ColorBrewer RdYlGn's ends and
        // middle) loses its ends to a deuteranope.
        let (red, yellow, green) = ([215, 48, 39], [255, 255, 191], [26, 152, 80]);
        let d = |a, b| delta_e(seen_lab(a, &DEUTERANOPIA), seen_lab(b, &DEUTERANOPIA));
        assert!(d(red, green) < 30.0, "{}", d(red, green));
        assert!(d(red, yellow) > 30.0);
    }
}
