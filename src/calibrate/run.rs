//! `clearsight calibrate --results` as a library call: a [`CalibrateRequest`] in, the
//! recall curve fitted to the detector's outcomes and a model file (and with a plot
//! path, an HTML plot of the fits) written out ([`CalibrateOutputs`]).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use crate::calibrate::fit::{calibrate, Calibration, Outcome};
use crate::calibrate::plot;
use crate::error::{refuse, Context, Result};
use crate::io::atomic::write_all_atomic;
use crate::io::evidence::provenance::sha256_file;
use crate::io::outcomes::{join, read_occlusion, read_results, ResultRow};
use crate::io::targets::check_targets;
use crate::model::{ObjectClass, RecallCurve, RecallModel};

pub use super::request::{CalibrateRequest, FitMethod};

/// The object height a model gets when none is given: a PFM-1's, metres.
pub const DEFAULT_HEIGHT_M: f64 = 0.02;

/// What a calibration fitted and wrote.
#[derive(Debug, Clone)]
pub struct CalibrateOutputs {
    /// The class fitted, as the model names it.
    pub class: String,
    /// Both fits, with their intervals and goodness of fit.
    pub calibration: Calibration,
    /// The files written: the model, then the plot if asked for.
    pub written: Vec<PathBuf>,
}

/// Fits the recall curve to the request's results and writes the model (and plot).
///
/// # Errors
/// Outputs that exist (without `force`) or would replace an input, a height that is
/// not positive, unreadable or invalid tables, data no curve can be fitted to, I/O
/// failures; on error no output is written.
pub fn run(r: &CalibrateRequest) -> Result<CalibrateOutputs> {
    check(r)?;
    let height_m = match r.height {
        Some(h) if h.metres() > 0.0 => h.metres(),
        Some(h) => refuse!("--height {h}: give the object's positive height, e.g. 2cm"),
        None => DEFAULT_HEIGHT_M,
    };
    let (class, outcomes) = read_outcomes(r)?;
    let c = calibrate(&outcomes).with_context(|| format!("{}", r.results.display()))?;
    let curve = match r.method {
        FitMethod::Mle => c.mle.curve,
        FitMethod::Binned => c.binned.curve,
    };
    let detector = r.detector.clone().unwrap_or_else(|| {
        format!(
            "calibrated by clearsight calibrate from {}",
            file_name(&r.results)
        )
    });
    let model = RecallModel {
        detector,
        classes: vec![ObjectClass {
            name: class.clone(),
            height_m,
            curve,
        }],
        default_class: class.clone(),
        field_calibration: None,
    };
    let text = model.to_checked_toml(Some(&provenance(r, &class, &c)?), &r.output)?;
    let mut files = vec![(r.output.clone(), text)];
    if let Some(p) = &r.plot {
        let title = format!("Recall curve: {class}, {}", model.detector);
        let sub = format!(
            "{}: {} images, {} detected",
            file_name(&r.results),
            c.n,
            c.n_detected
        );
        files.push((p.clone(), plot::html(&c, &title, &sub)));
    }
    write_all_atomic(&files)?;
    Ok(CalibrateOutputs {
        class,
        calibration: c,
        written: r.outputs(),
    })
}

/// The outputs may be written: none replaces an input, none exists (unless `force`).
fn check(r: &CalibrateRequest) -> Result<()> {
    let mut inputs: Vec<(&str, &Path)> = vec![("--results", r.results.as_path())];
    inputs.extend(r.occlusion.as_deref().map(|o| ("--occlusion", o)));
    let outputs = r.outputs();
    let outputs: Vec<&Path> = outputs.iter().map(PathBuf::as_path).collect();
    check_targets(&inputs, &outputs, r.force)
}

/// The class fitted and its outcomes, from the results (joined with the occlusion
/// table if given).
fn read_outcomes(r: &CalibrateRequest) -> Result<(String, Vec<Outcome>)> {
    let rows = read_results(&r.results, r.occlusion.is_some())?;
    let (class, rows) = pick_class(&r.results, rows, r.class.as_deref())?;
    let outcomes = match &r.occlusion {
        Some(occ) => join(&r.results, &rows, &read_occlusion(occ)?, occ)?,
        None => rows
            .iter()
            .map(|r| Outcome {
                occlusion_pct: r.occlusion_pct.unwrap_or(f64::NAN),
                detected: r.detected,
            })
            .collect(),
    };
    Ok((class, outcomes))
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Chooses the class and keeps its rows.
fn pick_class(
    path: &Path,
    rows: Vec<ResultRow>,
    wanted: Option<&str>,
) -> Result<(String, Vec<ResultRow>)> {
    let classes: BTreeSet<&str> = rows.iter().filter_map(|r| r.class.as_deref()).collect();
    let found = || classes.iter().copied().collect::<Vec<_>>().join(", ");
    match wanted {
        Some(w) if rows.iter().any(|r| r.class.is_some()) => {
            if !classes.contains(w) {
                refuse!(
                    "{}: no row has class '{w}' (classes found: {}); give one of them with --class",
                    path.display(),
                    found()
                );
            }
            let name = w.to_string();
            Ok((
                name,
                rows.into_iter()
                    .filter(|r| r.class.as_deref() == Some(w))
                    .collect(),
            ))
        }
        Some(w) => Ok((w.to_string(), rows)),
        None if classes.len() > 1 => refuse!(
            "{}: the results hold several classes ({}); choose one with --class",
            path.display(),
            found()
        ),
        None => {
            let name = classes
                .iter()
                .next()
                .map(|s| s.to_string())
                .unwrap_or_else(|| "object".into());
            Ok((name, rows))
        }
    }
}

/// The model file's `[provenance]`: the inputs and their digests, both fits, the paper's.
fn provenance(r: &CalibrateRequest, class: &str, c: &Calibration) -> Result<toml::Table> {
    let mut t = toml::Table::new();
    let mut put = |k: &str, v: toml::Value| {
        t.insert(k.to_string(), v);
    };
    let s = |v: &str| toml::Value::String(v.to_string());
    let f = toml::Value::Float;
    let pair = |lo: f64, hi: f64| toml::Value::Array(vec![f(lo), f(hi)]);
    put(
        "tool",
        s(&format!(
            "clearsight calibrate {}",
            env!("CARGO_PKG_VERSION")
        )),
    );
    put("results", s(&r.results.display().to_string()));
    put("results_sha256", s(&sha256_file(&r.results)?));
    if let Some(o) = &r.occlusion {
        put("occlusion", s(&o.display().to_string()));
        put("occlusion_sha256", s(&sha256_file(o)?));
    }
    put("class", s(class));
    put("n", toml::Value::Integer(c.n as i64));
    put("n_detected", toml::Value::Integer(c.n_detected as i64));
    put("method", s(r.method.name()));
    put("method_note", s(r.method.note()));
    put("mle_k", f(c.mle.curve.k));
    put("mle_x0", f(c.mle.curve.x0));
    put("mle_k_ci95", pair(c.mle.k_ci.lo, c.mle.k_ci.hi));
    put("mle_x0_ci95", pair(c.mle.x0_ci.lo, c.mle.x0_ci.hi));
    put("mle_interval_method", s("profile likelihood: deviance below the chi-square(1) 0.95 quantile 3.841; inf = unbounded"));
    put("mle_log_likelihood", f(c.mle.log_likelihood));
    put("binned_k", f(c.binned.curve.k));
    put("binned_x0", f(c.binned.curve.x0));
    put("binned_lse", f(c.binned.sse));
    put("binned_rmse", f(c.binned.rmse));
    put("binned_r2", f(c.binned.r2));
    put("binned_bins", toml::Value::Integer(c.binned.points as i64));
    put(
        "binned_bin_width_pct",
        f(crate::calibrate::binned::BIN_WIDTH_PCT),
    );
    put("paper_k", f(RecallCurve::PAPER.k));
    put("paper_x0", f(RecallCurve::PAPER.x0));
    Ok(t)
}
