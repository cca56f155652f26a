//! `clearsight calibrate --field DIR … | --field-table CSV`: the map calibrated against
//! field truth, pooled over sites; writes the base model with a `[field_calibration]`
//! table, and with `--plot` the calibration's page. The work is
//! [`clearsight::field::run`]'s; this file asks for it and prints.

use clearsight::field::refit::Refits;
use clearsight::field::run::{FieldCalibrationRequest, FieldOutputs, FieldTruth};

use super::calibrate::Args;
use super::how::How;
use super::progress::Shown;

/// Runs a field calibration.
///
/// # Errors
/// Unreadable, tampered or truthless folders, mismatched models, a bad table, data no
/// calibration fits; nothing is written then.
pub fn run(a: &Args, how: How) -> anyhow::Result<()> {
    let request = FieldCalibrationRequest {
        truth: match &a.field_table {
            Some(t) => FieldTruth::Table(t.clone()),
            None => FieldTruth::Reports(a.field.clone()),
        },
        model: a.model.clone(),
        draws: a.draws,
        refits: match a.exact_refits {
            true => Refits::Exact,
            false => Refits::OneStep,
        },
        output: a.output.clone(),
        plot: a.plot.clone(),
        force: how.force,
    };
    let made = clearsight::field::run::run(&request, &mut Shown::new(how.quiet))?;
    print_summary(&made);
    if !how.quiet {
        for p in &made.written {
            eprintln!("wrote {}", p.display());
        }
    }
    super::print_warnings(&made.calibration.warnings, how.quiet, None);
    Ok(())
}

/// The calibration on stdout: the forms compared, the one chosen and its parameters,
/// the detections' precision, each site left out in turn.
fn print_summary(made: &FieldOutputs) {
    let cal = &made.calibration;
    outln!(
        "field calibration: {} sites, {} reference items, {} found",
        cal.sites,
        cal.items,
        cal.found
    );
    for s in &cal.selection {
        outln!(
            "  {:<15} held-out log-likelihood {}",
            s.form.name(),
            s.held_out_log_likelihood
                .map_or("—".into(), |l| format!("{l:.1}"))
        );
    }
    outln!("chosen: {}: {}", cal.method.name(), cal.reason);
    for (i, name) in cal.parameters.iter().enumerate() {
        outln!(
            "  {name} = {:.4} ± {:.4}",
            cal.coefficients[i],
            cal.covariance[i][i].max(0.0).sqrt()
        );
    }
    outln!(
        "  tau = {:.3} (95 % {:.3}–{:.3}), spread between sites on the logit scale",
        cal.tau,
        cal.tau_ci95[0],
        cal.tau_ci95[1]
    );
    if cal.tau_zone_from > 0 {
        outln!(
            "  tau_zone = {:.3}, spread between the zones of a site on the logit scale (from {} QA zones)",
            cal.tau_zone,
            cal.tau_zone_from
        );
    }
    if let Some(pr) = &cal.precision {
        outln!(
            "false positives: {} of {} used detections matched a reference item; P(real) = expit({:.3} + {:.3} (score − 0.5))",
            pr.real, pr.detections, pr.coefficients[0], pr.coefficients[1]
        );
    }
    print_held_out(made);
}

/// Each site left out in turn: its count against the interval the others give.
fn print_held_out(made: &FieldOutputs) {
    let held_out = &made.held_out;
    if held_out.is_empty() {
        return;
    }
    outln!("each site left out in turn (calibrated on the others):");
    for h in held_out {
        outln!(
            "  {:<24} found {:>4} of {:>4}: expected {:>7.1}, 95 % {}–{} {}",
            made.calibration
                .bundles
                .get(h.site)
                .map_or("?", |b| b.site.as_str()),
            h.found,
            h.present,
            h.expected,
            h.interval_95[0],
            h.interval_95[1],
            if h.covered { "holds" } else { "MISSES" }
        );
    }
    outln!(
        "  the interval holds the count at {} of {} sites",
        held_out.iter().filter(|h| h.covered).count(),
        held_out.len()
    );
}
