//! What a programme shows and the files it stages: every zone as a GeoJSON feature in
//! clearance order, the summary.json of its sites and pooled recall, the zones'
//! GeoPackage and the page.

use std::path::PathBuf;

use serde::Serialize;
use serde_json::{Map, Value};

use crate::error::Result;
use crate::io::atomic::{NewFolders, PendingFile};
use crate::io::gpkg::{stage_geopackage, TableStyle, VectorLayer};
use crate::io::vector::{stage_feature_collection, wgs84};
use crate::programme::contents::Programme;
use crate::programme::pool::SiteRecall;
use crate::programme::request::ProgrammeRequest;
use crate::programme::zones::Estimator;

/// The parameters of a programme's manifest.
#[derive(Debug, Clone, Serialize)]
pub struct ProgrammeParameters {
    /// The programme's name.
    pub title: String,
    /// Whether sites with different recall models were pooled.
    pub allow_mixed_models: bool,
    /// Whether failing folders were left out.
    pub exclude_failing: bool,
    /// Items per rolling window in the pooled field recall.
    pub window: usize,
}

/// A programme's outputs, staged but not yet committed.
#[derive(Debug)]
pub struct ProgrammeOutputs {
    /// The parameters the manifest records.
    pub parameters: ProgrammeParameters,
    /// The inputs to record: role and file (every site's manifest).
    pub inputs: Vec<(&'static str, PathBuf)>,
    /// The staged outputs with their roles, in the manifest's order.
    pub files: Vec<(&'static str, PendingFile)>,
    /// The warnings, as summary.json and index.html record them.
    pub warnings: Vec<String>,
    /// Sites pooled.
    pub sites: usize,
    /// Zones ranked.
    pub zones: usize,
    /// The sentence on the density of items pooled over the sites and its report
    /// options, when there is one.
    pub density_note: Option<String>,
    /// The output folder, if this run made it: keep it once the files are committed.
    pub folders: NewFolders,
}

/// The programme's own figures of a zone, the first properties of its feature.
#[derive(Serialize)]
struct ZoneHead<'a> {
    programme_rank: usize,
    site: &'a str,
    site_folder: &'a str,
    zone: &'a str,
    estimator: Estimator,
    remaining_expected: Option<f64>,
    remaining_expected_per_ha: Option<f64>,
    remaining_lo_95_per_ha: Option<f64>,
    remaining_hi_95_per_ha: Option<f64>,
    unbounded: bool,
}

/// A GeoJSON feature.
#[derive(Serialize)]
struct Feature<'a> {
    #[serde(rename = "type")]
    kind: &'static str,
    properties: Map<String, Value>,
    geometry: &'a Value,
}

/// Every zone as a GeoJSON feature in clearance order: the programme's figures first,
/// then every property its report wrote (its own rank as `site_rank`).
///
/// # Errors
/// A figure that cannot be written as JSON.
pub fn zone_features(p: &Programme) -> Result<Vec<Value>> {
    p.order
        .iter()
        .enumerate()
        .map(|(rank, &(si, zi))| {
            let site = &p.sites[si];
            let z = &site.folder.zones[zi];
            let f = &z.figures;
            let per_ha = f.interval_per_ha();
            let head = ZoneHead {
                programme_rank: rank + 1,
                site: &site.key,
                site_folder: &site.rel_dir,
                zone: &f.name,
                estimator: f.estimator,
                // The report's own names for the same figures (its copies are not repeated).
                remaining_expected: f.remaining,
                remaining_expected_per_ha: f.remaining_per_ha(),
                remaining_lo_95_per_ha: per_ha.map(|i| i.0),
                remaining_hi_95_per_ha: per_ha.and_then(|i| i.1),
                unbounded: f.unbounded(),
            };
            let Value::Object(mut props) = serde_json::to_value(head)? else {
                unreachable!("a struct serializes as an object")
            };
            for (k, v) in &z.properties {
                let k = if k == "rank" { "site_rank" } else { k.as_str() };
                props.entry(k.to_string()).or_insert_with(|| v.clone());
            }
            Ok(serde_json::to_value(Feature {
                kind: "Feature",
                properties: props,
                geometry: &z.geometry,
            })?)
        })
        .collect()
}

/// The programme's zones' style: graduated by what remains per hectare, labelled with
/// the programme's rank, the site and the zone.
fn zone_style(features: &[Value]) -> crate::style::Style {
    use crate::style::vector::ZONE_PER_HA_FIELD;
    let values: Vec<Option<f64>> = features
        .iter()
        .map(|f| f["properties"][ZONE_PER_HA_FIELD].as_f64())
        .collect();
    crate::style::vector::zone_style(&crate::style::vector::ZoneStyle {
        field: ZONE_PER_HA_FIELD,
        rank_field: "programme_rank",
        name_fields: &["site", "zone"],
        values: &values,
    })
}

/// One site in summary.json.
#[derive(Serialize)]
struct SiteSummary<'a> {
    site: &'a str,
    folder: &'a str,
    manifest_sha256: &'a str,
    report_written: &'a str,
    clearsight_version: &'a str,
    detector: &'a str,
    zones: usize,
    area_m2: Option<f64>,
    n_found: Option<u64>,
    mean_detectability: Option<f64>,
    remaining_expected: Option<f64>,
    field_recall: Option<&'a SiteRecall>,
    warnings: &'a [String],
}

/// A folder left out, in summary.json.
#[derive(Serialize)]
struct Excluded<'a> {
    folder: &'a str,
    reason: &'a str,
}

/// The pooled field recall, in summary.json.
#[derive(Serialize)]
struct PooledSummary<'a> {
    sites_with_truth: Vec<&'a str>,
    pooled: &'a Option<SiteRecall>,
    qa: &'a crate::survey::qa::FieldRecallQa,
}

/// summary.json.
#[derive(Serialize)]
struct Summary<'a> {
    tool: &'static str,
    version: &'static str,
    generated: &'a str,
    sites: Vec<SiteSummary<'a>>,
    excluded: Vec<Excluded<'a>>,
    zones: Vec<&'a Value>,
    pooled_field_recall: PooledSummary<'a>,
    density_pooled: &'a Option<crate::programme::density::PooledDensity>,
    warnings: &'a [String],
}

/// summary.json's text.
fn summary_json(p: &Programme, features: &[Value]) -> Result<String> {
    let sites = p
        .sites
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let f = &s.folder;
            SiteSummary {
                site: &s.key,
                folder: &s.rel_dir,
                manifest_sha256: &f.manifest_sha256,
                report_written: &f.manifest.created,
                clearsight_version: &f.manifest.version,
                detector: &f.detector,
                zones: f.zones.len(),
                area_m2: f.totals.area_m2,
                n_found: f.totals.n_found,
                mean_detectability: f.totals.mean_detectability,
                remaining_expected: f.totals.remaining,
                field_recall: p.recall_of(i),
                warnings: &f.warnings,
            }
        })
        .collect();
    let summary = Summary {
        tool: "clearsight",
        version: env!("CARGO_PKG_VERSION"),
        generated: &p.generated,
        sites,
        excluded: p
            .excluded
            .iter()
            .map(|(folder, reason)| Excluded { folder, reason })
            .collect(),
        zones: features.iter().map(|f| &f["properties"]).collect(),
        pooled_field_recall: PooledSummary {
            sites_with_truth: p
                .with_truth
                .iter()
                .map(|&i| p.sites[i].key.as_str())
                .collect(),
            pooled: &p.recall.pooled,
            qa: &p.recall.qa,
        },
        density_pooled: &p.density,
        warnings: &p.warnings,
    };
    Ok(serde_json::to_string_pretty(&summary)? + "\n")
}

/// Stages the page, zones.geojson, zones.gpkg and summary.json at `targets` (in the
/// order of [`ProgrammeRequest::output_names`]).
pub(crate) fn stage(
    p: Programme,
    r: &ProgrammeRequest,
    targets: &[PathBuf],
    folders: NewFolders,
) -> Result<ProgrammeOutputs> {
    let features = zone_features(&p)?;
    let summary = summary_json(&p, &features)?;
    let html = crate::programme::page::build(&p, r)?;
    let srs = wgs84()?;
    let files = vec![
        (
            "programme page",
            crate::io::atomic::stage(&targets[0], html.as_bytes())?,
        ),
        (
            "zones of every site (WGS84)",
            stage_feature_collection(&targets[1], &features, None)?,
        ),
        (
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
        ),
        (
            "summary",
            crate::io::atomic::stage(&targets[3], summary.as_bytes())?,
        ),
    ];
    Ok(ProgrammeOutputs {
        parameters: ProgrammeParameters {
            title: r.title.clone(),
            allow_mixed_models: r.allow_mixed_models,
            exclude_failing: r.exclude_failing,
            window: r.window,
        },
        inputs: p
            .sites
            .iter()
            .map(|s| ("site manifest", s.folder.manifest_path.clone()))
            .collect(),
        files,
        sites: p.sites.len(),
        zones: p.order.len(),
        density_note: p.density.as_ref().map(|d| {
            format!(
                "{}\n  report options: {}",
                crate::programme::density::sentence(d),
                d.report_options.join(" ")
            )
        }),
        warnings: p.warnings,
        folders,
    })
}
