//! `clearsight programme`: many report folders → one programme view. Each folder's
//! manifest is verified before its figures are read; the zones of every site are ranked
//! together by the items they probably still hold per hectare; field recall is pooled
//! over every site with truth. Writes index.html, zones.geojson, zones.gpkg and
//! summary.json, with a manifest naming every site's manifest.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use rayon::prelude::*;
use serde_json::{json, Map, Value};

use clearsight::io::evidence::provenance::timestamp;
use clearsight::io::gpkg::{stage_geopackage, TableStyle, VectorLayer};
use clearsight::io::sites::site_folder::{
    read_site_folder, report_folders, FolderError, SiteFolder,
};
use clearsight::io::targets::{check_targets, file_id, same_file};
use clearsight::io::vector::{stage_feature_collection, wgs84};
use clearsight::programme::pool::{pooled_recall, PooledRecall, SiteItems};
use clearsight::programme::zones::{clearance_order, Estimator, ZoneFigures};
use clearsight::survey::qa::QaParams;
use clearsight::text::some_of;

use super::bundle::Bundle;
use super::how::How;
use super::sign::SignArgs;

mod page;

/// Arguments of `clearsight programme`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Report folders (`clearsight report -o DIR`), or folders holding them (a
    /// `clearsight batch` output).
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// The programme's name, for the page.
    #[arg(long, default_value = "Programme")]
    pub title: String,
    /// Pool sites whose reports used different recall models (their figures then do not
    /// compare like for like; the page says so).
    #[arg(long = "allow-mixed-models")]
    pub allow_mixed_models: bool,
    /// Leave out folders that fail verification or cannot be read (each is named on the
    /// page and in summary.json) instead of refusing the programme.
    #[arg(long = "exclude-failing")]
    pub exclude_failing: bool,
    /// Items per rolling window in the pooled field recall.
    #[arg(long, default_value_t = 30)]
    pub window: usize,
    /// Zones listed on the page (every zone is in zones.geojson and zones.gpkg).
    #[arg(long = "zones-listed", default_value_t = 500)]
    pub zones_listed: usize,
    /// Signing the bundle.
    #[command(flatten)]
    pub signing: SignArgs,
}

/// The files `programme` writes.
const OUTPUTS: [&str; 5] = [
    "index.html",
    "zones.geojson",
    "zones.gpkg",
    "summary.json",
    "manifest.json",
];

/// One site as the programme shows it.
pub(crate) struct Site {
    pub(crate) folder: SiteFolder,
    /// A name unique in the programme (the site's, with its folder when two share one).
    pub(crate) key: String,
    /// Link to its report.html, relative to the output folder.
    pub(crate) link: String,
    /// Its folder relative to the output folder.
    pub(crate) rel_dir: String,
}

/// Everything the outputs show.
pub(crate) struct Programme {
    pub(crate) sites: Vec<Site>,
    /// (site, zone index) in clearance order.
    pub(crate) order: Vec<(usize, usize)>,
    pub(crate) recall: PooledRecall,
    /// Sites with truth, as indices into `sites` (the order of `recall.sites`).
    pub(crate) with_truth: Vec<usize>,
    pub(crate) excluded: Vec<(String, String)>,
    pub(crate) warnings: Vec<String>,
    pub(crate) generated: String,
}

impl Programme {
    /// Site `i`'s field recall, when it has truth items with a prediction.
    pub(crate) fn recall_of(&self, i: usize) -> Option<&clearsight::programme::pool::SiteRecall> {
        let k = self.with_truth.iter().position(|&k| k == i)?;
        self.recall.sites[k].as_ref()
    }
}

/// Runs `clearsight programme`.
///
/// # Errors
/// Folders that are not reports or fail verification (unless excluded), mixed models
/// (unless allowed), bad output targets; nothing is written then.
pub fn run(a: Args, how: How) -> anyhow::Result<()> {
    if a.window == 0 {
        bail!("--window 0: give the number of reference items per rolling window, e.g. 30");
    }
    a.signing.key()?;
    let mut folders = report_folders(&a.dirs);
    // A programme written inside a batch's folder is not one of its sites.
    folders.retain(|f| a.dirs.contains(f) || !same_file(f, &a.output));
    // The same bundle given twice (a bag and its data/ folder, say) would count twice.
    let mut seen: std::collections::HashMap<(u64, u64), &PathBuf> = Default::default();
    for f in &folders {
        let bundle = clearsight::io::evidence::manifest::manifest_path(f);
        if let Some(g) = file_id(&bundle).and_then(|id| seen.insert(id, f)) {
            bail!(
                "{} and {} are the same report: give each report folder once",
                g.display(),
                f.display()
            );
        }
        if same_file(f, &a.output) {
            bail!(
                "-o {}: is the report folder {}; give the programme its own folder",
                a.output.display(),
                f.display()
            );
        }
    }
    let mut outputs: Vec<&str> = OUTPUTS.to_vec();
    if a.signing.sign.is_some() {
        outputs.push("manifest.json.minisig");
    }
    let targets: Vec<PathBuf> = outputs.iter().map(|n| a.output.join(n)).collect();
    let manifests: Vec<PathBuf> = folders
        .iter()
        .map(|f| clearsight::io::evidence::manifest::manifest_path(f))
        .collect();
    let inputs: Vec<(&str, &Path)> = manifests
        .iter()
        .map(|m| ("a site's manifest", m.as_path()))
        .collect();
    check_targets(
        &inputs,
        &targets.iter().map(PathBuf::as_path).collect::<Vec<_>>(),
        how.force,
    )?;
    let read: Vec<Result<SiteFolder, FolderError>> =
        folders.par_iter().map(|f| read_site_folder(f)).collect();
    let mut ok = Vec::new();
    let mut failed = Vec::new();
    for r in read {
        match r {
            Ok(s) => ok.push(s),
            Err(e) => failed.push(e),
        }
    }
    if !failed.is_empty() && !a.exclude_failing {
        let list: Vec<String> = failed.iter().map(|e| format!("  {e}")).collect();
        bail!(
            "{} of {} folders cannot join the programme:\n{}\n(give --exclude-failing to write the programme without them, each named on the page)",
            failed.len(),
            folders.len(),
            list.join("\n")
        );
    }
    if ok.is_empty() {
        bail!("no report folder left to pool: every folder given failed (see above)");
    }
    let excluded: Vec<(String, String)> = failed
        .iter()
        .map(|e| (e.dir().display().to_string(), e.to_string()))
        .collect();
    let mut warnings = model_warnings(&ok, a.allow_mixed_models)?;
    for (dir, why) in &excluded {
        warnings.push(format!("left out {dir}: {why}"));
        if !how.quiet {
            eprintln!("clearsight: left out {why}");
        }
    }
    let folders = clearsight::io::atomic::NewFolders::create(&a.output)
        .with_context(|| format!("cannot create output folder {}", a.output.display()))?;
    let programme = assemble(ok, excluded, warnings, &a)?;
    write(&programme, &a, &targets)?;
    folders.keep();
    if !how.quiet {
        eprintln!(
            "wrote {}: {} ({}, {})",
            a.output.display(),
            outputs.join(", "),
            clearsight::text::count(programme.sites.len(), "site"),
            clearsight::text::count(programme.order.len(), "zone")
        );
        eprintln!("open {}", a.output.join("index.html").display());
    }
    super::print_warnings(
        &programme.warnings,
        how.quiet,
        Some("summary.json and index.html"),
    );
    Ok(())
}

/// Refuses (or, when allowed, warns about) sites whose reports used different models.
fn model_warnings(sites: &[SiteFolder], allow: bool) -> anyhow::Result<Vec<String>> {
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
            bail!("{text}. Their figures do not compare like for like: re-run the reports with one model, or give --allow-mixed-models");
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

fn assemble(
    folders: Vec<SiteFolder>,
    excluded: Vec<(String, String)>,
    mut warnings: Vec<String>,
    a: &Args,
) -> anyhow::Result<Programme> {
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
    let sites: Vec<Site> = folders
        .into_iter()
        .zip(keys)
        .map(|(folder, key)| {
            let rel_dir = relative(&folder.dir, &a.output);
            let link = clearsight::report::svg::url_path(&format!("{rel_dir}/report.html"));
            Site {
                folder,
                key,
                link,
                rel_dir,
            }
        })
        .collect();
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
            window: a.window,
            n_bins: 10,
        },
    );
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
    let low: Vec<String> = with_truth
        .iter()
        .zip(&recall.sites)
        .filter_map(|(&i, r)| {
            let r = r.as_ref().filter(|r| r.below_prediction)?;
            Some(format!(
                "{} ({:.0} %, 95 % {:.0}–{:.0} %, against {:.0} %)",
                sites[i].key,
                100.0 * r.recall,
                100.0 * r.recall_95.lower,
                100.0 * r.recall_95.upper,
                100.0 * r.mean_predicted
            ))
        })
        .collect();
    if !low.is_empty() {
        warnings.push(format!(
            "{} of {} sites with truth found fewer reference items than the map predicted, beyond chance (the field recall table lists them): {}. The map overstates what the detector sees there; their remaining-items figures weigh the finds by the field calibration each report names (the paper's Table 1 unless the model has the team's own), so where the team's detector runs below that too they are too low: calibrating on the team's QA sites (`clearsight calibrate --field`) makes them the team's",
            low.len(),
            with_truth.len(),
            some_of(&low, 10, "; ")
        ));
    }
    Ok(Programme {
        sites,
        order,
        recall,
        with_truth,
        excluded,
        warnings,
        generated: timestamp(),
    })
}

/// Every zone as a GeoJSON feature in clearance order: the programme's figures first,
/// then every property its report wrote (its own rank as `site_rank`).
pub(crate) fn zone_features(p: &Programme) -> Vec<Value> {
    p.order
        .iter()
        .enumerate()
        .map(|(rank, &(si, zi))| {
            let site = &p.sites[si];
            let z = &site.folder.zones[zi];
            let f = &z.figures;
            let per_ha = f.interval_per_ha();
            let mut props = Map::new();
            props.insert("programme_rank".into(), json!(rank + 1));
            props.insert("site".into(), json!(site.key));
            props.insert("site_folder".into(), json!(site.rel_dir));
            props.insert("zone".into(), json!(f.name));
            props.insert("estimator".into(), json!(f.estimator));
            // The report's own names for the same figures (its copies are not repeated).
            props.insert("remaining_expected".into(), json!(f.remaining));
            props.insert(
                "remaining_expected_per_ha".into(),
                json!(f.remaining_per_ha()),
            );
            props.insert("remaining_lo_95_per_ha".into(), json!(per_ha.map(|i| i.0)));
            props.insert(
                "remaining_hi_95_per_ha".into(),
                json!(per_ha.and_then(|i| i.1)),
            );
            props.insert("unbounded".into(), json!(f.unbounded()));
            for (k, v) in &z.properties {
                let k = if k == "rank" { "site_rank" } else { k.as_str() };
                props.entry(k.to_string()).or_insert_with(|| v.clone());
            }
            json!({"type": "Feature", "properties": props, "geometry": z.geometry})
        })
        .collect()
}

/// The programme's zones' style: graduated by what remains per hectare, labelled with
/// the programme's rank, the site and the zone.
fn zone_style(features: &[Value]) -> clearsight::style::Style {
    use clearsight::style::vector::ZONE_PER_HA_FIELD;
    let values: Vec<Option<f64>> = features
        .iter()
        .map(|f| f["properties"][ZONE_PER_HA_FIELD].as_f64())
        .collect();
    clearsight::style::vector::zone_style(&clearsight::style::vector::ZoneStyle {
        field: ZONE_PER_HA_FIELD,
        rank_field: "programme_rank",
        name_fields: &["site", "zone"],
        values: &values,
    })
}

fn summary_json(p: &Programme, features: &[Value]) -> Value {
    let sites: Vec<Value> = p
        .sites
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let f = &s.folder;
            json!({
                "site": s.key,
                "folder": s.rel_dir,
                "manifest_sha256": f.manifest_sha256,
                "report_written": f.manifest.created,
                "clearsight_version": f.manifest.version,
                "detector": f.detector,
                "zones": f.zones.len(),
                "area_m2": f.totals.area_m2,
                "n_found": f.totals.n_found,
                "mean_detectability": f.totals.mean_detectability,
                "remaining_expected": f.totals.remaining,
                "field_recall": p.recall_of(i),
                "warnings": f.warnings,
            })
        })
        .collect();
    let zones: Vec<Value> = features.iter().map(|f| f["properties"].clone()).collect();
    json!({
        "tool": "clearsight",
        "version": env!("CARGO_PKG_VERSION"),
        "generated": p.generated,
        "sites": sites,
        "excluded": p.excluded.iter().map(|(d, w)| json!({"folder": d, "reason": w})).collect::<Vec<_>>(),
        "zones": zones,
        "pooled_field_recall": {
            "sites_with_truth": p.with_truth.iter().map(|&i| p.sites[i].key.clone()).collect::<Vec<_>>(),
            "pooled": p.recall.pooled,
            "qa": p.recall.qa,
        },
        "warnings": p.warnings,
    })
}

fn write(p: &Programme, a: &Args, targets: &[PathBuf]) -> anyhow::Result<()> {
    let features = zone_features(p);
    let summary = summary_json(p, &features);
    let html = page::build(p, a)?;
    let mut bundle = Bundle::new(
        targets[4].clone(),
        json!({
            "title": a.title,
            "allow_mixed_models": a.allow_mixed_models,
            "exclude_failing": a.exclude_failing,
            "window": a.window,
        }),
    );
    for s in &p.sites {
        bundle.input("site manifest", &s.folder.manifest_path)?;
    }
    let srs = wgs84()?;
    bundle.output(
        "programme page",
        clearsight::io::atomic::stage(&targets[0], html.as_bytes())?,
    )?;
    bundle.output(
        "zones of every site (WGS84)",
        stage_feature_collection(&targets[1], &features, None)?,
    )?;
    bundle.output(
        "zones of every site (GeoPackage, WGS84)",
        stage_geopackage(
            &targets[2],
            &srs,
            None,
            &[VectorLayer {
                name: "zones",
                features: &features,
                geometries: None,
            }],
            &[TableStyle {
                table: "zones",
                vector: true,
                style: &zone_style(&features),
            }],
            &p.generated,
        )?,
    )?;
    let text = serde_json::to_string_pretty(&summary)? + "\n";
    bundle.output(
        "summary",
        clearsight::io::atomic::stage(&targets[3], text.as_bytes())?,
    )?;
    bundle.commit_signed(Some(&a.signing))
}
