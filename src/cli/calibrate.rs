//! `clearsight calibrate`: fit a detector's recall curve to its results on occluded
//! images and write a model file for `detectability --model`; or, with `--field` or
//! `--field-table`, calibrate the map against field truth ([`super::calibrate_field`]).

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use anyhow::Context;
use clearsight::calibrate::{calibrate, plot, Calibration, Outcome};
use clearsight::io::atomic::PendingFile;
use clearsight::io::outcomes::{join, read_occlusion, read_results, ResultRow};
use clearsight::model::{ObjectClass, RecallCurve, RecallModel};
use clearsight::units::Length;

/// Which fit goes into the model file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Method {
    /// Maximum-likelihood logistic fit on the raw 0/1 outcomes.
    Mle,
    /// The paper's least squares on 1 % bin means.
    Binned,
}

/// Arguments of `clearsight calibrate`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Detector results (CSV): one row per image with occlusion_pct (0–100) and detected
    /// (0/1); optional score, class, file.
    #[arg(long, required_unless_present_any = ["field", "field_table"], conflicts_with_all = ["field", "field_table"])]
    pub results: Option<PathBuf>,
    /// A report folder made with --truth: field truth to calibrate the map on (repeat for
    /// every QA site; the folders' manifests are verified first).
    #[arg(long, value_name = "DIR", conflicts_with = "field_table")]
    pub field: Vec<PathBuf>,
    /// Aggregated field results (CSV, one row per site or environment:
    /// name,predicted,hv_m,found,present), e.g. the paper's Table 1.
    #[arg(long = "field-table", value_name = "CSV")]
    pub field_table: Option<PathBuf>,
    /// The base model a field calibration belongs to (default: the folders' own model, or
    /// the paper's for a table).
    #[arg(long, value_name = "TOML")]
    pub model: Option<PathBuf>,
    /// Draws behind the held-out check of a field calibration.
    #[arg(long, default_value_t = clearsight::survey::calibrated::DEFAULT_DRAWS)]
    pub draws: usize,
    /// Fit every held-out fold of a field calibration from scratch instead of by the
    /// checked one-step refits from the fit of all sites (slower by about the number of
    /// sites; for audits).
    #[arg(long = "exact-refits")]
    pub exact_refits: bool,
    /// occlusion.csv from `clearsight occlude`: take each image's occlusion from it,
    /// joined on the results' file column by file name.
    #[arg(long)]
    pub occlusion: Option<PathBuf>,
    /// Object class: only rows of this class are fitted (with a class column); the class
    /// name in the model. Default: the one class in the results, else "object".
    #[arg(long)]
    pub class: Option<String>,
    /// Object height Ho for the model (metres, or with a unit: 2cm). Default 2cm (PFM-1).
    #[arg(long, value_name = "LENGTH")]
    pub height: Option<Length>,
    /// Detector description written into the model.
    #[arg(long)]
    pub detector: Option<String>,
    /// Which fit to write.
    #[arg(long, value_enum, default_value_t = Method::Mle)]
    pub method: Method,
    /// Model file to write (TOML).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write a self-contained HTML plot of the fits here.
    #[arg(long, value_name = "HTML")]
    pub plot: Option<PathBuf>,
}

/// Runs `clearsight calibrate --results RESULTS` (`--field` runs go to
/// [`super::calibrate_field::run`]).
///
/// # Errors
/// Unreadable or invalid tables, data no curve can be fitted to, I/O failures; on error
/// no output is written.
pub fn run(a: Args, results: PathBuf, how: crate::clearsight_cli::how::How) -> anyhow::Result<()> {
    let quiet = how.quiet;
    check_outputs(&a, &results, how.force)?;
    let height_m = match a.height {
        Some(h) if h.metres() > 0.0 => h.metres(),
        Some(h) => anyhow::bail!("--height {h}: give the object's positive height, e.g. 2cm"),
        None => 0.02,
    };
    let (class, outcomes) = read_outcomes(&a, &results)?;
    let c = calibrate(&outcomes).with_context(|| format!("{}", results.display()))?;
    let curve = match a.method {
        Method::Mle => c.mle.curve,
        Method::Binned => c.binned.curve,
    };
    let detector = a.detector.clone().unwrap_or_else(|| {
        format!(
            "calibrated by clearsight calibrate from {}",
            file_name(&results)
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
    let text = model.to_toml(Some(&provenance(&a, &results, &class, &c)?));
    RecallModel::from_toml_str(&text, &a.output.display().to_string())
        .context("the model file written would not read back")?;
    let mut outputs = vec![(a.output.clone(), text)];
    if let Some(p) = &a.plot {
        let title = format!("Recall curve: {class}, {}", model.detector);
        let sub = format!(
            "{}: {} images, {} detected",
            file_name(&results),
            c.n,
            c.n_detected
        );
        outputs.push((p.clone(), plot::html(&c, &title, &sub)));
    }
    write_all(&outputs)?;
    print_report(&a, &results, &class, &c);
    if a.height.is_none() && !quiet {
        eprintln!("no --height given: the model assumes 2 cm (PFM-1); set --height to your object's height");
    }
    Ok(())
}

fn check_outputs(a: &Args, results: &Path, force: bool) -> anyhow::Result<()> {
    let mut inputs: Vec<(&str, &std::path::Path)> = vec![("--results", results)];
    if let Some(o) = &a.occlusion {
        inputs.push(("--occlusion", o.as_path()));
    }
    let outputs: Vec<&std::path::Path> = std::iter::once(a.output.as_path())
        .chain(a.plot.as_deref())
        .collect();
    Ok(clearsight::io::targets::check_targets(
        &inputs, &outputs, force,
    )?)
}

/// The class fitted and its outcomes, from the results (joined with --occlusion if given).
fn read_outcomes(a: &Args, results: &Path) -> anyhow::Result<(String, Vec<Outcome>)> {
    let rows = read_results(results, a.occlusion.is_some())?;
    let (class, rows) = pick_class(results, rows, a.class.as_deref())?;
    let outcomes = match &a.occlusion {
        Some(occ) => join(results, &rows, &read_occlusion(occ)?, occ)?,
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

/// Writes every file to a temporary beside it, then renames them all: on an error
/// none of the targets is touched.
pub(super) fn write_all(outputs: &[(PathBuf, String)]) -> anyhow::Result<()> {
    let mut pending = Vec::new();
    for (target, body) in outputs {
        let f = PendingFile::new(target)?;
        std::fs::write(f.path(), body)
            .with_context(|| format!("cannot write {}", target.display()))?;
        pending.push(f);
    }
    for f in pending {
        f.commit()?;
    }
    Ok(())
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
) -> anyhow::Result<(String, Vec<ResultRow>)> {
    let classes: BTreeSet<&str> = rows.iter().filter_map(|r| r.class.as_deref()).collect();
    let found = || classes.iter().copied().collect::<Vec<_>>().join(", ");
    match wanted {
        Some(w) if rows.iter().any(|r| r.class.is_some()) => {
            if !classes.contains(w) {
                anyhow::bail!(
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
        None if classes.len() > 1 => anyhow::bail!(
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

fn sha256(path: &Path) -> anyhow::Result<String> {
    Ok(clearsight::io::evidence::provenance::sha256_file(path)?)
}

fn provenance(
    a: &Args,
    results: &Path,
    class: &str,
    c: &Calibration,
) -> anyhow::Result<toml::Table> {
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
    put("results", s(&results.display().to_string()));
    put("results_sha256", s(&sha256(results)?));
    if let Some(o) = &a.occlusion {
        put("occlusion", s(&o.display().to_string()));
        put("occlusion_sha256", s(&sha256(o)?));
    }
    put("class", s(class));
    put("n", toml::Value::Integer(c.n as i64));
    put("n_detected", toml::Value::Integer(c.n_detected as i64));
    let (method, note) = match a.method {
        Method::Mle => ("mle", "maximum-likelihood logistic regression on the raw 0/1 outcomes (Newton's method), logit = k*F - k*X0"),
        Method::Binned => ("binned", "paper's least squares (Levenberg-Marquardt) of the sigmoid on mean detection per 1 % occlusion bin"),
    };
    put("method", s(method));
    put("method_note", s(note));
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
        f(clearsight::calibrate::binned::BIN_WIDTH_PCT),
    );
    put("paper_k", f(RecallCurve::PAPER.k));
    put("paper_x0", f(RecallCurve::PAPER.x0));
    Ok(t)
}

fn print_report(a: &Args, results: &Path, class: &str, c: &Calibration) {
    let (m, b) = (&c.mle, &c.binned);
    outln!(
        "{}: {} images, {} detected, class {class}",
        results.display(),
        c.n,
        c.n_detected
    );
    outln!(
        "binned least squares (paper): k = {:.6}, X0 = {:.4} %, LSE (sum of squared residuals) = {:.4}, R² = {:.4}, {} bins of 1 %",
        b.curve.k, b.curve.x0, b.sse, b.r2, b.points
    );
    outln!(
        "maximum likelihood:           k = {:.6} (95 % {:.6} … {:.6}), X0 = {:.4} % (95 % {:.4} … {:.4}), profile likelihood",
        m.curve.k, m.k_ci.lo, m.k_ci.hi, m.curve.x0, m.x0_ci.lo, m.x0_ci.hi
    );
    let which = match a.method {
        Method::Mle => "maximum-likelihood",
        Method::Binned => "binned least-squares",
    };
    outln!("wrote {} ({which} fit)", a.output.display());
    if let Some(p) = &a.plot {
        outln!("wrote {}", p.display());
    }
}
