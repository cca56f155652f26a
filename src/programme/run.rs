//! `clearsight programme` as a library call: a [`ProgrammeRequest`] in, the report
//! folders verified and read, their zones ranked together and field recall pooled, and
//! index.html, zones.geojson, zones.gpkg and summary.json staged out
//! ([`ProgrammeOutputs`]) for the caller to commit with a manifest.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{refuse, Context, Result};
use crate::io::atomic::NewFolders;
use crate::io::evidence::manifest::manifest_path;
use crate::io::evidence::provenance::timestamp;
use crate::io::sites::site_folder::{read_site_folder, report_folders, FolderError, SiteFolder};
use crate::io::targets::{check_targets, file_id, same_file};
use crate::programme::contents::{Programme, Site};
use crate::programme::outputs::{self, ProgrammeOutputs};
use crate::programme::pool::{pooled_recall, SiteItems};
use crate::programme::zones::{clearance_order, Estimator, ZoneFigures};
use crate::progress::Progress;
use crate::survey::qa::QaParams;
use crate::text::some_of;

pub use super::request::ProgrammeRequest;

/// The files a programme writes, in its folder (the manifest's last but one).
const OUTPUTS: [&str; 5] = [
    "index.html",
    "zones.geojson",
    "zones.gpkg",
    "summary.json",
    "manifest.json",
];

impl ProgrammeRequest {
    /// The files a programme writes, in its folder.
    pub fn output_names(&self) -> Vec<&'static str> {
        let mut v = OUTPUTS.to_vec();
        if self.sign_key.is_some() {
            v.push("manifest.json.minisig");
        }
        v
    }

    /// Everything checked before a folder is read.
    ///
    /// # Errors
    /// A window of 0 items.
    pub fn check(&self) -> Result<()> {
        if self.window == 0 {
            refuse!("--window 0: give the number of reference items per rolling window, e.g. 30");
        }
        Ok(())
    }
}

/// Runs the programme: checks the request, verifies and reads every report folder,
/// ranks and pools their figures and stages every output but the manifest.
///
/// # Errors
/// Folders that are not reports or fail verification (unless excluded), mixed models
/// (unless allowed), bad output targets; nothing is written then.
pub fn run(r: &ProgrammeRequest, progress: &mut dyn Progress) -> Result<ProgrammeOutputs> {
    r.check()?;
    let folders = site_folders(r)?;
    let targets: Vec<PathBuf> = r.output_names().iter().map(|n| r.output.join(n)).collect();
    let manifests: Vec<PathBuf> = folders.iter().map(|f| manifest_path(f)).collect();
    let inputs: Vec<(&str, &Path)> = manifests
        .iter()
        .map(|m| ("a site's manifest", m.as_path()))
        .collect();
    check_targets(
        &inputs,
        &targets.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        r.force,
    )?;
    let (ok, excluded) = read_folders(r, &folders)?;
    let mut warnings = model_warnings(&ok, r.allow_mixed_models)?;
    for (dir, why) in &excluded {
        warnings.push(format!("left out {dir}: {why}"));
        progress.note(&format!("clearsight: left out {why}"));
    }
    let made = NewFolders::create(&r.output)
        .with_context(|| format!("cannot create output folder {}", r.output.display()))?;
    let programme = assemble(ok, excluded, warnings, r);
    outputs::stage(programme, r, &targets, made)
}

/// The report folders the request names, each once, none of them the output folder.
fn site_folders(r: &ProgrammeRequest) -> Result<Vec<PathBuf>> {
    let mut folders = report_folders(&r.dirs);
    // A programme written inside a batch's folder is not one of its sites.
    folders.retain(|f| r.dirs.contains(f) || !same_file(f, &r.output));
    // The same bundle given twice (a bag and its data/ folder, say) would count twice.
    let mut seen: HashMap<(u64, u64), &PathBuf> = HashMap::new();
    for f in &folders {
        if let Some(g) = file_id(&manifest_path(f)).and_then(|id| seen.insert(id, f)) {
            refuse!(
                "{} and {} are the same report: give each report folder once",
                g.display(),
                f.display()
            );
        }
        if same_file(f, &r.output) {
            refuse!(
                "-o {}: is the report folder {}; give the programme its own folder",
                r.output.display(),
                f.display()
            );
        }
    }
    Ok(folders)
}

/// Every folder read and verified: the sites, and the folders left out with why.
type Read = (Vec<SiteFolder>, Vec<(String, String)>);

/// Reads and verifies every folder, refusing failures unless they are to be left out.
fn read_folders(r: &ProgrammeRequest, folders: &[PathBuf]) -> Result<Read> {
    let read: Vec<std::result::Result<SiteFolder, FolderError>> =
        folders.par_iter().map(|f| read_site_folder(f)).collect();
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for s in read {
        match s {
            Ok(s) => ok.push(s),
            Err(e) => failed.push(e),
        }
    }
    if !failed.is_empty() && !r.exclude_failing {
        let list: Vec<String> = failed.iter().map(|e| format!("  {e}")).collect();
        refuse!(
            "{} of {} folders cannot join the programme:\n{}\n(give --exclude-failing to write the programme without them, each named on the page)",
            failed.len(),
            folders.len(),
            list.join("\n")
        );
    }
    if ok.is_empty() {
        refuse!("no report folder left to pool: every folder given failed (see above)");
    }
    let excluded = failed
        .iter()
        .map(|e| (e.dir().display().to_string(), e.to_string()))
        .collect();
    Ok((ok, excluded))
}
/// Refuses (or, when allowed, warns about) sites whose reports used different models.
fn model_warnings(sites: &[SiteFolder], allow: bool) -> Result<Vec<String>> {
    let mut models: BTreeMap<String, Vec<&SiteFolder>> = BTreeMap::new();
    for s in sites {
        models.entry(s.model.to_string()).or_default().push(s);
    }
    let mut warnings = Vec::new();
    if models.len() > 1 {
        let groups: Vec<String> = models
            .values()
            .map(|g| {
                let names: Vec<String> = g.iter().map(|s| s.site.clone()).collect();
                format!(
                    "'{}' ({} sites: {})",
                    g[0].detector,
                    g.len(),
                    some_of(&names, 5, ", ")
                )
            })
            .collect();
        let text = format!(
            "the reports used {} different recall models: {}",
            models.len(),
            groups.join("; ")
        );
        if !allow {
            refuse!("{text}. Their figures do not compare like for like: re-run the reports with one model, or give --allow-mixed-models");
        }
        warnings.push(format!(
            "{text}; their figures are ranked together as --allow-mixed-models asked, but do not compare like for like"
        ));
    }
    let mut by_sha: BTreeMap<&str, Vec<String>> = BTreeMap::new();
    for s in sites {
        by_sha
            .entry(s.manifest_sha256.as_str())
            .or_default()
            .push(s.given.display().to_string());
    }
    let copies: Vec<String> = by_sha
        .values()
        .filter(|v| v.len() > 1)
        .map(|v| some_of(v, 3, ", "))
        .collect();
    if !copies.is_empty() {
        warnings.push(format!(
            "{} bundles are given more than once, as copies with the same manifest ({}): their zones and reference items count once per copy",
            copies.len(),
            some_of(&copies, 3, "; ")
        ));
    }
    let mut versions: Vec<&str> = sites.iter().map(|s| s.manifest.version.as_str()).collect();
    versions.sort_unstable();
    versions.dedup();
    if versions.len() > 1 {
        warnings.push(format!(
            "the reports were written by different clearsight versions ({})",
            versions.join(", ")
        ));
    }
    Ok(warnings)
}

/// `target` relative to `base`, with forward slashes (both made absolute first).
fn relative(target: &Path, base: &Path) -> String {
    let abs = |p: &Path| {
        p.canonicalize()
            .or_else(|_| std::path::absolute(p))
            .unwrap_or_else(|_| p.to_path_buf())
    };
    pathdiff::diff_paths(abs(target), abs(base))
        .unwrap_or_else(|| abs(target))
        .to_string_lossy()
        .replace('\\', "/")
}

/// Everything the outputs show, from the sites read.
fn assemble(
    folders: Vec<SiteFolder>,
    excluded: Vec<(String, String)>,
    mut warnings: Vec<String>,
    r: &ProgrammeRequest,
) -> Programme {
    let sites = name_sites(folders, &r.output);
    let tagged: Vec<(usize, &ZoneFigures)> = sites
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.folder.zones.iter().map(move |z| (i, &z.figures)))
        .collect();
    let index: Vec<(usize, usize)> = sites
        .iter()
        .enumerate()
        .flat_map(|(i, s)| (0..s.folder.zones.len()).map(move |j| (i, j)))
        .collect();
    let site_keys: Vec<String> = sites.iter().map(|s| s.key.clone()).collect();
    let order: Vec<(usize, usize)> = clearance_order(&tagged, &site_keys)
        .into_iter()
        .map(|k| index[k])
        .collect();
    let with_truth: Vec<usize> = (0..sites.len())
        .filter(|&i| sites[i].folder.qa.is_some())
        .collect();
    let items: Vec<SiteItems> = with_truth
        .iter()
        .map(|&i| SiteItems {
            items: sites[i].folder.qa.clone().unwrap_or_default(),
        })
        .collect();
    let recall = pooled_recall(
        &items,
        &QaParams {
            window: r.window,
            n_bins: 10,
        },
    );
    zone_warnings(&sites, &tagged, &mut warnings);
    let density = match crate::programme::density::pool(&sites) {
        Some(Ok(d)) => Some(d),
        Some(Err(why)) => {
            warnings.push(why);
            None
        }
        None => None,
    };
    let mut programme = Programme {
        density,
        sites,
        order,
        recall,
        with_truth,
        excluded,
        warnings,
        generated: timestamp(),
    };
    recall_warnings(&mut programme);
    programme
}

/// The sites, each with a name unique in the programme and its links from the output.
fn name_sites(folders: Vec<SiteFolder>, output: &Path) -> Vec<Site> {
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for f in &folders {
        *count.entry(f.site.as_str()).or_default() += 1;
    }
    // Sites sharing a name are told apart by their folder's name (its path if that too
    // is shared).
    let folder_name = |f: &SiteFolder| {
        f.given.file_name().map_or_else(
            || f.given.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let mut named: BTreeMap<String, usize> = BTreeMap::new();
    for f in &folders {
        *named.entry(folder_name(f)).or_default() += 1;
    }
    let keys: Vec<String> = folders
        .iter()
        .map(|f| match (count[f.site.as_str()], named[&folder_name(f)]) {
            (1, _) => f.site.clone(),
            (_, 1) => format!("{} ({})", f.site, folder_name(f)),
            _ => format!("{} ({})", f.site, f.given.display()),
        })
        .collect();
    folders
        .into_iter()
        .zip(keys)
        .map(|(folder, key)| {
            let rel_dir = relative(&folder.dir, output);
            let link = crate::report::svg::url_path(&format!("{rel_dir}/report.html"));
            Site {
                folder,
                key,
                link,
                rel_dir,
            }
        })
        .collect()
}

/// Warnings about the zones' figures: mixed estimators, zones imaged less than half.
fn zone_warnings(sites: &[Site], tagged: &[(usize, &ZoneFigures)], warnings: &mut Vec<String>) {
    let uses = |e: Estimator| tagged.iter().any(|(_, z)| z.estimator == e);
    if uses(Estimator::Calibrated) && uses(Estimator::PerArea) {
        warnings.push("some zones' figures are field-calibrated and others are the map's own per-area figures: the uncalibrated ones are likely too low where field recall runs below prediction".into());
    }
    if uses(Estimator::Remaining) && (uses(Estimator::Calibrated) || uses(Estimator::PerArea)) {
        warnings.push("some sites' reports were made before zones where nothing was found were weighed by how well their ground could be seen: their figures are 0 there whatever the cover; make those reports again so that every zone's figure is what remains".into());
    }
    let half_seen: Vec<String> = tagged
        .iter()
        .filter(|(_, z)| z.imaged_fraction.is_some_and(|f| f < 0.5))
        .map(|(i, z)| format!("{} · {}", sites[*i].key, z.name))
        .collect();
    if !half_seen.is_empty() {
        warnings.push(format!(
            "{} zones were imaged less than half ({}): their figures describe what was seen; where nothing was found there, read the upper end",
            half_seen.len(),
            some_of(&half_seen, 5, ", ")
        ));
    }
}

/// The warning about sites whose field recall runs below the map's prediction.
fn recall_warnings(p: &mut Programme) {
    let low: Vec<String> = p
        .with_truth
        .iter()
        .zip(&p.recall.sites)
        .filter_map(|(&i, r)| {
            let r = r.as_ref().filter(|r| r.below_prediction)?;
            Some(format!(
                "{} ({:.0} %, 95 % {:.0}–{:.0} %, against {:.0} %)",
                p.sites[i].key,
                100.0 * r.recall,
                100.0 * r.recall_95.lower,
                100.0 * r.recall_95.upper,
                100.0 * r.mean_predicted
            ))
        })
        .collect();
    if !low.is_empty() {
        p.warnings.push(format!(
            "{} of {} sites with truth found fewer reference items than the map predicted, beyond chance (the field recall table lists them): {}. The map overstates what the detector sees there; their remaining-items figures weigh the finds by the field calibration each report names (the paper's Table 1 unless the model has the team's own), so where the team's detector runs below that too they are too low: calibrating on the team's QA sites (`clearsight calibrate --field`) makes them the team's",
            low.len(),
            p.with_truth.len(),
            some_of(&low, 10, "; ")
        ));
    }
}
