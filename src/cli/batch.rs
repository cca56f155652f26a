//! `clearsight batch`: a programme's sites from one CSV, each site's report run into
//! `OUT/<site>/` as its own `clearsight report` process. Resumable (a site whose outputs
//! and inputs still verify against its manifest, made with the same options, is
//! skipped), parallel (`--jobs`), and split over machines with `--shard I/N` for a
//! Slurm job array, a Kubernetes indexed Job or GNU parallel. A failing site is
//! reported and the others go on; the exit status is the number that failed.
//!
//! The batch's own records live in `OUT/.batch/`: `plan.json` (the site list and shard
//! count every shard must agree on), `sites/<site>.json` (the options each site was
//! last made with), `logs/<site>.log` (each run's messages) and
//! `status-<I>-of-<N>.json` (what this shard did, with each site's warnings).
//!
//! A model, zones or truth given once (`--model`, or `-- --model`) serve every site
//! whose row leaves that column empty.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context};
use serde_json::{json, Value};

use clearsight::io::atomic::write_atomic;
use clearsight::io::evidence::manifest::verify_inputs_at;
use clearsight::io::sites::child_runs;
use clearsight::io::sites::sites_csv::{read_sites, shard_of, SiteRow};

use super::how::How;

/// Arguments of `clearsight batch`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The site list: CSV with columns name, dsm (or detectability), detections, and
    /// optionally zones, truth, orthomosaic, model; paths relative to the CSV's folder.
    #[arg(value_name = "SITES.csv")]
    pub sites: PathBuf,
    /// Output folder: one report folder per site, `OUT/<name>/`.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Sites run at once (each report also uses every core for its own work).
    #[arg(long, short = 'j', default_value_t = 1)]
    pub jobs: usize,
    /// Run only shard I of N (1-based): the sites in rows I, I+N, I+2N, … e.g.
    /// `--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<Shard>,
    /// Recall model (TOML) for every site whose row gives none (a row's own wins).
    /// `-- --model FILE` does the same, its path relative to the CSV's folder.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Zones for every site whose row gives none (e.g. one grid of zones shared by
    /// sites of one field); `-- --zones FILE` likewise.
    #[arg(long, value_name = "FILE")]
    pub zones: Option<PathBuf>,
    /// Validated reference items for every site whose row gives none; `-- --truth
    /// FILE` likewise.
    #[arg(long, value_name = "FILE")]
    pub truth: Option<PathBuf>,
    /// Options passed to every site's `clearsight report`, after `--` (e.g. `-- --grid 10m
    /// --sign team.key`); their paths are relative to the CSV's folder, as the CSV's are.
    #[arg(last = true, value_name = "REPORT OPTIONS")]
    pub report_args: Vec<String>,
}

/// One shard of N.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based index.
    pub index: usize,
    /// Shard count.
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("'{s}': give the shard as I/N with 1 ≤ I ≤ N, e.g. 2/8");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            i.trim().parse::<usize>().map_err(|_| bad())?,
            n.trim().parse::<usize>().map_err(|_| bad())?,
        );
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

/// The report options that are columns of the CSV and may also be given once for
/// every site whose row leaves them empty: (option, column).
const DEFAULTS: [(&str, &str); 3] = [
    ("--model", "model"),
    ("--zones", "zones"),
    ("--truth", "truth"),
];

/// The report options the CSV's columns set, which `-- …` may not repeat.
const FROM_CSV: [&str; 17] = [
    "--coco-images",
    "--names",
    "--images-crs",
    "--band",
    "--dsm",
    "--detectability",
    "--detections",
    "--zones",
    "--truth",
    "--ortho",
    "--model",
    "--site",
    "--output",
    "-o",
    "--yolo",
    "--coco",
    "--images",
];

/// What happened to one site.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    Done(f64),
    Skipped,
    Failed(String),
}

/// Sites that failed: the exit status is their number (capped at 125).
#[derive(Debug, thiserror::Error)]
#[error("{failed} of {total} sites failed (listed above; their logs are in {logs})")]
pub struct SitesFailed {
    /// Sites that failed.
    pub failed: usize,
    /// Sites this run was given.
    pub total: usize,
    /// Where the logs are.
    pub logs: String,
}

/// Runs `clearsight batch`.
///
/// # Errors
/// A bad site list, options, output folder or shard plan (nothing runs then), or
/// [`SitesFailed`] after every site was tried.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    if a.jobs == 0 {
        bail!("--jobs 0: give the number of sites to run at once, e.g. 2");
    }
    let base = match a.sites.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (defaults, report_args) = site_defaults(&a, &base)?;
    for arg in &report_args {
        let name = arg.split('=').next().unwrap_or(arg);
        // `-ox` is `-o x` to the parser.
        let name = if name.starts_with("-o") && !name.starts_with("--") {
            "-o"
        } else {
            name
        };
        if FROM_CSV.contains(&name) {
            bail!("-- {arg}: each site's {name} comes from the site list (or the batch); leave it out of the report options");
        }
    }
    let rows = read_sites(&a.sites)?;
    let out = std::path::absolute(&a.output)
        .with_context(|| format!("-o {}: cannot resolve", a.output.display()))?;
    let shard = a.shard.unwrap_or(Shard { index: 1, count: 1 });
    let batch_dir = out.join(".batch");
    for d in ["sites", "logs"] {
        std::fs::create_dir_all(batch_dir.join(d))
            .with_context(|| format!("cannot create {}", batch_dir.join(d).display()))?;
    }
    check_plan(&batch_dir, &rows, shard)?;
    let mine: Vec<&SiteRow> = rows
        .iter()
        .enumerate()
        .filter(|(i, _)| shard_of(*i, shard.count) == shard.index)
        .map(|(_, r)| r)
        .collect();
    let exe = std::env::current_exe().context("cannot find the clearsight executable")?;
    let ctx = SiteRun {
        exe,
        base,
        out: out.clone(),
        batch_dir: batch_dir.clone(),
        report_args,
        defaults,
        force: how.force,
        threads: (a.jobs > 1 && std::env::var_os("RAYON_NUM_THREADS").is_none()).then(|| {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            (cores / a.jobs).max(1)
        }),
    };
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; mine.len()]);
    std::thread::scope(|s| {
        for _ in 0..a.jobs.min(mine.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= mine.len() || child_runs::stopping() {
                    break;
                }
                let outcome = run_site(&ctx, mine[i]);
                if child_runs::stopping() {
                    // Interrupted: the signal handler ends the process once every
                    // site's run has stopped; nothing more is reported or recorded.
                    break;
                }
                let k = finished.fetch_add(1, Ordering::SeqCst) + 1;
                report_line(mine[i], &outcome, k, mine.len(), &ctx);
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(outcome);
            });
        }
    });
    while child_runs::stopping() {
        // The signal handler exits the process with 130/143 once the sites' runs have
        // stopped: the batch must not finish first with another status.
        std::thread::park();
    }
    let results = results.into_inner().unwrap_or_else(|e| e.into_inner());
    let count = |f: fn(&Outcome) -> bool| results.iter().flatten().filter(|o| f(o)).count();
    let (done, skipped, failed) = (
        count(|o| matches!(o, Outcome::Done(_))),
        count(|o| matches!(o, Outcome::Skipped)),
        count(|o| matches!(o, Outcome::Failed(_))),
    );
    write_status(&out, &batch_dir, shard, &mine, &results)?;
    if !how.quiet {
        eprintln!(
            "{} sites{}: {done} run, {skipped} skipped (outputs verify), {failed} failed",
            mine.len(),
            if shard.count > 1 {
                format!(" of shard {}/{}", shard.index, shard.count)
            } else {
                String::new()
            }
        );
    }
    if failed > 0 {
        return Err(SitesFailed {
            failed,
            total: mine.len(),
            logs: batch_dir.join("logs").display().to_string(),
        }
        .into());
    }
    Ok(())
}

/// What every site's run needs.
struct SiteRun {
    exe: PathBuf,
    base: PathBuf,
    out: PathBuf,
    batch_dir: PathBuf,
    report_args: Vec<String>,
    /// Files for rows that leave their column empty.
    defaults: SiteDefaults,
    force: bool,
    threads: Option<usize>,
}

/// (column, path as the site's report takes it) for rows that leave the column empty.
type SiteDefaults = Vec<(&'static str, String)>;

/// The per-site defaults (`--model`, `--zones`, `--truth`, given to the batch or after
/// `--`) and the report options left once they are taken out. A batch option's path is
/// relative to the current folder, one after `--` to the CSV's, as the CSV's own are.
///
/// # Errors
/// An option given both ways, without its value, or naming no file.
fn site_defaults(a: &Args, base: &Path) -> anyhow::Result<(SiteDefaults, Vec<String>)> {
    let mut defaults: SiteDefaults = Vec::new();
    for ((opt, col), given) in DEFAULTS.iter().zip([&a.model, &a.zones, &a.truth]) {
        if let Some(p) = given {
            if !p.is_file() {
                bail!("{opt} {}: no such file", p.display());
            }
            let abs = std::path::absolute(p)
                .with_context(|| format!("{opt} {}: cannot resolve", p.display()))?;
            defaults.push((col, abs.display().to_string()));
        }
    }
    let mut rest = Vec::new();
    let mut args = a.report_args.iter();
    while let Some(arg) = args.next() {
        let (name, inline) = match arg.split_once('=') {
            Some((n, v)) => (n, Some(v.to_string())),
            None => (arg.as_str(), None),
        };
        let Some((opt, col)) = DEFAULTS.iter().find(|(o, _)| *o == name) else {
            rest.push(arg.clone());
            continue;
        };
        let Some(value) = inline.or_else(|| args.next().cloned()) else {
            bail!("-- {opt}: give its file, e.g. -- {opt} FILE");
        };
        if defaults.iter().any(|(c, _)| c == col) {
            bail!("{opt} is given twice (to the batch and after --); give it once");
        }
        if !base.join(&value).is_file() {
            bail!(
                "-- {opt} {value}: no such file (looked for {}; paths after -- are relative to the CSV's folder)",
                base.join(&value).display()
            );
        }
        defaults.push((col, value));
    }
    Ok((defaults, rest))
}

/// Checks this run against the plan the batch's first run recorded, or records it:
/// shards of different counts, or of a changed site list, would run sites twice or
/// never.
fn check_plan(batch_dir: &Path, rows: &[SiteRow], shard: Shard) -> anyhow::Result<()> {
    let path = batch_dir.join("plan.json");
    let names: Vec<&str> = rows.iter().map(|r| r.name.as_str()).collect();
    let plan = json!({"shards": shard.count, "sites": names});
    let text = serde_json::to_string_pretty(&plan)? + "\n";
    if shard.count > 1 {
        // The first shard to start records the plan, whole: written aside, then linked
        // into place, which fails when another shard was first. The others must agree.
        let aside = batch_dir.join(format!(".plan-{}.json", std::process::id()));
        std::fs::write(&aside, &text)
            .with_context(|| format!("cannot write {}", aside.display()))?;
        let linked = std::fs::hard_link(&aside, &path);
        let _ = std::fs::remove_file(&aside);
        match linked {
            Ok(()) => return Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => bail!("cannot write {}: {e}", path.display()),
        }
    }
    if let Ok(bytes) = std::fs::read(&path) {
        let old: Value = serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: not JSON; remove it", path.display()))?;
        let old_n = old["shards"].as_u64().unwrap_or(1) as usize;
        if shard.count > 1 || old_n > 1 {
            if old_n != shard.count {
                bail!(
                    "{}: this output is split into {old_n} shards; --shard {}/{} would overlap them and run sites twice. Give --shard I/{old_n}, or a new -o folder (or remove {} once no shard runs)",
                    path.display(),
                    shard.index,
                    shard.count,
                    path.display()
                );
            }
            let appended = old["sites"].as_array().is_some_and(|o| {
                o.len() <= names.len() && o.iter().zip(&names).all(|(a, b)| a == b)
            });
            if appended && old_n == shard.count {
                // Round robin keeps every earlier row in its shard: the new rows are
                // simply more work for the shards they fall to.
                write_atomic(&path, text.as_bytes())?;
                return Ok(());
            }
            if old["sites"] != plan["sites"] {
                bail!(
                    "{}: the site list changed since the other shards started, so shards would overlap; finish with the list they used, or start a new -o folder (or remove {} once no shard runs)",
                    path.display(),
                    path.display()
                );
            }
            return Ok(());
        }
    }
    write_atomic(&path, text.as_bytes())?;
    Ok(())
}

/// The report's command line for a site (after `clearsight -q`).
fn site_args(ctx: &SiteRun, row: &SiteRow) -> Vec<String> {
    let mut v = vec!["report".to_string()];
    let defaults = ctx
        .defaults
        .iter()
        .filter(|(c, _)| row.file(c).is_none())
        .map(|(c, p)| (*c, p.clone()));
    for (col, path) in row.files.iter().cloned().chain(defaults) {
        let opt = match col {
            "orthomosaic" => "--ortho",
            "dsm" => "--dsm",
            "detectability" => "--detectability",
            "detections" => "--detections",
            "zones" => "--zones",
            "truth" => "--truth",
            _ => "--model",
        };
        v.push(opt.into());
        v.push(path);
    }
    v.push("--site".into());
    v.push(row.name.clone());
    v.push("-o".into());
    v.push(ctx.out.join(&row.name).display().to_string());
    v.extend(ctx.report_args.iter().cloned());
    v
}

fn run_site(ctx: &SiteRun, row: &SiteRow) -> Outcome {
    if let Some(p) = row.problem(&ctx.base) {
        return Outcome::Failed(format!("line {}: {p}", row.line));
    }
    let args = site_args(ctx, row);
    let record_path = ctx
        .batch_dir
        .join("sites")
        .join(format!("{}.json", row.name));
    // The output folder is left out: OUT spelled another way, or mounted elsewhere on
    // another node, is the same site.
    let recorded: Vec<&String> = args
        .iter()
        .enumerate()
        .filter(|(i, a)| *a != "-o" && !(*i > 0 && args[*i - 1] == "-o"))
        .map(|(_, a)| a)
        .collect();
    let record = json!({"clearsight": env!("CARGO_PKG_VERSION"), "args": recorded});
    let previous: Option<Value> = std::fs::read(&record_path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let site_dir = ctx.out.join(&row.name);
    if previous.as_ref() == Some(&record)
        && verify_inputs_at(&site_dir, Some(&ctx.base)).is_ok_and(|v| v.is_intact())
        && extras_present(&site_dir, &ctx.report_args)
    {
        return Outcome::Skipped;
    }
    let log_path = ctx.batch_dir.join("logs").join(format!("{}.log", row.name));
    let log = match std::fs::File::create(&log_path) {
        Ok(f) => f,
        Err(e) => return Outcome::Failed(format!("cannot write {}: {e}", log_path.display())),
    };
    let mut cmd = Command::new(&ctx.exe);
    cmd.arg("-q");
    // The batch made this folder before: its outputs are the batch's to replace.
    if ctx.force || previous.is_some() {
        cmd.arg("--force");
    }
    cmd.args(&args)
        .current_dir(&ctx.base)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(log);
    if let Some(t) = ctx.threads {
        cmd.env("RAYON_NUM_THREADS", t.to_string());
    }
    let start = Instant::now();
    let mut child = match child_runs::spawn(&mut cmd) {
        Ok(Some(c)) => c,
        Ok(None) => return Outcome::Failed("not started: the batch was interrupted".into()),
        Err(e) => return Outcome::Failed(format!("cannot start {}: {e}", ctx.exe.display())),
    };
    let status = child.wait();
    child_runs::finished(child.id());
    match status {
        Ok(s) if s.success() => {
            let text = serde_json::to_string_pretty(&record).unwrap_or_default() + "\n";
            match write_atomic(&record_path, text.as_bytes()) {
                Ok(()) => Outcome::Done(start.elapsed().as_secs_f64()),
                Err(e) => Outcome::Failed(e.to_string()),
            }
        }
        Ok(s) => Outcome::Failed(format!(
            "{} ({}; log: {})",
            last_error(&log_path),
            s.code()
                .map_or_else(|| "ended by a signal".to_string(), |c| format!("exit {c}")),
            log_path.display()
        )),
        Err(e) => Outcome::Failed(format!("cannot wait for its report: {e}")),
    }
}

/// Whether what the report options add beside the manifest is there: the signature
/// with `--sign`, the bag's tag files with `--bagit` (the manifest does not list them).
fn extras_present(site_dir: &Path, report_args: &[String]) -> bool {
    let has = |o: &str| {
        report_args
            .iter()
            .any(|a| a == o || a.starts_with(&format!("{o}=")))
    };
    let manifest = clearsight::io::evidence::manifest::manifest_path(site_dir);
    let signed = !has("--sign") || manifest.with_file_name("manifest.json.minisig").is_file();
    let bagged = !has("--bagit")
        || clearsight::io::evidence::bagit::TAG_FILES
            .iter()
            .all(|t| site_dir.join(t).is_file());
    signed && bagged
}

/// The last error line of a site's log.
fn last_error(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    text.lines()
        .rev()
        .find(|l| l.contains("error:"))
        .or_else(|| text.lines().rev().find(|l| !l.trim().is_empty()))
        .map_or_else(
            || "its report failed without a message".to_string(),
            |l| l.trim_start_matches("clearsight: error: ").to_string(),
        )
}

/// The warnings a site's report recorded in its summary.json (a bag's in data/);
/// `None` when there is no readable summary.
fn site_warnings(site_dir: &Path) -> Option<Vec<String>> {
    let summary = [
        site_dir.join("summary.json"),
        site_dir.join("data/summary.json"),
    ]
    .into_iter()
    .find(|p| p.is_file())?;
    let doc: Value = serde_json::from_slice(&std::fs::read(summary).ok()?).ok()?;
    Some(
        doc["warnings"]
            .as_array()?
            .iter()
            .filter_map(|w| w.as_str().map(str::to_string))
            .collect(),
    )
}

/// ` (3 warnings: see OUT/.batch/status-1-of-1.json)`, or nothing.
fn warning_count(site_dir: &Path) -> String {
    match site_warnings(site_dir).map_or(0, |w| w.len()) {
        0 => String::new(),
        1 => " (1 warning, in its summary.json and the batch's status file)".into(),
        n => format!(" ({n} warnings, in its summary.json and the batch's status file)"),
    }
}

fn report_line(row: &SiteRow, o: &Outcome, k: usize, n: usize, ctx: &SiteRun) {
    let dir = ctx.out.join(&row.name);
    match o {
        Outcome::Done(s) => outln!(
            "done     [{k}/{n}] {} in {s:.1} s: {}{}",
            row.name,
            dir.display(),
            warning_count(&dir)
        ),
        Outcome::Skipped => outln!(
            "skipped  [{k}/{n}] {}: its outputs and inputs verify{}",
            row.name,
            warning_count(&dir)
        ),
        Outcome::Failed(why) => outln!("FAILED   [{k}/{n}] {}: {why}", row.name),
    }
}

fn write_status(
    out: &Path,
    batch_dir: &Path,
    shard: Shard,
    mine: &[&SiteRow],
    results: &[Option<Outcome>],
) -> anyhow::Result<()> {
    let sites: Vec<Value> = mine
        .iter()
        .zip(results)
        .map(|(r, o)| {
            let (status, detail) = match o {
                Some(Outcome::Done(s)) => ("done", json!(s)),
                Some(Outcome::Skipped) => ("skipped", Value::Null),
                Some(Outcome::Failed(w)) => ("failed", json!(w)),
                None => ("not run", Value::Null),
            };
            let warnings = match o {
                Some(Outcome::Done(_) | Outcome::Skipped) => {
                    site_warnings(&out.join(&r.name)).map_or(Value::Null, |w| json!(w))
                }
                _ => Value::Null,
            };
            json!({"site": r.name, "line": r.line, "status": status, "detail": detail, "warnings": warnings})
        })
        .collect();
    let status = json!({
        "shard": shard.index,
        "shards": shard.count,
        "finished": clearsight::io::evidence::provenance::timestamp(),
        "sites": sites,
    });
    let path = batch_dir.join(format!("status-{}-of-{}.json", shard.index, shard.count));
    write_atomic(
        &path,
        (serde_json::to_string_pretty(&status)? + "\n").as_bytes(),
    )?;
    Ok(())
}
