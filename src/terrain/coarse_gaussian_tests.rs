//! Tests of the coarse-grid Gaussian: against a direct computation of its definition, its
//! tile independence, and its distance from the exact truncated Gaussian.

use super::*;
use crate::terrain::gaussian::{highpass_window, GaussianKernel};
use ndarray::{s, Array2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A DSM at `base` metres like a survey's: a slope, bumps of about σ's size, vegetation
/// up to 0.4 m high in patches, random nodata holes, a rectangular gap and a nodata
/// collar down the left edge.
fn survey(h: usize, w: usize, base: f64, seed: u64) -> Array2<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bumps: Vec<(f64, f64, f64, f64)> = (0..8)
        .map(|_| {
            (
                rng.random::<f64>() * h as f64,
                rng.random::<f64>() * w as f64,
                rng.random::<f64>() - 0.5,
                15.0 + 60.0 * rng.random::<f64>(),
            )
        })
        .collect();
    Array2::from_shape_fn((h, w), |(y, x)| {
        let (fy, fx) = (y as f64, x as f64);
        let gap = (y * 3 / h == 1) && (x * 5 / w == 2);
        if x < 7 || gap || rng.random::<f64>() < 0.02 {
            return f32::NAN;
        }
        let ground: f64 = base
            + 0.004 * fx
            + 0.002 * fy
            + bumps
                .iter()
                .map(|&(by, bx, a, s)| {
                    a * (-((fy - by).powi(2) + (fx - bx).powi(2)) / (2.0 * s * s)).exp()
                })
                .sum::<f64>();
        let patch = ((fx / 23.0).sin() * (fy / 31.0).cos()).max(0.0);
        (ground + 0.4 * patch * rng.random::<f64>()) as f32
    })
}

fn whole(dsm: &Array2<f32>) -> DsmWindow<'_> {
    DsmWindow::whole(dsm.view())
}

/// The module's definition computed directly in `f64`, pixel by pixel.
fn direct(dsm: &Array2<f32>, f: &CoarseGaussian) -> Array2<f64> {
    let (h, w) = dsm.dim();
    let (k, r) = (f.factor as isize, f.radius as isize);
    let reference = f.reference_m;
    let g: Vec<f64> = {
        let raw: Vec<f64> = (-r..=r)
            .map(|t| (-0.5 * (t as f64 / f.coarse_sigma).powi(2)).exp())
            .collect();
        let sum: f64 = raw.iter().sum();
        raw.iter().map(|v| v / sum).collect()
    };
    // Coarse indices from `o` on each axis, wide enough for every pixel's reach.
    let (oy, ox) = (f.extent(0, h).0, f.extent(0, w).0);
    let (ny, nx) = (
        (f.extent(0, h).1 - oy) as usize,
        (f.extent(0, w).1 - ox) as usize,
    );
    let mut sums = vec![[0.0f64; 2]; ny * nx];
    for i in 0..ny {
        for j in 0..nx {
            for u in 0..k {
                for v in 0..k {
                    let y = reflect_index((oy + i as isize) * k + u, h);
                    let x = reflect_index((ox + j as isize) * k + v, w);
                    let z = dsm[[y, x]];
                    if !z.is_nan() {
                        sums[i * nx + j][0] += z as f64 - reference;
                        sums[i * nx + j][1] += 1.0;
                    }
                }
            }
        }
    }
    let blurred = |i: isize, j: isize| -> [f64; 2] {
        let mut acc = [0.0; 2];
        for (a, ga) in g.iter().enumerate() {
            for (b, gb) in g.iter().enumerate() {
                let ii = (i - r + a as isize - oy) as usize;
                let jj = (j - r + b as isize - ox) as usize;
                let s = sums[ii * nx + jj];
                acc[0] += ga * gb * s[0];
                acc[1] += ga * gb * s[1];
            }
        }
        acc
    };
    let cr = |t: f64| {
        [
            (-t * t * t + 2.0 * t * t - t) / 2.0,
            (3.0 * t * t * t - 5.0 * t * t + 2.0) / 2.0,
            (-3.0 * t * t * t + 4.0 * t * t + t) / 2.0,
            (t * t * t - t * t) / 2.0,
        ]
    };
    let centre = |p: usize| {
        let c = (p as f64 - (k as f64 - 1.0) / 2.0) / k as f64;
        (c.floor() as isize, c - c.floor())
    };
    Array2::from_shape_fn((h, w), |(y, x)| {
        if dsm[[y, x]].is_nan() {
            return f64::NAN;
        }
        let ((i0, ty), (j0, tx)) = (centre(y), centre(x));
        let (wy, wx) = (cr(ty), cr(tx));
        let mut blur = 0.0;
        for (a, wa) in wy.iter().enumerate() {
            for (b, wb) in wx.iter().enumerate() {
                let s = blurred(i0 - 1 + a as isize, j0 - 1 + b as isize);
                blur += wa * wb * s[0] / s[1];
            }
        }
        dsm[[y, x]] as f64 - reference - blur
    })
}

#[test]
fn the_grid_is_coarser_only_for_large_sigma() {
    assert!(CoarseGaussian::new(23.9, 100).is_none());
    assert!(CoarseGaussian::new(f64::NAN, 100).is_none());
    let f = CoarseGaussian::new(50.0, 100).unwrap();
    assert_eq!(f.factor, 4);
    // The box's variance and the coarse Gaussian's make σ² again.
    let total = (f.factor as f64 * f.coarse_sigma).powi(2) + (16.0 - 1.0) / 12.0;
    assert!((total - 2500.0).abs() < 1e-9, "{total}");
    assert_eq!(f.radius, (4.0 * f.coarse_sigma + 0.5) as usize);
    let sum: f64 = f.taps().iter().map(|&t| t as f64).sum();
    assert!((sum - 1.0).abs() < 1e-6, "{sum}");
    assert_eq!(CoarseGaussian::new(100.0, 100).unwrap().factor, 8);
}

#[test]
fn locate_finds_each_pixel_centre_on_the_coarse_grid() {
    for k in [2usize, 3, 4, 8] {
        let f = CoarseGaussian::new(12.0 * k as f64 + 0.5, 10).unwrap();
        assert_eq!(f.factor, k);
        for i in 0..50 {
            let c = (i as f64 - (k as f64 - 1.0) / 2.0) / k as f64;
            let (i0, t) = f.locate(i);
            assert_eq!(i0, c.floor() as isize, "k {k} i {i}");
            assert!((t - (c - c.floor())).abs() < 1e-12);
        }
    }
}

#[test]
fn catmull_rom_reproduces_straight_lines() {
    for t in [0.0, 0.125, 0.5, 0.875] {
        let w = catmull_rom(t);
        let sum: f32 = w.iter().sum();
        assert!((sum - 1.0).abs() < 1e-6);
        // Samples of 3x + 1 at −1, 0, 1, 2.
        let at: f32 = w
            .iter()
            .zip([-2.0f32, 1.0, 4.0, 7.0])
            .map(|(a, b)| a * b)
            .sum();
        assert!((at - (3.0 * t as f32 + 1.0)).abs() < 1e-5, "{t}: {at}");
    }
}

#[test]
fn matches_its_definition_computed_directly() {
    // Rasters smaller than the reach, so that borders reflect several times, and an odd
    // and an even factor.
    for (sigma, h, w, seed) in [(26.0, 61, 47, 1u64), (37.0, 90, 130, 2), (50.0, 120, 75, 3)] {
        let dsm = survey(h, w, 180.0, seed);
        let f = CoarseGaussian::new(sigma, 40)
            .unwrap()
            .with_reference(180.0);
        let got = highpass_tile(&whole(&dsm), (0, h), (0, w), &f);
        let want = direct(&dsm, &f);
        let mut worst = 0.0f64;
        for ((g, d), z) in got.iter().zip(want.iter()).zip(dsm.iter()) {
            assert_eq!(
                g.is_nan(),
                z.is_nan(),
                "σ {sigma}: nodata where the DSM has it"
            );
            if !z.is_nan() {
                worst = worst.max((*g as f64 - d).abs());
            }
        }
        // f32 arithmetic on heights of about a metre: rounding of about 10⁻⁶ m.
        assert!(
            worst < 1e-5,
            "σ {sigma}: {worst} m from the direct computation"
        );
    }
}

#[test]
fn any_tiling_gives_the_same_bits() {
    let (h, w) = (230, 260);
    let dsm = survey(h, w, 412.0, 7);
    let f = CoarseGaussian::new(30.0, 40).unwrap().with_reference(412.0);
    let all = highpass_tile(&whole(&dsm), (0, h), (0, w), &f);
    for (rows, cols) in [
        ((0, 57), (0, 260)),
        ((57, 230), (13, 201)),
        ((101, 102), (200, 260)),
        ((3, 170), (1, 2)),
    ] {
        // Each block from a window holding only the span it needs.
        let (sy, sx) = (f.span(rows.0, rows.1, h), f.span(cols.0, cols.1, w));
        let part = dsm.slice(s![sy.0..sy.1, sx.0..sx.1]);
        let win = DsmWindow {
            data: part,
            row0: sy.0,
            col0: sx.0,
            height: h,
            width: w,
        };
        let got = highpass_tile(&win, rows, cols, &f);
        let want = all.slice(s![rows.0..rows.1, cols.0..cols.1]);
        for (a, b) in got.iter().zip(want.iter()) {
            assert_eq!(a.to_bits(), b.to_bits(), "block {rows:?} × {cols:?}");
        }
    }
}

/// The exact normalized convolution with the Gaussian truncated at 4σ, borders
/// reflected, in `f64`: each of `Σ g·z` and `Σ g` separably, rows then columns.
fn exact(dsm: &Array2<f32>, sigma: f64) -> Array2<f64> {
    let (h, w) = dsm.dim();
    let g = GaussianKernel::new(sigma);
    let r = g.radius() as isize;
    let pass = |src: &Array2<[f64; 2]>, along_rows: bool| {
        Array2::from_shape_fn((h, w), |(y, x)| {
            let mut acc = [0.0; 2];
            for t in -r..=r {
                let s = if along_rows {
                    src[[y, reflect_index(x as isize + t, w)]]
                } else {
                    src[[reflect_index(y as isize + t, h), x]]
                };
                let k = g.weights[(t + r) as usize];
                acc[0] += k * s[0];
                acc[1] += k * s[1];
            }
            acc
        })
    };
    let masked = dsm.map(|&z| {
        if z.is_nan() {
            [0.0, 0.0]
        } else {
            [z as f64, 1.0]
        }
    });
    let blurred = pass(&pass(&masked, true), false);
    Array2::from_shape_fn((h, w), |(y, x)| {
        let z = dsm[[y, x]];
        if z.is_nan() {
            f64::NAN
        } else {
            let [v, m] = blurred[[y, x]];
            z as f64 - v / m
        }
    })
}

#[test]
fn the_exact_reference_agrees_with_the_exact_path() {
    let dsm = survey(150, 140, 30.0, 5);
    let kernel = GaussianKernel::new(26.0);
    let path = highpass_window(&whole(&dsm), (0, 150), (0, 140), &kernel);
    let want = exact(&dsm, 26.0);
    for (p, e) in path.iter().zip(want.iter()) {
        assert_eq!(p.is_nan(), e.is_nan());
        if !p.is_nan() {
            assert!((*p as f64 - e).abs() < 2e-5, "{p} {e}");
        }
    }
}

#[test]
fn within_a_tenth_of_a_millimetre_of_the_exact_gaussian() {
    // Interior pixels and the borders alike, holes and collar included.
    for (sigma, n, seed) in [(30.0, 360, 11u64), (50.0, 520, 12), (100.0, 700, 13)] {
        let dsm = survey(n, n, 250.0, seed);
        let f = CoarseGaussian::new(sigma, 64)
            .unwrap()
            .with_reference(250.0);
        let got = highpass_tile(&whole(&dsm), (0, n), (0, n), &f);
        let want = exact(&dsm, sigma);
        let mut worst = 0.0f64;
        for (g, e) in got.iter().zip(want.iter()) {
            assert_eq!(g.is_nan(), e.is_nan());
            if !g.is_nan() {
                worst = worst.max((*g as f64 - e).abs());
            }
        }
        assert!(worst < 1e-4, "σ {sigma}: Hv {} mm from exact", worst * 1e3);
    }
}

#[test]
fn a_window_of_nodata_gives_nodata() {
    let dsm = Array2::from_elem((80, 90), f32::NAN);
    let f = CoarseGaussian::new(25.0, 40).unwrap();
    let got = highpass_tile(&whole(&dsm), (0, 80), (0, 90), &f);
    assert!(got.iter().all(|v| v.is_nan()));
}

#[test]
fn convolve_sums_every_output_in_tap_order_whatever_its_run() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let taps: Vec<f32> = (0..7).map(|_| rng.random::<f32>()).collect();
    // Lengths below one run of 8, between 8 and 64, whole runs and runs with a tail.
    for n in [1usize, 5, 8, 13, 63, 64, 65, 100, 128, 150] {
        for stride in [1usize, n + 3] {
            let src: Vec<f32> = (0..6 * stride + n + 1)
                .map(|_| rng.random::<f32>() - 0.5)
                .collect();
            let mut got = vec![f32::NAN; n];
            convolve(&taps, &src, stride, &mut got);
            for (j, g) in got.iter().enumerate() {
                let mut want = taps[0] * src[j];
                for (t, &w) in taps.iter().enumerate().skip(1) {
                    want += w * src[t * stride + j];
                }
                assert_eq!(g.to_bits(), want.to_bits(), "n {n} stride {stride} j {j}");
            }
        }
    }
}

#[test]
fn reach_is_the_span_of_one_pixel_away_from_the_borders() {
    for sigma in [24.0, 37.0, 50.0, 100.0] {
        let f = CoarseGaussian::new(sigma, 40).unwrap();
        let m = 1 << 20;
        let (lo, hi) = f.span(m, m + 1, 2 * m);
        assert_eq!(f.reach(), hi - lo, "σ {sigma}");
    }
}
