//! A programme's sites from one CSV (`clearsight batch`), each site's report run into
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
//!
//! Each site runs as a `clearsight report` child process of [`BatchRequest::program`],
//! so that a failing or interrupted site never takes the others down.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use serde::Serialize;
use serde_json::Value;

use crate::error::{refuse, Context, Result};
use crate::io::atomic::write_atomic;
use crate::io::evidence::manifest::verify_inputs_at;
use crate::io::sites::child_runs;
use crate::io::sites::sites_csv::{read_sites, shard_of, SiteRow};

/// What a batch is asked for.
#[derive(Debug, Clone)]
pub struct BatchRequest {
    /// The site list (CSV).
    pub sites: PathBuf,
    /// Output folder: one report folder per site.
    pub output: PathBuf,
    /// Sites run at once (≥ 1).
    pub jobs: usize,
    /// Only this shard's sites.
    pub shard: Option<Shard>,
    /// Model for every site whose row gives none.
    pub model: Option<PathBuf>,
    /// Zones for every site whose row gives none.
    pub zones: Option<PathBuf>,
    /// Truth for every site whose row gives none.
    pub truth: Option<PathBuf>,
    /// Options passed to every site's report.
    pub report_args: Vec<String>,
    /// Replace outputs that exist.
    pub force: bool,
    /// The `clearsight` program each site's report runs in.
    pub program: PathBuf,
}

/// What a batch did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BatchDone {
    /// This shard's sites.
    pub total: usize,
    /// Sites run.
    pub done: usize,
    /// Sites skipped (their outputs verify).
    pub skipped: usize,
    /// Sites that failed.
    pub failed: usize,
    /// The shard run.
    pub shard: Shard,
    /// Where the sites' logs are.
    pub logs: PathBuf,
}

/// One site's end, as it is told to the caller while the others run.
#[derive(Debug, Clone, Copy)]
pub struct SiteEnd<'a> {
    /// The site's row.
    pub row: &'a SiteRow,
    /// What happened.
    pub outcome: &'a Outcome,
    /// Sites finished so far, this one included.
    pub finished: usize,
    /// This shard's sites.
    pub total: usize,
    /// Its output folder.
    pub dir: &'a Path,
}

/// The batch's records of plan.json: the shard count and the site list.
#[derive(Debug, Clone, Serialize)]
struct PlanRecord<'a> {
    shards: usize,
    sites: Vec<&'a str>,
}

/// `sites/<site>.json`: the options a site was last made with.
#[derive(Debug, Clone, Serialize)]
struct SiteRecord<'a> {
    clearsight: &'static str,
    args: Vec<&'a String>,
}

/// A site's line in the status file.
#[derive(Debug, Clone, Serialize)]
struct SiteStatus<'a> {
    site: &'a str,
    line: u64,
    status: &'static str,
    detail: Option<Detail<'a>>,
    warnings: Option<Vec<String>>,
}

/// The seconds a site took, or why it failed.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
enum Detail<'a> {
    Seconds(f64),
    Why(&'a str),
}

/// `status-<I>-of-<N>.json`: what a shard did.
#[derive(Debug, Clone, Serialize)]
struct StatusRecord<'a> {
    shard: usize,
    shards: usize,
    finished: String,
    sites: Vec<SiteStatus<'a>>,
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
pub enum Outcome {
    /// Run, in this many seconds.
    Done(f64),
    /// Skipped: its outputs and inputs verify.
    Skipped,
    /// Failed, with the reason.
    Failed(String),
}

/// Runs every site of this shard, `jobs` at once, telling `on_site` of each as it
/// ends, and records the shard's status.
///
/// # Errors
/// A bad site list, options, output folder or shard plan (nothing runs then), or a
/// status file that cannot be written.
pub fn run(a: &BatchRequest, on_site: &(dyn Fn(SiteEnd) + Sync)) -> Result<BatchDone> {
    let (ctx, rows, shard) = prepare(a)?;
    let mine: Vec<&SiteRow> = rows
        .iter()
        .enumerate()
        .filter(|(i, _)| shard_of(*i, shard.count) == shard.index)
        .map(|(_, r)| r)
        .collect();
    let results = run_sites(&ctx, &mine, a.jobs, on_site);
    let count = |f: fn(&Outcome) -> bool| results.iter().flatten().filter(|o| f(o)).count();
    write_status(&ctx.out, &ctx.batch_dir, shard, &mine, &results)?;
    Ok(BatchDone {
        total: mine.len(),
        done: count(|o| matches!(o, Outcome::Done(_))),
        skipped: count(|o| matches!(o, Outcome::Skipped)),
        failed: count(|o| matches!(o, Outcome::Failed(_))),
        shard,
        logs: ctx.batch_dir.join("logs"),
    })
}

/// Checks the request and the shard plan, reads the site list, makes the batch's
/// folders: what every site's run needs, the rows, the shard.
fn prepare(a: &BatchRequest) -> Result<(SiteRun, Vec<SiteRow>, Shard)> {
    if a.jobs == 0 {
        refuse!("--jobs 0: give the number of sites to run at once, e.g. 2");
    }
    let base = match a.sites.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (defaults, report_args) = site_defaults(a, &base)?;
    for arg in &report_args {
        let name = arg.split('=').next().unwrap_or(arg);
        // `-ox` is `-o x` to the parser.
        let name = if name.starts_with("-o") && !name.starts_with("--") {
            "-o"
        } else {
            name
        };
        if FROM_CSV.contains(&name) {
            refuse!("-- {arg}: each site's {name} comes from the site list (or the batch); leave it out of the report options");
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
    let ctx = SiteRun {
        exe: a.program.clone(),
        base,
        out,
        batch_dir,
        report_args,
        defaults,
        force: a.force,
        threads: (a.jobs > 1 && std::env::var_os("RAYON_NUM_THREADS").is_none()).then(|| {
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            (cores / a.jobs).max(1)
        }),
    };
    Ok((ctx, rows, shard))
}

/// Runs `mine`, `jobs` at once; each site's outcome (none for those an interruption
/// stopped).
fn run_sites(
    ctx: &SiteRun,
    mine: &[&SiteRow],
    jobs: usize,
    on_site: &(dyn Fn(SiteEnd) + Sync),
) -> Vec<Option<Outcome>> {
    let next = AtomicUsize::new(0);
    let finished = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Outcome>>> = Mutex::new(vec![None; mine.len()]);
    std::thread::scope(|s| {
        for _ in 0..jobs.min(mine.len().max(1)) {
            s.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= mine.len() || child_runs::stopping() {
                    break;
                }
                let outcome = run_site(ctx, mine[i]);
                if child_runs::stopping() {
                    // Interrupted: the signal handler ends the process once every
                    // site's run has stopped; nothing more is reported or recorded.
                    break;
                }
                let k = finished.fetch_add(1, Ordering::SeqCst) + 1;
                on_site(SiteEnd {
                    row: mine[i],
                    outcome: &outcome,
                    finished: k,
                    total: mine.len(),
                    dir: &ctx.out.join(&mine[i].name),
                });
                results.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(outcome);
            });
        }
    });
    while child_runs::stopping() {
        // The signal handler exits the process with 130/143 once the sites' runs have
        // stopped: the batch must not finish first with another status.
        std::thread::park();
    }
    results.into_inner().unwrap_or_else(|e| e.into_inner())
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
fn site_defaults(a: &BatchRequest, base: &Path) -> Result<(SiteDefaults, Vec<String>)> {
    let mut defaults: SiteDefaults = Vec::new();
    for ((opt, col), given) in DEFAULTS.iter().zip([&a.model, &a.zones, &a.truth]) {
        if let Some(p) = given {
            if !p.is_file() {
                refuse!("{opt} {}: no such file", p.display());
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
            refuse!("-- {opt}: give its file, e.g. -- {opt} FILE");
        };
        if defaults.iter().any(|(c, _)| c == col) {
            refuse!("{opt} is given twice (to the batch and after --); give it once");
        }
        if !base.join(&value).is_file() {
            refuse!(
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
fn check_plan(batch_dir: &Path, rows: &[SiteRow], shard: Shard) -> Result<()> {
    let path = batch_dir.join("plan.json");
    let names: Vec<&str> = rows.iter().map(|r| r.name.as_str()).collect();
    let plan = PlanRecord {
        shards: shard.count,
        sites: names.clone(),
    };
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
            Err(e) => refuse!("cannot write {}: {e}", path.display()),
        }
    }
    if let Ok(bytes) = std::fs::read(&path) {
        let old: Value = serde_json::from_slice(&bytes)
            .with_context(|| format!("{}: not JSON; remove it", path.display()))?;
        let old_n = old["shards"].as_u64().unwrap_or(1) as usize;
        if shard.count > 1 || old_n > 1 {
            if old_n != shard.count {
                refuse!(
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
            if old["sites"] != serde_json::to_value(&plan.sites)? {
                refuse!(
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

/// Runs one site's report, or skips it when its outputs verify and its options are
/// those it was made with.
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
    let record = SiteRecord {
        clearsight: env!("CARGO_PKG_VERSION"),
        args: recorded,
    };
    let record_value = serde_json::to_value(&record).ok();
    let previous: Option<Value> = std::fs::read(&record_path)
        .ok()
        .and_then(|b| serde_json::from_slice(&b).ok());
    let site_dir = ctx.out.join(&row.name);
    if previous.is_some()
        && previous == record_value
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
    let manifest = crate::io::evidence::manifest::manifest_path(site_dir);
    let signed = !has("--sign") || manifest.with_file_name("manifest.json.minisig").is_file();
    let bagged = !has("--bagit")
        || crate::io::evidence::bagit::TAG_FILES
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
pub fn warning_count(site_dir: &Path) -> String {
    match site_warnings(site_dir).map_or(0, |w| w.len()) {
        0 => String::new(),
        1 => " (1 warning, in its summary.json and the batch's status file)".into(),
        n => format!(" ({n} warnings, in its summary.json and the batch's status file)"),
    }
}

/// Writes this shard's status file: each site's outcome and warnings.
fn write_status(
    out: &Path,
    batch_dir: &Path,
    shard: Shard,
    mine: &[&SiteRow],
    results: &[Option<Outcome>],
) -> Result<()> {
    let sites: Vec<SiteStatus> = mine
        .iter()
        .zip(results)
        .map(|(r, o)| {
            let (status, detail) = match o {
                Some(Outcome::Done(s)) => ("done", Some(Detail::Seconds(*s))),
                Some(Outcome::Skipped) => ("skipped", None),
                Some(Outcome::Failed(w)) => ("failed", Some(Detail::Why(w))),
                None => ("not run", None),
            };
            let warnings = match o {
                Some(Outcome::Done(_) | Outcome::Skipped) => site_warnings(&out.join(&r.name)),
                _ => None,
            };
            SiteStatus {
                site: &r.name,
                line: r.line,
                status,
                detail,
                warnings,
            }
        })
        .collect();
    let status = StatusRecord {
        shard: shard.index,
        shards: shard.count,
        finished: crate::io::evidence::provenance::timestamp(),
        sites,
    };
    let path = batch_dir.join(format!("status-{}-of-{}.json", shard.index, shard.count));
    write_atomic(
        &path,
        (serde_json::to_string_pretty(&status)? + "\n").as_bytes(),
    )?;
    Ok(())
}
