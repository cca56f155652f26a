//! The fast version of the simulation study of `survey::remaining` (the full one is
//! `bench/remaining`): the Bayes posterior the study compares against, checked by
//! simulation, and the estimator on 40 sites of the study's generating process.

#[path = "../examples/remaining_study/process.rs"]
#[allow(dead_code)]
mod process;

use clearsight::survey::remaining::{
    rank, remaining, Finds, Hyper, Hyperprior, RankBy, Status, ZoneEvidence,
};
use process::{
    bayes_expected_remaining, clearance, draw_density, draw_items, false_positive_rate, poisson,
    simulate_site, DensityLaw, SimZone,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn the_bayes_posterior_mean_is_what_the_process_gives() {
    // A tall-vegetation zone with a nodata patch: recall 0 in 4 cells of 16.
    let mut true_p: Vec<f64> = (0..16).map(|c| 0.15 + 0.02 * c as f64).collect();
    true_p[..4].iter_mut().for_each(|p| *p = 0.0);
    let area = 120.0;
    let fp = false_positive_rate() * area;
    for (seed, law) in [(7, DensityLaw::Uniform), (8, DensityLaw::Gamma)] {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        // Σ R, Σ R², count, by detections 0..=5.
        let mut sums = [(0.0f64, 0.0f64, 0u64); 6];
        for _ in 0..400_000 {
            let d = draw_density(&mut rng, law);
            let (present, found) = draw_items(&mut rng, d, &true_p, area);
            let det = found + poisson(&mut rng, fp);
            if let Some(s) = sums.get_mut(det as usize) {
                let r = (present - found) as f64;
                s.0 += r;
                s.1 += r * r;
                s.2 += 1;
            }
        }
        for (k, &(sr, sr2, n)) in sums.iter().enumerate() {
            let n = n as f64;
            let mean = sr / n;
            let se = ((sr2 / n - mean * mean) / n).sqrt();
            let exact = bayes_expected_remaining(&true_p, area, k as u64, law);
            assert!(
                (exact - mean).abs() < 4.0 * se + 1e-3,
                "{law:?}, {k} detections: {exact} vs simulated {mean} ± {se}"
            );
        }
    }
}

/// A simulated site's zones as the estimator sees them with a perfect calibration (the
/// true field recall) and the false detections' rate per area.
fn perfectly_calibrated(sim: &[SimZone]) -> Vec<ZoneEvidence> {
    sim.iter()
        .map(|z| ZoneEvidence {
            area_m2: z.area_m2,
            detectability: vec![z.true_mean()],
            finds: Finds::with_false_rate(z.detections(), false_positive_rate(), z.area_m2)
                .unwrap(),
        })
        .collect()
}

#[test]
fn on_forty_sites_the_intervals_hold_and_the_order_clears_well() {
    let (mut zones, mut covered) = (0usize, 0usize);
    let (mut nothing, mut nothing_covered) = (0usize, 0usize);
    let (mut auc_est, mut auc_bayes, mut auc_found) = (0.0, 0.0, 0.0);
    let (mut truth, mut estimate) = (0.0, 0.0);
    for s in 0..40 {
        let sim = simulate_site(9_000 + s, 24, DensityLaw::Uniform);
        let evidence = perfectly_calibrated(&sim);
        let est = remaining(&evidence, &Hyper::EmpiricalBayes(Hyperprior::default()))
            .unwrap()
            .zones;
        for (z, e) in sim.iter().zip(&est) {
            if e.status == Status::NotImaged {
                assert_eq!(z.map_mean(), 0.0);
                continue;
            }
            let [lo, hi] = e.interval_95.unwrap();
            let inside = lo <= z.remaining() && z.remaining() <= hi;
            zones += 1;
            covered += inside as usize;
            if z.detections() == 0 {
                nothing += 1;
                nothing_covered += inside as usize;
            }
            truth += z.remaining() as f64;
            estimate += e.expected.unwrap();
        }
        let bayes: Vec<f64> = sim
            .iter()
            .map(|z| {
                bayes_expected_remaining(&z.true_p, z.area_m2, z.detections(), DensityLaw::Uniform)
                    / z.area_m2
            })
            .collect();
        let by = |v: Vec<f64>| {
            let mut o: Vec<usize> = (0..v.len()).collect();
            o.sort_by(|&a, &b| v[b].total_cmp(&v[a]).then(a.cmp(&b)));
            o
        };
        let found: Vec<f64> = sim.iter().map(|z| z.detections() as f64).collect();
        if let (Some(e), Some(b), Some(f)) = (
            clearance(&sim, &rank(&est, RankBy::RemainingPerHa), &[]),
            clearance(&sim, &by(bayes), &[]),
            clearance(&sim, &by(found), &[]),
        ) {
            auc_est += e.0;
            auc_bayes += b.0;
            auc_found += f.0;
        }
    }
    let coverage = covered as f64 / zones as f64;
    let coverage_nothing = nothing_covered as f64 / nothing as f64;
    assert!(zones > 900, "{zones}");
    assert!(
        (0.92..=0.995).contains(&coverage),
        "coverage {coverage} of {zones}"
    );
    assert!(
        coverage_nothing >= 0.92,
        "nothing found: {coverage_nothing} of {nothing}"
    );
    assert!(
        (estimate / truth - 1.0).abs() < 0.15,
        "{estimate} vs {truth}"
    );
    assert!(
        auc_est >= 0.95 * auc_bayes,
        "{auc_est} vs Bayes {auc_bayes}"
    );
    assert!(auc_est > auc_found, "{auc_est} vs found count {auc_found}");
}

/// Mean predicted and observed share of zones where anything remains, over the zones
/// whose P(at least one remains) lies in [0.2, 0.8): where a plug-in fit errs most.
fn middle_reliability(sites: std::ops::Range<u64>, plug_in: bool) -> (f64, f64, usize) {
    let (mut predicted, mut observed, mut n) = (0.0, 0.0, 0usize);
    for s in sites {
        let sim = simulate_site(s, 24, DensityLaw::Uniform);
        let evidence = perfectly_calibrated(&sim);
        let eb = Hyper::EmpiricalBayes(Hyperprior::default());
        let hyper = if plug_in {
            // The fit's maximum taken for the truth.
            Hyper::Given(remaining(&evidence, &eb).unwrap().density)
        } else {
            eb
        };
        for (z, e) in sim.iter().zip(remaining(&evidence, &hyper).unwrap().zones) {
            if let Some(p) = e.p_any.filter(|p| (0.2..0.8).contains(p)) {
                predicted += p;
                observed += (z.remaining() > 0) as u8 as f64;
                n += 1;
            }
        }
    }
    (predicted / n as f64, observed / n as f64, n)
}

#[test]
fn p_any_is_reliable_where_a_plug_in_fit_is_too_sure() {
    let (p, o, n) = middle_reliability(20_000..20_300, false);
    assert!(n > 800, "{n} zones");
    assert!(
        (p - o).abs() < 0.04,
        "predicted {p}, observed {o}, {n} zones"
    );
    // The same zones under the fit's maximum alone: too sure that something remains.
    let (pp, po, _) = middle_reliability(20_000..20_300, true);
    assert!(
        pp - po > (p - o).abs(),
        "plug-in {pp} vs {po}; mixed {p} vs {o}"
    );
}
