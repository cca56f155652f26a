//! The maximum-likelihood fit's 95 % profile intervals cover the true k and X0 of
//! simulated outcomes at about the stated rate, and the binned fit lands near them.

use clearsight::calibrate::mle::fit_logistic;
use clearsight::calibrate::{calibrate, Outcome};
use clearsight::model::RecallCurve;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 2000;
const REPS: usize = 100;

fn simulate(truth: RecallCurve, rng: &mut ChaCha8Rng) -> Vec<Outcome> {
    (0..N)
        .map(|_| {
            let f = rng.random_range(0.0..100.0);
            Outcome {
                occlusion_pct: f,
                detected: rng.random::<f64>() < truth.recall(f),
            }
        })
        .collect()
}

#[test]
fn profile_intervals_cover_known_parameters() {
    let settings = [
        RecallCurve::PAPER,
        RecallCurve { k: -0.3, x0: 50.0 },
        RecallCurve { k: -0.06, x0: 25.0 },
    ];
    for (s, truth) in settings.iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(2024);
        rng.set_stream(s as u64);
        let (mut k_in, mut x0_in) = (0, 0);
        for _ in 0..REPS {
            let fit = fit_logistic(&simulate(*truth, &mut rng)).unwrap();
            k_in += fit.k_ci.contains(truth.k) as usize;
            x0_in += fit.x0_ci.contains(truth.x0) as usize;
            assert!(fit.k_ci.lo < fit.curve.k && fit.curve.k < fit.k_ci.hi);
            assert!(fit.x0_ci.lo < fit.curve.x0 && fit.curve.x0 < fit.x0_ci.hi);
        }
        let (k_rate, x0_rate) = (k_in as f64 / REPS as f64, x0_in as f64 / REPS as f64);
        eprintln!("{truth:?}: k covered {k_rate:.2}, X0 covered {x0_rate:.2}");
        assert!(k_rate >= 0.90, "{truth:?}: k covered in {k_in}/{REPS}");
        assert!(x0_rate >= 0.90, "{truth:?}: X0 covered in {x0_in}/{REPS}");
    }
}

#[test]
fn both_fits_land_near_the_truth_on_a_large_sample() {
    let truth = RecallCurve { k: -0.15, x0: 40.0 };
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let outcomes: Vec<Outcome> = (0..5).flat_map(|_| simulate(truth, &mut rng)).collect();
    let c = calibrate(&outcomes).unwrap();
    assert_eq!(c.n, 5 * N);
    assert!(
        c.mle.k_ci.contains(truth.k) && c.mle.x0_ci.contains(truth.x0),
        "{:?}",
        c.mle
    );
    // The binned fit has no interval; it should still be close on 10 000 outcomes.
    assert!((c.binned.curve.k - truth.k).abs() < 0.03, "{:?}", c.binned);
    assert!((c.binned.curve.x0 - truth.x0).abs() < 2.0, "{:?}", c.binned);
    assert!(c.binned.r2 > 0.8 && c.binned.r2 <= 1.0);
}
