//! Tests of the recursive Gaussian: its kernel, its tile independence and its distance
//! from the exact truncated Gaussian.

use super::*;
use crate::terrain::gaussian::GaussianKernel;
use crate::terrain::reference::reference_elevation;
use crate::terrain::ArraySource;
use ndarray::{s, Array2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Direct 2-D normalized convolution with the exact kernel: `(veg, valid weight share)`.
fn direct(dsm: &Array2<f32>, sigma_px: f64) -> (Array2<f64>, Array2<f64>) {
    let (h, w) = dsm.dim();
    let g = GaussianKernel::new(sigma_px);
    let r = g.radius() as isize;
    let mut veg = Array2::from_elem((h, w), f64::NAN);
    let mut share = Array2::zeros((h, w));
    for y in 0..h {
        for x in 0..w {
            let (mut sv, mut sm) = (0.0, 0.0);
            for dy in -r..=r {
                for dx in -r..=r {
                    let v = dsm[[
                        reflect_index(y as isize + dy, h),
                        reflect_index(x as isize + dx, w),
                    ]];
                    if !v.is_nan() {
                        let k = g.weights[(dy + r) as usize] * g.weights[(dx + r) as usize];
                        sv += k * v as f64;
                        sm += k;
                    }
                }
            }
            share[[y, x]] = sm;
            if !dsm[[y, x]].is_nan() {
                veg[[y, x]] = dsm[[y, x]] as f64 - sv / sm;
            }
        }
    }
    (veg, share)
}

/// A rough surface at 180 m: slope, bumps of a few σ and grass-like noise, with nodata
/// holes.
fn surface(h: usize, w: usize, seed: u64, holes: bool) -> Array2<f32> {
    surface_at(180.0, h, w, seed, holes)
}

/// [`surface`] at an altitude of `base` metres.
fn surface_at(base: f64, h: usize, w: usize, seed: u64, holes: bool) -> Array2<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    Array2::from_shape_fn((h, w), |(y, x)| {
        let hole = holes && ((x / 5 + y / 7) % 9 == 0 || rng.random::<f64>() < 0.03);
        if hole {
            f32::NAN
        } else {
            let (fx, fy) = (x as f64, y as f64);
            (base
                + 0.002 * fx
                + 0.003 * fy
                + 0.05 * (fx / 9.0).sin() * (fy / 13.0).cos()
                + 0.03 * rng.random::<f64>()) as f32
        }
    })
}

fn whole(dsm: &Array2<f32>) -> DsmWindow<'_> {
    DsmWindow::whole(dsm.view())
}

#[test]
fn kernel_is_close_to_the_gaussian() {
    for sigma in [8.0, 12.5, 50.0, 100.0] {
        let g = RecursiveGaussian::new(sigma, 1000);
        // The figure quoted in the module docs.
        let d = g.kernel_l1_error();
        assert!(d < 1.2e-3, "σ {sigma}: 2-D kernel L1 error {d}");
        // Its gain is that of a Gaussian: Σ h = σ √(2π).
        let h = g.half_kernel(40 * sigma as usize);
        let gain = h[0] + 2.0 * h[1..].iter().sum::<f64>();
        assert!((gain / sigma - (2.0 * std::f64::consts::PI).sqrt()).abs() < 1e-3);
    }
}

#[test]
fn filter_matches_its_kernel() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let g = RecursiveGaussian::new(3.0, 10);
    let n = 40usize;
    let (lo, hi) = (5usize, 33usize);
    let (e0, e1) = g.extent(lo, hi, n);
    let inp: Vec<[f32; 1]> = (e0..e1).map(|_| [rng.random::<f32>()]).collect();
    let mut out = vec![[0.0; 1]; hi - lo];
    g.filter(&inp, e0, &mut out, lo, hi, n);
    let h = g.half_kernel(200);
    // f32 rounding, inputs in 0..1: each of a pole's few operations per step rounds by
    // at most ε times the state, which is at most 1/(1 − |z|); the recursion carries
    // each error on, damped by |z| per step, so the state is off by at most
    // 4ε/(1 − |z|)², and the output (|A| times it, forward and backward) by twice that.
    let eps = f64::from(f32::EPSILON);
    let tolerance: f64 = g
        .poles
        .iter()
        .zip(&g.weights)
        .map(|(&(zr, zi), &(ar, ai))| {
            let z = zr.hypot(zi);
            2.0 * ar.hypot(ai) * 4.0 * eps / (1.0 - z).powi(2)
        })
        .sum();
    for (y, o) in (lo..hi).zip(&out) {
        // Block start and end bound each half of the kernel.
        let a = y / 10 * 10;
        let e = (a + 10).min(n);
        let at = |p: isize| f64::from(inp[(p - e0) as usize][0]);
        let yi = y as isize;
        let back: f64 = (0..=y - a + g.warmup)
            .map(|t| h[t] * at(yi - t as isize))
            .sum();
        let fwd: f64 = (1..=e + g.warmup - y)
            .map(|t| h[t] * at(yi + t as isize))
            .sum();
        let err = (f64::from(o[0]) - back - fwd).abs();
        assert!(err < tolerance, "y {y}: {err} over {tolerance}");
    }
}

#[test]
fn tiles_give_identical_bits() {
    let (h, w, sigma) = (83, 71, 9.0);
    let dsm = surface(h, w, 9, true);
    let c = FastGaussian::new(sigma, 24, 30);
    let full = highpass_tile(&whole(&dsm), (0, h), (0, w), &c);
    for (th, tw) in [(24, 24), (10, 17), (5, 71), (83, 3), (48, 36)] {
        for y0 in (0..h).step_by(th) {
            for x0 in (0..w).step_by(tw) {
                let rows = (y0, (y0 + th).min(h));
                let cols = (x0, (x0 + tw).min(w));
                let (ry, rx) = (c.y.span(rows.0, rows.1, h), c.x.span(cols.0, cols.1, w));
                let win = DsmWindow {
                    data: dsm.slice(s![ry.0..ry.1, rx.0..rx.1]),
                    row0: ry.0,
                    col0: rx.0,
                    height: h,
                    width: w,
                };
                let part = highpass_tile(&win, rows, cols, &c);
                let want = full.slice(s![rows.0..rows.1, cols.0..cols.1]);
                assert!(
                    part.iter()
                        .zip(want)
                        .all(|(p, q)| p.to_bits() == q.to_bits()),
                    "tile {th}×{tw} at ({y0}, {x0})"
                );
            }
        }
    }
}

#[test]
fn within_the_bound_of_the_exact_kernel() {
    // The last case is a site at 1800 m: the f32 filter works on heights relative to the
    // reference elevation the pipeline takes from the raster, so the altitude costs
    // nothing.
    for (base, h, w, sigma, holes) in [
        (180.0, 60, 50, 8.0, false),
        (180.0, 64, 45, 10.0, true),
        (180.0, 30, 70, 12.0, true),
        (1800.0, 64, 45, 10.0, true),
    ] {
        let dsm = surface_at(base, h, w, 3, holes);
        let reference = reference_elevation(&mut ArraySource(dsm.clone())).unwrap();
        let c = FastGaussian::square(sigma, 40).with_reference(reference);
        let got = highpass_tile(&whole(&dsm), (0, h), (0, w), &c);
        let (want, share) = direct(&dsm, sigma);
        let valid: Vec<f64> = dsm
            .iter()
            .filter(|v| !v.is_nan())
            .map(|&v| v as f64)
            .collect();
        let range = valid.iter().cloned().fold(f64::MIN, f64::max)
            - valid.iter().cloned().fold(f64::MAX, f64::min);
        let delta = c.kernel_l1_error();
        let mut worst = 0.0f64;
        for ((&g, &e), &m) in got.iter().zip(&want).zip(&share) {
            assert_eq!(g.is_nan(), e.is_nan(), "nodata pattern");
            if g.is_nan() {
                continue;
            }
            let bound = delta * range / m + 1e-5;
            let err = (g as f64 - e).abs();
            assert!(
                err <= bound,
                "σ {sigma}: error {err} m over bound {bound} m"
            );
            worst = worst.max(err);
        }
        // In practice far inside the bound: a small fraction of a millimetre here.
        assert!(worst < 1e-4, "σ {sigma}: worst error {worst} m");
    }
}

#[test]
fn flat_surface_has_no_vegetation() {
    let dsm = Array2::from_elem((40, 40), 100.0f32);
    let veg = highpass_tile(
        &whole(&dsm),
        (0, 40),
        (0, 40),
        &FastGaussian::square(9.0, 16).with_reference(100.0),
    );
    assert!(veg.iter().all(|v| v.abs() < 1e-5));
}
