//! The simulation study of `survey::remaining` (issue 30): seeded, rerunnable, markdown
//! tables on stdout. The generating process ([`process`]) differs from the model the
//! estimator fits; the estimator is run twice on every site, once with a perfect
//! calibration (p̄ = the field recall's zone mean) and once trusting the map (p̄ = the
//! map's zone mean, above the field recall everywhere).
//!
//! ```text
//! bench/remaining [--sites 1000] [--zones 24] [--seed 1]
//! ```

// The tables index the two estimators' figures and their counters side by side.
#![allow(clippy::needless_range_loop)]

mod process;

use clearsight::survey::remaining::{
    rank, remaining, Finds, Hyper, Hyperprior, RankBy, Remaining, Status, ZoneEvidence,
};
use process::{
    bayes_expected_remaining, clearance, false_positive_rate, simulate_site, DensityLaw, SimZone,
    ENVIRONMENTS, PRECISION,
};

/// Shares of area at which the clearance table reads the curves.
const AREA_SHARES: [f64; 3] = [0.10, 0.25, 0.50];

/// The two estimators: perfect calibration and the map as it is.
const ESTIMATORS: [&str; 2] = ["perfect calibration", "map as is"];

/// One site's estimates under both estimators.
struct SiteRun {
    zones: Vec<SimZone>,
    est: [Vec<Remaining>; 2],
    bayes: Vec<f64>,
}

/// How the estimator is told about false detections.
#[derive(Clone, Copy, PartialEq)]
enum FalseDetections {
    /// A rate per area (from QA sites): `Finds::with_false_rate`.
    Rate,
    /// A precision per detection: `Finds::thinned(detections, 0.93)`.
    Precision,
}

fn run_site(seed: u64, zones: usize, mode: FalseDetections, law: DensityLaw) -> SiteRun {
    let sim = simulate_site(seed, zones, law);
    let evidence = |perfect: bool| -> Vec<ZoneEvidence> {
        sim.iter()
            .map(|z| ZoneEvidence {
                area_m2: z.area_m2,
                detectability: vec![if perfect { z.true_mean() } else { z.map_mean() }],
                finds: match mode {
                    FalseDetections::Rate => {
                        Finds::with_false_rate(z.detections(), false_positive_rate(), z.area_m2)
                    }
                    FalseDetections::Precision => Finds::thinned(z.detections(), PRECISION),
                }
                .expect("valid finds"),
            })
            .collect()
    };
    let hyper = Hyper::EmpiricalBayes(Hyperprior::default());
    let est = [true, false].map(|perfect| {
        remaining(&evidence(perfect), &hyper)
            .expect("valid evidence")
            .zones
    });
    let bayes = sim
        .iter()
        .map(|z| bayes_expected_remaining(&z.true_p, z.area_m2, z.detections(), law))
        .collect();
    SiteRun {
        zones: sim,
        est,
        bayes,
    }
}

/// Coverage counters.
#[derive(Default, Clone, Copy)]
struct Cover {
    zones: usize,
    covered: [usize; 2],
    covered_exact: [usize; 2],
    below: [usize; 2],
}

fn pct(a: usize, b: usize) -> String {
    if b == 0 {
        "–".into()
    } else {
        format!("{:.1} %", 100.0 * a as f64 / b as f64)
    }
}

fn descending_by(values: &[f64]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(a.cmp(&b)));
    order
}

fn main() {
    let mut sites = 1000usize;
    let mut zones = 24usize;
    let mut seed = 1u64;
    let mut mode = FalseDetections::Rate;
    let mut law = DensityLaw::Uniform;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < args.len() {
        let value = args.get(i + 1).and_then(|v| v.parse::<u64>().ok());
        match (args[i].as_str(), args.get(i + 1).map(String::as_str)) {
            ("--false-detections", Some("rate")) => mode = FalseDetections::Rate,
            ("--false-detections", Some("precision")) => mode = FalseDetections::Precision,
            ("--density-law", Some("uniform")) => law = DensityLaw::Uniform,
            ("--density-law", Some("gamma")) => law = DensityLaw::Gamma,
            _ => {}
        }
        if args[i] == "--false-detections" || args[i] == "--density-law" {
            i += 2;
            continue;
        }
        match (args[i].as_str(), value) {
            ("--sites", Some(v)) => sites = v as usize,
            ("--zones", Some(v)) => zones = v as usize,
            ("--seed", Some(v)) => seed = v,
            _ => {
                eprintln!("usage: remaining_study [--sites N] [--zones N] [--seed N] [--false-detections rate|precision] [--density-law uniform|gamma]");
                std::process::exit(2);
            }
        }
        i += 2;
    }
    let runs: Vec<SiteRun> = (0..sites as u64)
        .map(|s| {
            run_site(
                seed.wrapping_mul(1_000_003).wrapping_add(s),
                zones,
                mode,
                law,
            )
        })
        .collect();

    // The process as simulated.
    let all: Vec<&SimZone> = runs.iter().flat_map(|r| &r.zones).collect();
    let present: u64 = all.iter().map(|z| z.present).sum();
    let found: u64 = all.iter().map(|z| z.found).sum();
    let fps: u64 = all.iter().map(|z| z.false_positives).sum();
    let unimaged = all.iter().filter(|z| z.map_mean() == 0.0).count();
    println!("## What remains: simulation study (seed {seed}, {sites} sites × {zones} zones)\n");
    println!(
        "Densities of the zones that hold items: {}.\n",
        match law {
            DensityLaw::Uniform => "uniform on 0–40 per 100 m²",
            DensityLaw::Gamma =>
                "a Gamma of the uniform's mean and variance (the estimator's own law)",
        }
    );
    println!(
        "False detections given to the estimator {}.\n",
        match mode {
            FalseDetections::Rate => "as their rate per area (`Finds::with_false_rate`)",
            FalseDetections::Precision => "as a precision of 93 % per detection (`Finds::thinned`)",
        }
    );
    println!(
        "{} zones ({} not imaged at all, no figure: excluded below), {} items present, {} found ({:.1} %), {} false detections ({:.1} % of detections); empty zones {:.1} %.\n",
        all.len(),
        unimaged,
        present,
        found,
        100.0 * found as f64 / present.max(1) as f64,
        fps,
        100.0 * fps as f64 / (found + fps).max(1) as f64,
        100.0 * all.iter().filter(|z| z.density == 0.0).count() as f64 / all.len() as f64,
    );
    println!(
        "| environment | map D̄ | field recall D̄ | zones | items remaining |\n|---|---|---|---|---|"
    );
    for (e, (name, _)) in ENVIRONMENTS.iter().enumerate() {
        let zs: Vec<&&SimZone> = all
            .iter()
            .filter(|z| z.env == e && z.map_mean() > 0.0)
            .collect();
        let n = zs.len().max(1) as f64;
        println!(
            "| {name} | {:.3} | {:.3} | {} | {} |",
            zs.iter().map(|z| z.map_mean()).sum::<f64>() / n,
            zs.iter().map(|z| z.true_mean()).sum::<f64>() / n,
            zs.len(),
            zs.iter().map(|z| z.remaining()).sum::<u64>()
        );
    }

    // Coverage.
    let mut by_env = vec![Cover::default(); ENVIRONMENTS.len()];
    let (mut nothing, mut empty, mut overall) =
        (Cover::default(), Cover::default(), Cover::default());
    let mut widened = [0usize; 2];
    for r in &runs {
        for (zi, z) in r.zones.iter().enumerate() {
            if r.est[0][zi].status == Status::NotImaged {
                continue;
            }
            let truth = z.remaining();
            let mut groups: Vec<&mut Cover> = vec![&mut by_env[z.env], &mut overall];
            if z.detections() == 0 {
                groups.push(&mut nothing);
            }
            if z.density == 0.0 {
                groups.push(&mut empty);
            }
            for g in groups {
                g.zones += 1;
                for k in 0..2 {
                    let e = &r.est[k][zi];
                    let [lo, hi] = e.interval_95.expect("estimated");
                    let [qlo, qhi] = e.quantiles_95.expect("estimated");
                    g.covered[k] += (lo <= truth && truth <= hi) as usize;
                    g.covered_exact[k] += (qlo <= truth && truth <= qhi) as usize;
                    g.below[k] += (truth > hi) as usize;
                }
            }
            for k in 0..2 {
                let e = &r.est[k][zi];
                widened[k] += (e.interval_95 != e.quantiles_95) as usize;
            }
        }
    }
    println!("\n### Coverage of the 95 % interval for the items remaining (target 93–99 %)\n");
    println!("`interval_95` is the reported interval; \"exact quantiles\" the 2.5–97.5 % points before widening to hold the expected value; \"above\" counts zones whose truth lies above the interval.\n");
    println!("| zones | n | {0}: interval_95 | {0}: exact quantiles | {0}: truth above | {1}: interval_95 | {1}: exact quantiles | {1}: truth above |", ESTIMATORS[0], ESTIMATORS[1]);
    println!("|---|---|---|---|---|---|---|---|");
    let row = |name: &str, c: &Cover| {
        println!(
            "| {name} | {} | {} | {} | {} | {} | {} | {} |",
            c.zones,
            pct(c.covered[0], c.zones),
            pct(c.covered_exact[0], c.zones),
            pct(c.below[0], c.zones),
            pct(c.covered[1], c.zones),
            pct(c.covered_exact[1], c.zones),
            pct(c.below[1], c.zones)
        );
    };
    for (e, (name, _)) in ENVIRONMENTS.iter().enumerate() {
        row(name, &by_env[e]);
    }
    row("nothing found (no detection)", &nothing);
    row("truly empty (density 0)", &empty);
    row("all", &overall);
    println!(
        "\nIntervals widened to hold the expected value: {} zones ({}) and {} ({}).",
        widened[0], ESTIMATORS[0], widened[1], ESTIMATORS[1]
    );

    // Reliability of P(≥ 1 remains).
    println!("\n### Reliability of P(at least one remains) (target: observed within 5 points of predicted)\n");
    let edges = [
        0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0000001,
    ];
    println!("| predicted bin | {0}: zones | {0}: mean predicted | {0}: observed | {0}: within 5 pts | {1}: zones | {1}: mean predicted | {1}: observed | {1}: within 5 pts |", ESTIMATORS[0], ESTIMATORS[1]);
    println!("|---|---|---|---|---|---|---|---|---|");
    let mut within_all = [0usize; 2];
    for w in edges.windows(2) {
        let mut cells = Vec::new();
        for k in 0..2 {
            let (mut n, mut sp, mut so) = (0usize, 0.0, 0.0);
            for r in &runs {
                for (zi, z) in r.zones.iter().enumerate() {
                    if let Some(p) = r.est[k][zi].p_any {
                        if p >= w[0] && p < w[1] {
                            n += 1;
                            sp += p;
                            so += (z.remaining() > 0) as u8 as f64;
                        }
                    }
                }
            }
            if n == 0 {
                cells.push("0 | – | – | –".to_string());
                continue;
            }
            let (mp, mo) = (sp / n as f64, so / n as f64);
            let ok = (mp - mo).abs() <= 0.05;
            within_all[k] += ok as usize;
            cells.push(format!(
                "{n} | {:.3} | {:.3} | {}",
                mp,
                mo,
                if ok { "yes" } else { "no" }
            ));
        }
        println!(
            "| [{:.2}, {:.2}) | {} | {} |",
            w[0],
            w[1].min(1.0),
            cells[0],
            cells[1]
        );
    }

    // Site totals.
    println!("\n### Site totals (target: within ±10 % of the truth)\n");
    println!("| figure | truth | {0} | {0}: error | {1} | {1}: error | {0}: sites within ±10 % | {1}: sites within ±10 % |", ESTIMATORS[0], ESTIMATORS[1]);
    println!("|---|---|---|---|---|---|---|---|");
    let total_row = |name: &str,
                     truth_of: &dyn Fn(&SimZone) -> f64,
                     est_of: &dyn Fn(&SimZone, &Remaining) -> f64| {
        let (mut t, mut e) = (0.0, [0.0; 2]);
        let mut within = [0usize; 2];
        let mut counted = 0;
        for r in &runs {
            let (mut st, mut se) = (0.0, [0.0; 2]);
            for (zi, z) in r.zones.iter().enumerate() {
                if r.est[0][zi].status == Status::NotImaged {
                    continue;
                }
                st += truth_of(z);
                for k in 0..2 {
                    se[k] += est_of(z, &r.est[k][zi]);
                }
            }
            t += st;
            if st > 0.0 {
                counted += 1;
            }
            for k in 0..2 {
                e[k] += se[k];
                within[k] += (st > 0.0 && (se[k] / st - 1.0).abs() <= 0.10) as usize;
            }
        }
        println!(
            "| {name} | {t:.0} | {:.0} | {:+.1} % | {:.0} | {:+.1} % | {} | {} |",
            e[0],
            100.0 * (e[0] / t - 1.0),
            e[1],
            100.0 * (e[1] / t - 1.0),
            pct(within[0], counted),
            pct(within[1], counted)
        );
    };
    total_row(
        "remaining (all sites)",
        &|z| z.remaining() as f64,
        &|_, e| e.expected.unwrap_or(0.0),
    );
    total_row(
        "present = true finds + remaining",
        &|z| z.present as f64,
        &|z, e| z.detections() as f64 * PRECISION + e.expected.unwrap_or(0.0),
    );
    for (env, (name, _)) in ENVIRONMENTS.iter().enumerate() {
        let label = format!("remaining, {name}");
        total_row(
            &label,
            &|z| {
                if z.env == env {
                    z.remaining() as f64
                } else {
                    0.0
                }
            },
            &|z, e| {
                if z.env == env {
                    e.expected.unwrap_or(0.0)
                } else {
                    0.0
                }
            },
        );
    }

    // Clearance gain.
    type Order = Box<dyn Fn(&SiteRun) -> Vec<usize>>;
    let orders: Vec<(&str, Order)> = vec![
        (
            "oracle (true remaining per ha)",
            Box::new(|r: &SiteRun| {
                descending_by(
                    &r.zones
                        .iter()
                        .map(|z| z.remaining() as f64 / z.area_m2)
                        .collect::<Vec<_>>(),
                )
            }),
        ),
        (
            "Bayes (true process, expected remaining per ha)",
            Box::new(|r: &SiteRun| {
                descending_by(
                    &r.zones
                        .iter()
                        .zip(&r.bayes)
                        .map(|(z, b)| b / z.area_m2)
                        .collect::<Vec<_>>(),
                )
            }),
        ),
        (
            "estimator, perfect calibration, remaining-per-ha",
            Box::new(|r: &SiteRun| rank(&r.est[0], RankBy::RemainingPerHa)),
        ),
        (
            "estimator, perfect calibration, remaining",
            Box::new(|r: &SiteRun| rank(&r.est[0], RankBy::Remaining)),
        ),
        (
            "estimator, perfect calibration, p-any",
            Box::new(|r: &SiteRun| rank(&r.est[0], RankBy::PAny)),
        ),
        (
            "estimator, map as is, remaining-per-ha",
            Box::new(|r: &SiteRun| rank(&r.est[1], RankBy::RemainingPerHa)),
        ),
        (
            "found count (detections)",
            Box::new(|r: &SiteRun| {
                descending_by(
                    &r.zones
                        .iter()
                        .map(|z| z.detections() as f64)
                        .collect::<Vec<_>>(),
                )
            }),
        ),
        (
            "(1 − D̄ map) · area",
            Box::new(|r: &SiteRun| {
                descending_by(
                    &r.zones
                        .iter()
                        .map(|z| (1.0 - z.map_mean()) * z.area_m2)
                        .collect::<Vec<_>>(),
                )
            }),
        ),
    ];
    println!("\n### Clearance gain (target: area under the curve ≥ 0.97 of the Bayes order's)\n");
    println!("Zones cleared in each order; share of the truly remaining items removed against the share of area cleared, mean over the sites where anything remains.\n");
    println!("| order | AUC | AUC / Bayes | removed at 10 % area | at 25 % | at 50 % |\n|---|---|---|---|---|---|");
    let mut results = Vec::new();
    for (name, order) in &orders {
        let (mut auc, mut at, mut n) = (0.0, [0.0; 3], 0usize);
        for r in &runs {
            if let Some((a, s)) = clearance(&r.zones, &order(r), &AREA_SHARES) {
                auc += a;
                for i in 0..3 {
                    at[i] += s[i];
                }
                n += 1;
            }
        }
        let n = n.max(1) as f64;
        results.push((name, auc / n, at.map(|x| x / n)));
    }
    let bayes = results[1].1;
    for (name, auc, at) in &results {
        println!(
            "| {name} | {auc:.4} | {:.3} | {:.1} % | {:.1} % | {:.1} % |",
            auc / bayes,
            100.0 * at[0],
            100.0 * at[1],
            100.0 * at[2]
        );
    }
    println!(
        "\nReliability bins within 5 points: {} of the non-empty bins ({}), {} ({}).",
        within_all[0], ESTIMATORS[0], within_all[1], ESTIMATORS[1]
    );
}
