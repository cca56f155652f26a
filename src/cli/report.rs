//! `clearsight report`: detections × detectability → what was missed, per zone, as an
//! HTML evidence report, GeoJSON layers and summary.json.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};
use askama::Template;
use clearsight::grid::Grid;
use clearsight::io::atomic::write_atomic;
use clearsight::io::features::{read_items, read_zones, ReadOptions};
use clearsight::io::provenance::{command_line, sha256_file, timestamp};
use clearsight::io::raster::{read_all_bands, BandData};
use clearsight::io::vector::{spatial_ref, wgs84, write_feature_collection, Reprojector};
use clearsight::items::{grid_zones, Item, Zone};
use clearsight::model::{ObjectClass, RecallCurve, RecallModel};
use clearsight::report::geojson::{detection_features, zone_features};
use clearsight::report::geojson::{footprint_geometry, obj};
use clearsight::report::page::{build_page, pct, qa_view, MapInput, PageMeta};
use clearsight::survey::field_qa::{field_qa, QaResult};
use clearsight::survey::matching::MatchParams;
use clearsight::survey::qa::QaParams;
use clearsight::survey::site::{analyse, ClassLayer, Layers, SiteAnalysis, SiteParams};
use clearsight::survey::zone::{EstimateParams, RankBy};
use clearsight::units::{cm_label, Length};
use serde_json::{json, Map, Value};

use super::detectability::{execute, Job, TerrainArgs};

/// Arguments of `clearsight report`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Detector output: GeoJSON (Polygon boxes or Points; score/confidence, class/label) or CSV.
    #[arg(long)]
    pub detections: PathBuf,
    /// A detectability raster made earlier (`clearsight detectability`), or any 0–1 raster with --band.
    #[arg(long, required_unless_present = "dsm", conflicts_with = "dsm")]
    pub detectability: Option<PathBuf>,
    /// A DSM: the detectability map is computed now and kept in the output folder.
    #[arg(long)]
    pub dsm: Option<PathBuf>,
    /// Use this band of --detectability for every class (values 0–1).
    #[arg(long)]
    pub band: Option<usize>,
    /// Zones (GeoJSON polygons with a `name`).
    #[arg(long, conflicts_with = "grid")]
    pub zones: Option<PathBuf>,
    /// Or a regular grid of square zones of this side (default when no --zones: 10 m).
    #[arg(long, value_name = "LENGTH")]
    pub grid: Option<Length>,
    /// Validated reference items (GeoJSON or CSV), for the QA section.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Recall model (TOML); default: the raster's band metadata, else the paper's curve.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Detections scoring below this are counted but not used.
    #[arg(long = "min-score", default_value_t = 0.25)]
    pub min_score: f64,
    /// Floor on each detection's detectability in the Horvitz–Thompson estimate.
    #[arg(long = "min-detectability", default_value_t = 0.05)]
    pub min_detectability: f64,
    /// Rank zones by the per-area (n/D̄) or the Horvitz–Thompson expected undetected.
    #[arg(long = "rank-by", default_value = "per-area", value_parser = ["per-area", "horvitz-thompson"])]
    pub rank_by: String,
    /// Site name for the report.
    #[arg(long)]
    pub site: Option<String>,
    /// CRS of the vector inputs when they are not RFC 7946 WGS84 (e.g. EPSG:32636).
    #[arg(long = "vector-crs")]
    pub vector_crs: Option<String>,
    /// Write GeoJSON in the raster's CRS (with a legacy `crs` member) instead of WGS84.
    #[arg(long = "native-crs")]
    pub native_crs: bool,
    /// Items per rolling window in the field-recall QA.
    #[arg(long, default_value_t = 30)]
    pub window: usize,
    /// Greatest centre distance for a detection to match a reference item.
    #[arg(long = "match-distance", default_value = "0.5", value_name = "LENGTH")]
    pub match_distance: Length,
    /// Output folder.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Detectability parameters for --dsm.
    #[command(flatten)]
    pub terrain: TerrainArgs,
}

/// Everything read from the inputs.
struct Inputs {
    grid: Grid,
    bands: Vec<BandData>,
    model: RecallModel,
    detections: Vec<Item>,
    zones: Vec<Zone>,
    truth: Option<Vec<Item>>,
    warnings: Vec<String>,
    files: Vec<(String, PathBuf)>,
    crs_notes: Vec<(String, String)>,
}

/// Runs `clearsight report`.
///
/// # Errors
/// Bad input (named), I/O failures; nothing half-written.
pub fn run(a: Args, quiet: bool) -> anyhow::Result<()> {
    if !(0.0..=1.0).contains(&a.min_score) {
        bail!("--min-score {}: give a score threshold in 0–1", a.min_score);
    }
    if !(a.min_detectability > 0.0 && a.min_detectability <= 1.0) {
        bail!(
            "--min-detectability {}: give a floor in (0, 1], e.g. 0.05",
            a.min_detectability
        );
    }
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("cannot create output folder {}", a.output.display()))?;
    let inputs = read_inputs(&a, quiet)?;
    let layers_owned = class_layers(&a, &inputs)?;
    let reference = layers_owned
        .iter()
        .position(|(c, _, _)| c.name == inputs.model.default_class)
        .unwrap_or(0);
    let hv = inputs.bands.iter().find(|b| b.description == "hv_m");
    let layers = Layers {
        grid: &inputs.grid,
        classes: layers_owned
            .iter()
            .map(|(c, d, f)| ClassLayer {
                class: c.clone(),
                detectability: inputs.bands[*d].values.view(),
                fcover: f.map(|i| inputs.bands[i].values.view()),
            })
            .collect(),
        reference,
        hv: hv.map(|b| b.values.view()),
    };
    let rank_by = if a.rank_by == "horvitz-thompson" {
        RankBy::HorvitzThompson
    } else {
        RankBy::PerArea
    };
    let params = SiteParams {
        min_score: a.min_score,
        estimate: EstimateParams {
            min_detectability: a.min_detectability,
            ..Default::default()
        },
        rank_by,
    };
    let analysis = analyse(&layers, &inputs.detections, &inputs.zones, &params)?;
    let reference_name = layers.classes[reference].class.name.clone();
    let mut warnings = inputs.warnings.clone();
    warnings.extend(analysis_warnings(&analysis, &reference_name, &params));
    let qa = match &inputs.truth {
        Some(t) => {
            if a.window == 0 {
                bail!("--window 0: give the number of reference items per rolling window, e.g. 30");
            }
            let mp = MatchParams {
                tolerance_m: a.match_distance.metres(),
                ..Default::default()
            };
            let q = field_qa(
                &layers,
                &analysis,
                t,
                &mp,
                &QaParams {
                    window: a.window,
                    n_bins: 10,
                },
            );
            for (class, n) in &q.unknown_classes {
                warnings.push(format!("{n} reference items of class '{class}', which the model does not know, are predicted with the {reference_name} detectability"));
            }
            if q.field.rolling.is_none() {
                warnings.push(format!("only {} reference items with a prediction: fewer than the rolling window of {}, so no rolling curve", q.field.n_items, a.window));
            }
            Some(q)
        }
        None => None,
    };
    write_outputs(
        &a,
        &inputs,
        &layers,
        &analysis,
        qa.as_ref(),
        &params,
        &warnings,
    )?;
    if !quiet {
        eprintln!(
            "wrote {}: report.html, summary.json, zones.geojson, detections.geojson{}",
            a.output.display(),
            if inputs.truth.is_some() {
                ", truth.geojson"
            } else {
                ""
            }
        );
        eprintln!("open {}", a.output.join("report.html").display());
    }
    Ok(())
}

fn read_inputs(a: &Args, quiet: bool) -> anyhow::Result<Inputs> {
    let mut files = vec![("detections".to_string(), a.detections.clone())];
    let user_model = a.model.as_deref().map(RecallModel::from_file).transpose()?;
    let raster = match (&a.dsm, &a.detectability) {
        (Some(dsm), _) => {
            files.push(("dsm".into(), dsm.clone()));
            let model = user_model.clone().unwrap_or_default();
            let out = a.output.join("detectability.tif");
            let job = Job {
                dsm: dsm.clone(),
                band: 1,
                output: out.clone(),
                vegetation_height: None,
                params: a.terrain.params(model.classes.clone()),
                detector: model.detector.clone(),
                tile_cells: a.terrain.tile_cells,
            };
            execute(&job, quiet)
                .with_context(|| format!("computing detectability from {}", dsm.display()))?;
            out
        }
        (None, Some(d)) => {
            files.push(("detectability".into(), d.clone()));
            d.clone()
        }
        (None, None) => bail!("give --detectability RASTER or --dsm DSM"),
    };
    let bands = read_all_bands(&raster)?;
    let grid = bands[0].grid.clone();
    let model = match user_model {
        Some(m) => m,
        None => model_from_bands(&bands).unwrap_or_default(),
    };
    if let Some(m) = &a.model {
        files.push(("model".into(), m.clone()));
    }
    let srs = spatial_ref(&grid.crs_wkt, &format!("{}: CRS", raster.display()))?;
    let opts = ReadOptions {
        target: &srs,
        override_crs: a.vector_crs.as_deref(),
    };
    let (detections, dn) = read_items(&a.detections, opts)?;
    let mut warnings = dn.warnings;
    let mut crs_notes = vec![("detections".to_string(), dn.crs)];
    let zones = match &a.zones {
        Some(z) => {
            files.push(("zones".into(), z.clone()));
            let (zones, zn) = read_zones(z, opts)?;
            warnings.extend(zn.warnings);
            crs_notes.push(("zones".into(), zn.crs));
            if zones.is_empty() {
                bail!(
                    "{}: no usable zone polygon; give Polygon features, or use --grid 10m",
                    z.display()
                );
            }
            zones
        }
        None => {
            let side = a.grid.map_or(10.0, Length::metres);
            if !(side.is_finite() && side >= grid.pixel_size()) {
                bail!(
                    "--grid {side} m: give a zone side of at least one cell ({} m)",
                    grid.pixel_size()
                );
            }
            grid_zones(grid.bounds(), side)
        }
    };
    let truth = match &a.truth {
        Some(t) => {
            files.push(("truth".into(), t.clone()));
            let (items, tn) = read_items(t, opts)?;
            warnings.extend(tn.warnings.into_iter().filter(|w| !w.contains("score")));
            crs_notes.push(("truth".into(), tn.crs));
            Some(items)
        }
        None => None,
    };
    Ok(Inputs {
        grid,
        bands,
        model,
        detections,
        zones,
        truth,
        warnings,
        files,
        crs_notes,
    })
}

/// Classes recorded in a detectability raster's band metadata (`CLASS`, `OBJECT_HEIGHT_M`,
/// `RECALL_K`, `RECALL_X0`), as a model.
fn model_from_bands(bands: &[BandData]) -> Option<RecallModel> {
    let mut classes: Vec<ObjectClass> = Vec::new();
    for b in bands
        .iter()
        .filter(|b| b.description.starts_with("detectability_"))
    {
        let num = |k: &str| b.meta(k).and_then(|v| v.parse::<f64>().ok());
        let (Some(name), Some(h), Some(k), Some(x0)) = (
            b.meta("CLASS"),
            num("OBJECT_HEIGHT_M"),
            num("RECALL_K"),
            num("RECALL_X0"),
        ) else {
            continue;
        };
        if !classes.iter().any(|c| c.name == name) {
            classes.push(ObjectClass {
                name: name.to_string(),
                height_m: h,
                curve: RecallCurve { k, x0 },
            });
        }
    }
    let first = classes.first()?.name.clone();
    Some(RecallModel {
        detector: "from the raster's band metadata".into(),
        classes,
        default_class: first,
    })
}

/// For each model class: (class, detectability band index, fcover band index).
fn class_layers(
    a: &Args,
    inp: &Inputs,
) -> anyhow::Result<Vec<(ObjectClass, usize, Option<usize>)>> {
    let raster = a
        .detectability
        .clone()
        .unwrap_or_else(|| a.output.join("detectability.tif"));
    if let Some(n) = a.band {
        if n == 0 || n > inp.bands.len() {
            bail!(
                "--band {n}: {} has {} band(s)",
                raster.display(),
                inp.bands.len()
            );
        }
        let b = &inp.bands[n - 1];
        let max = b
            .values
            .iter()
            .filter(|v| !v.is_nan())
            .fold(f32::NEG_INFINITY, |m, &v| m.max(v));
        let min = b
            .values
            .iter()
            .filter(|v| !v.is_nan())
            .fold(f32::INFINITY, |m, &v| m.min(v));
        if max > 1.0 + 1e-6 || min < -1e-6 {
            bail!("{} band {n} ('{}') holds values from {min} to {max}, not detectability in 0–1: choose a detectability band with --band", raster.display(), b.description);
        }
        let reference = inp
            .model
            .class(&inp.model.default_class)
            .cloned()
            .unwrap_or_else(|| inp.model.classes[0].clone());
        return Ok(vec![(reference, n - 1, None)]);
    }
    let find = |prefix: &str, c: &ObjectClass| {
        let by_class = inp.bands.iter().position(|b| {
            b.description.starts_with(prefix) && b.meta("CLASS") == Some(c.name.as_str())
        });
        by_class.or_else(|| {
            inp.bands
                .iter()
                .position(|b| b.description == format!("{prefix}{}", cm_label(c.height_m)))
        })
    };
    let mut out = Vec::new();
    let mut missing = Vec::new();
    for c in &inp.model.classes {
        match find("detectability_", c) {
            Some(d) => out.push((c.clone(), d, find("fcover_pct_", c))),
            None => missing.push(format!("{} ({})", c.name, cm_label(c.height_m))),
        }
    }
    if out.is_empty() {
        let names: Vec<&str> = inp.bands.iter().map(|b| b.description.as_str()).collect();
        bail!(
            "{}: no detectability band for any model class ({}); its bands are [{}]. Make it with `clearsight detectability --model` using the same model, or pick a band with --band",
            raster.display(),
            missing.join(", "),
            names.join(", ")
        );
    }
    if !missing.is_empty() {
        eprintln!(
            "warning: no detectability band for {}; their detections use the reference class",
            missing.join(", ")
        );
    }
    Ok(out)
}

fn analysis_warnings(a: &SiteAnalysis, reference: &str, p: &SiteParams) -> Vec<String> {
    let mut w = Vec::new();
    let c = &a.counts;
    if c.below_min_score > 0 {
        w.push(format!("{} of {} detections score below --min-score {} and are not used (drawn dashed on the map)", c.below_min_score, c.total, p.min_score));
    }
    if c.outside_raster > 0 {
        w.push(format!(
            "{} detections lie outside the detectability raster and are not used",
            c.outside_raster
        ));
    }
    for (class, n) in &c.unknown_classes {
        w.push(format!("{n} detections of class '{class}', which the model does not know, use the {reference} detectability"));
    }
    if c.no_detectability > 0 {
        w.push(format!("{} used detections lie on nodata cells: counted as found, left out of the Horvitz–Thompson sum", c.no_detectability));
    }
    let floored = a.site.estimate.horvitz_thompson.n_floored;
    if floored > 0 {
        w.push(format!("{floored} detections had detectability below --min-detectability {} and were floored to it", p.estimate.min_detectability));
    }
    if !a.zones_outside.is_empty() {
        w.push(format!(
            "{} zones do not overlap the raster's valid cells and are left out: {}",
            a.zones_outside.len(),
            a.zones_outside.join(", ")
        ));
    }
    w
}

fn write_outputs<'a>(
    a: &Args,
    inp: &'a Inputs,
    layers: &Layers<'a>,
    analysis: &SiteAnalysis,
    qa: Option<&QaResult>,
    params: &SiteParams,
    warnings: &[String],
) -> anyhow::Result<()> {
    let srs = spatial_ref(&inp.grid.crs_wkt, "raster CRS")?;
    let (to_out, crs_member) = if a.native_crs {
        let mut s = srs.clone();
        let name = match s.auto_identify_epsg().ok().and_then(|_| s.auth_code().ok()) {
            Some(code) => format!("urn:ogc:def:crs:EPSG::{code}"),
            None => inp.grid.crs_wkt.clone(),
        };
        (Reprojector::new(&srs, &srs)?, Some(name))
    } else {
        (Reprojector::new(&srs, &wgs84()?)?, None)
    };
    let project = |pts: &[(f64, f64)]| to_out.points(pts);
    let zone_feats = zone_features(&analysis.zones, &inp.zones, &project)?;
    let det_feats = detection_features(&analysis.detections, &project, &|i| {
        let mut m = Map::new();
        if let Some(q) = qa {
            m.insert("matched_truth".into(), json!(q.detection_truth[i]));
        }
        m
    })?;
    let truth_feats = match qa {
        Some(q) => Some(truth_features(q, &project)?),
        None => None,
    };
    let generated = timestamp();
    let mut input_rows = Vec::new();
    for (role, path) in &inp.files {
        input_rows.push((role.clone(), path.display().to_string(), sha256_file(path)?));
    }
    let site = a.site.clone().unwrap_or_else(|| site_name(&a.detections));
    let reference = layers.classes[layers.reference].class.name.clone();
    let summary = json!({
        "tool": "clearsight",
        "version": env!("CARGO_PKG_VERSION"),
        "generated": generated,
        "command": command_line(),
        "site": site,
        "inputs": input_rows.iter().map(|(r, p, h)| json!({"role": r, "path": p, "sha256": h})).collect::<Vec<_>>(),
        "vector_crs": inp.crs_notes.iter().map(|(k, v)| (k.clone(), Value::String(v.clone()))).collect::<Map<String, Value>>(),
        "parameters": params,
        "model": inp.model,
        "reference_class": reference,
        "raster": {"width": inp.grid.width, "height": inp.grid.height, "cell_m": inp.grid.pixel_size(), "geotransform": inp.grid.geotransform},
        "warnings": warnings,
        "counts": analysis.counts,
        "site_figures": analysis.site,
        "zones": analysis.zones,
        "qa": qa,
    });
    let provenance = vec![
        (
            "tool".to_string(),
            format!("clearsight {}", env!("CARGO_PKG_VERSION")),
        ),
        ("command".into(), command_line()),
        ("generated".into(), generated.clone()),
        ("min score".into(), a.min_score.to_string()),
        (
            "min detectability (HT floor)".into(),
            a.min_detectability.to_string(),
        ),
        (
            "upper bound".into(),
            format!("95 % (α = {})", params.estimate.alpha),
        ),
        ("detector".into(), inp.model.detector.clone()),
        ("cell".into(), format!("{} m", inp.grid.pixel_size())),
    ]
    .into_iter()
    .chain(
        inp.crs_notes
            .iter()
            .map(|(k, v)| (format!("{k} CRS"), v.clone())),
    )
    .collect();
    let meta = PageMeta {
        site,
        generated,
        provenance,
        inputs: input_rows,
        warnings: warnings.to_vec(),
        cell_m: inp.grid.pixel_size(),
    };
    let truth_marks = qa
        .map(|q| {
            q.truth
                .iter()
                .map(|t| {
                    let tip = format!(
                        "reference {} · {} · predicted {} · {}",
                        t.item.id,
                        t.item.class.as_deref().unwrap_or("no class"),
                        pct(t.predicted),
                        t.detection
                            .as_deref()
                            .map_or("missed".to_string(), |d| format!("found by {d}"))
                    );
                    (t.item.clone(), t.found, tip)
                })
                .collect()
        })
        .unwrap_or_default();
    let map = MapInput {
        band: layers.classes[layers.reference].detectability,
        grid: &inp.grid,
        zones: &inp.zones,
        truth: truth_marks,
    };
    let mut page = build_page(
        analysis,
        &inp.model,
        &reference,
        params.rank_by,
        &meta,
        &map,
    );
    page.qa = qa.map(|q| qa_view(q, &layers.classes[layers.reference].class.curve));
    let html = page.render().context("rendering the HTML report")?;

    let out = |name: &str| a.output.join(name);
    write_feature_collection(&out("zones.geojson"), &zone_feats, crs_member.as_deref())?;
    write_feature_collection(
        &out("detections.geojson"),
        &det_feats,
        crs_member.as_deref(),
    )?;
    if let Some(t) = &truth_feats {
        write_feature_collection(&out("truth.geojson"), t, crs_member.as_deref())?;
    }
    write_atomic(
        &out("summary.json"),
        (serde_json::to_string_pretty(&summary)? + "\n").as_bytes(),
    )?;
    write_atomic(&out("report.html"), html.as_bytes())?;
    Ok(())
}

fn site_name(detections: &Path) -> String {
    detections
        .parent()
        .and_then(|p| p.file_name())
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| !n.is_empty())
        .unwrap_or_else(|| "survey site".into())
}

fn truth_features(
    q: &QaResult,
    project: clearsight::report::geojson::Project,
) -> anyhow::Result<Vec<Value>> {
    let mut out = Vec::with_capacity(q.truth.len());
    for t in &q.truth {
        let props = json!({
            "id": t.item.id,
            "class": t.item.class,
            "class_used": t.class_used,
            "class_known": t.class_known,
            "predicted_detectability": t.predicted,
            "fcover_pct": t.fcover_pct,
            "found": t.found,
            "detection": t.detection,
        });
        out.push(clearsight::io::vector::feature(
            footprint_geometry(&t.item.footprint, project)?,
            obj(props),
        ));
    }
    Ok(out)
}
