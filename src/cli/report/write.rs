//! Writing the report's outputs: GeoJSON layers, the GeoPackage (on a thread of its
//! own), summary.json, report.html and the manifest, staged and committed together.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::Context;
use askama::Template;
use clearsight::geometry::grid::Grid;
use clearsight::geometry::items::Zone;
use clearsight::io::atomic::{stage, PendingFile};
use clearsight::io::evidence::provenance::{command_line, sha256_file, timestamp};
use clearsight::io::gpkg::{CoverageLayer, GeoPackage, TableStyle, VectorLayer};
use clearsight::io::styles::{project_relative, stage_qgz, stage_sidecar};
use clearsight::io::vector::{spatial_ref, stage_feature_collection, wgs84, Reprojector};
use clearsight::report::geojson::{
    detection_features, footprint_geometries, obj, zone_features, zone_geometries, Entries,
    TruthFields,
};
use clearsight::report::page::{build_page, pct, qa_view, trust_note, MapInput, PageMeta};
use clearsight::report::summary::{
    FieldCalibrationUsed, InputDigest, RasterSummary, ReportSummary,
};
use clearsight::style::project::{qgs, Layer, Source};
use clearsight::style::raster::{band_style, BandRamp};
use clearsight::style::{site_styles, SiteStyles};
use clearsight::survey::field_qa::QaResult;
use clearsight::survey::site::{Layers, SiteAnalysis, SiteParams};
use clearsight::units::Length;
use serde_json::{json, Map, Value};

use super::{Args, Inputs};
use crate::clearsight_cli::bundle::Bundle;

/// Zones, detections and truth (when given) as GeoJSON features.
type FeatureSets = (Vec<Value>, Vec<Value>, Option<Vec<Value>>);

/// What the report is made of.
#[derive(Clone, Copy)]
pub(super) struct Staged<'a, 'b> {
    pub inputs: &'a Inputs,
    pub layers: &'b Layers<'a>,
    pub analysis: &'b SiteAnalysis,
    pub qa: Option<&'b QaResult>,
    pub params: &'b SiteParams,
    pub warnings: &'b [String],
}

/// Writes report.html, summary.json, the GeoJSON layers and manifest.json, committed
/// together with the detectability raster made from --dsm.
pub(super) fn write_outputs(a: &Args, s: Staged) -> anyhow::Result<()> {
    let Staged {
        inputs: inp,
        layers,
        analysis,
        qa,
        ..
    } = s;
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
    let generated = timestamp();
    let band = layers.classes[layers.reference].detectability;
    let reference = layers.classes[layers.reference].class.name.as_str();
    let (zones, grid) = (&inp.zones, &inp.grid);
    let figures: Figures = (analysis, zones, qa);
    // The features, once made here, are shared with the GeoPackage's thread, which
    // writes the raster and makes its own geometries meanwhile.
    let built: OnceLock<FeatureSets> = OnceLock::new();
    let shared = &built;
    let written = std::thread::scope(|scope| {
        let (ready, made) = std::sync::mpsc::channel::<&FeatureSets>();
        // The GeoPackage is written on a thread of its own while the rest is made: SQLite
        // takes about a second for 10⁵ detections.
        let gpkg = scope.spawn(|| {
            let features = move || made.recv().ok();
            geopackage(
                &a.output.join("report.gpkg"),
                figures,
                (features, !a.native_crs),
                (band, reference),
                grid,
                &generated,
            )
        });
        let wait_gpkg = move || {
            gpkg.join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
        };
        let features = feature_sets(figures, &|pts| to_out.points(pts))?;
        let features = shared.get_or_init(|| features);
        // The thread is waiting for them (it ends on its own if this thread fails).
        let _ = ready.send(features);
        write_rest(
            a,
            Rest {
                staged: s,
                generated: &generated,
                crs_member: crs_member.as_deref(),
                features,
            },
            wait_gpkg,
        )
    });
    super::super::free_at_exit(built);
    written
}

/// What the figures are: the analysis, the zones' geometry, the field QA.
type Figures<'a> = (&'a SiteAnalysis, &'a [Zone], Option<&'a QaResult>);

/// The zones, detections and truth features, each point through `project`.
fn feature_sets(
    (analysis, zones, qa): Figures,
    project: clearsight::report::geojson::Project,
) -> anyhow::Result<FeatureSets> {
    let zone_feats = zone_features(&analysis.zones, zones, project)?;
    let detections = detection_features(&analysis.detections, project, &|i| {
        let mut m = Map::new();
        if let Some(q) = qa {
            m.insert("matched_truth".into(), json!(q.detection_truth[i]));
        }
        m
    })?;
    let truth = match qa {
        Some(q) => Some(truth_features(q, project)?),
        None => None,
    };
    Ok((zone_feats, detections, truth))
}

/// The geometries of [`feature_sets`], each point through `project`, feature for
/// feature.
fn geometry_sets(
    (analysis, zones, qa): Figures,
    project: clearsight::report::geojson::Project,
) -> anyhow::Result<(Vec<Value>, Vec<Value>, Vec<Value>)> {
    let zone_geoms = zone_geometries(&analysis.zones, zones, project)?;
    let det_geoms = footprint_geometries(
        analysis.detections.iter().map(|d| &d.item.footprint),
        project,
    )?;
    let truth_geoms = match qa {
        Some(q) => footprint_geometries(q.truth.iter().map(|t| &t.item.footprint), project)?,
        None => vec![],
    };
    Ok((zone_geoms, det_geoms, truth_geoms))
}

/// `report.gpkg`, staged: the detectability band and every layer in the raster's CRS.
/// `features` gives the report's features once they are made (`None` when they were
/// not); when `reproject`, their geometry is in another CRS and is made again from the
/// figures in the raster's.
fn geopackage<'f, 'a>(
    target: &Path,
    figures: Figures,
    (features, reproject): (impl FnOnce() -> Option<&'f FeatureSets>, bool),
    (band, reference): (ndarray::ArrayView2<'a, f32>, &str),
    grid: &'a Grid,
    generated: &str,
) -> anyhow::Result<PendingFile> {
    let srs = spatial_ref(&grid.crs_wkt, "raster CRS")?;
    let description = format!(
        "detectability of {reference}: the probability that the detector finds an item present in the cell (0-1)"
    );
    let coverage = CoverageLayer {
        name: "detectability",
        description,
        unit: "1",
        values: band,
        grid,
    };
    let mut gpkg = GeoPackage::create(target, &srs, Some(coverage), generated)?;
    let geoms = match reproject {
        true => Some(geometry_sets(figures, &|pts| Ok(pts.to_vec()))?),
        false => None,
    };
    let Some((gz, gd, gt)) = features() else {
        anyhow::bail!("{}: the report's features were not made", target.display());
    };
    let mut vector_layers = vec![
        VectorLayer {
            name: "zones",
            features: gz,
            geometries: geoms.as_ref().map(|g| g.0.as_slice()),
        },
        VectorLayer {
            name: "detections",
            features: gd,
            geometries: geoms.as_ref().map(|g| g.1.as_slice()),
        },
    ];
    if let Some(t) = gt {
        vector_layers.push(VectorLayer {
            name: "truth",
            features: t,
            geometries: geoms.as_ref().map(|g| g.2.as_slice()),
        });
    }
    gpkg.write_layers(&vector_layers)?;
    let styles = site_styles(gz, gd, gt.as_deref(), reference);
    let mut table_styles = vec![
        TableStyle {
            table: "zones",
            vector: true,
            style: &styles.zones,
        },
        TableStyle {
            table: "detections",
            vector: true,
            style: &styles.detections,
        },
        TableStyle {
            table: "detectability",
            vector: false,
            style: &styles.detectability,
        },
    ];
    if let Some(t) = &styles.truth {
        table_styles.push(TableStyle {
            table: "truth",
            vector: true,
            style: t,
        });
    }
    gpkg.write_styles(&table_styles, generated)?;
    Ok(gpkg.finish()?)
}

/// What the rest of the report is made of: the figures, and the features in WGS84 (or
/// the raster's CRS).
struct Rest<'a, 'b> {
    staged: Staged<'a, 'b>,
    generated: &'b str,
    crs_member: Option<&'b str>,
    features: &'b FeatureSets,
}

/// The outputs besides the GeoPackage, which `gpkg` waits for, committed together.
fn write_rest(
    a: &Args,
    r: Rest,
    gpkg: impl FnOnce() -> anyhow::Result<PendingFile>,
) -> anyhow::Result<()> {
    let Rest {
        staged:
            Staged {
                inputs: inp,
                layers,
                analysis,
                qa,
                params,
                warnings,
            },
        generated,
        crs_member,
        features: (zone_feats, det_feats, truth_feats),
    } = r;
    let generated = generated.to_string();
    let mut input_rows = Vec::new();
    for (role, path) in &inp.files {
        input_rows.push((role.clone(), path.display().to_string(), sha256_file(path)?));
    }
    let site = a.site.clone().unwrap_or_else(|| {
        // The folder of the detections, else of the raster (tiles sit in sub-folders).
        let named = a
            .detections
            .as_deref()
            .or(a.dsm.as_deref())
            .or(a.detectability.as_deref());
        named.map_or_else(|| "survey site".into(), site_name)
    });
    let reference = layers.classes[layers.reference].class.name.clone();
    let command = command_line();
    let summary_doc = ReportSummary {
        tool: "clearsight",
        version: env!("CARGO_PKG_VERSION"),
        generated: &generated,
        command: &command,
        site: &site,
        inputs: input_rows
            .iter()
            .map(|(role, path, sha256)| InputDigest { role, path, sha256 })
            .collect(),
        detections_import: inp.import.as_ref(),
        vector_crs: Entries(
            inp.crs_notes
                .iter()
                .map(|(k, v)| (k.clone(), v.as_str()))
                .collect(),
        ),
        parameters: params,
        model: &inp.model,
        field_calibration: inp
            .model
            .field_calibration
            .as_ref()
            .map(|c| FieldCalibrationUsed::of(c, a.draws)),
        reference_class: &reference,
        raster: RasterSummary::of(&inp.grid, &inp.map_settings),
        warnings,
        counts: &analysis.counts,
        calibration: params.calibration,
        remaining_model: &analysis.remaining_model,
        site_figures: &analysis.site,
        zones: &analysis.zones,
        outside_zones: analysis.outside.as_ref(),
        qa,
    };
    let summary_text = (serde_json::to_string_pretty(&summary_doc)? + "\n").into_bytes();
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
        ("cell".into(), format!("{} m", inp.grid.pixel_size_m())),
    ]
    .into_iter()
    .chain(
        inp.crs_notes
            .iter()
            .map(|(k, v)| (format!("{k} CRS"), v.clone())),
    )
    .chain(
        inp.import
            .iter()
            .map(|s| ("detections imported".to_string(), s.sentence())),
    )
    .collect();
    let meta = PageMeta {
        site,
        generated,
        provenance,
        inputs: input_rows,
        warnings: warnings.to_vec(),
        cell_m: inp.grid.pixel_size_m(),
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
    let used_band = layers.field.map(|f| {
        let r = &layers.classes[layers.reference];
        clearsight::survey::calibrated::calibrated_band(
            f,
            r.detectability,
            layers.hv_around,
            r.class.height_m,
            f.calibration.class_index(&r.class.name),
        )
    });
    let map = MapInput {
        band: match &used_band {
            Some(b) => b.view(),
            None => layers.classes[layers.reference].detectability.view(),
        },
        calibrated: used_band.is_some(),
        grid: &inp.grid,
        zones: &inp.zones,
        truth: truth_marks,
        backdrop: &inp.backdrop,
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
    page.trust_note = trust_note(&inp.model, params.calibration, qa);
    let html = page.render().context("rendering the HTML report")?;

    let out = |name: &str| a.output.join(name);
    let mut bundle = Bundle::new(out("manifest.json"), manifest_parameters(a, params));
    for ((role, path), (_, _, sha)) in inp.files.iter().zip(&meta.inputs) {
        bundle.input_hashed(role, path, sha.clone())?;
    }
    for f in inp.staged.borrow_mut().drain(..) {
        bundle.output("detectability", f)?;
    }
    if let Some(band) = inp.made_band {
        let title = format!("detectability of {reference}");
        bundle.output(
            "style (QGIS) of detectability.tif",
            stage_sidecar(
                &out("detectability.tif"),
                &band_style(&BandRamp::detectability(band, &title)),
            )?,
        )?;
    }
    bundle.output(
        "zones",
        stage_feature_collection(&out("zones.geojson"), zone_feats, crs_member)?,
    )?;
    let table = clearsight::report::zone_csv::zones_csv(analysis).context("the zone table")?;
    bundle.output("zone table", stage(&out("zones.csv"), table.as_bytes())?)?;
    let dets = stage_feature_collection(&out("detections.geojson"), det_feats, crs_member)?;
    bundle.output("detections", dets)?;
    if let Some(t) = &truth_feats {
        bundle.output(
            "truth",
            stage_feature_collection(&out("truth.geojson"), t, crs_member)?,
        )?;
    }
    // Staged before the GeoPackage is waited for, recorded after it as before.
    let summary = stage(&out("summary.json"), &summary_text)?;
    // Controls and bidi overrides from input text are shown, not obeyed (crate::text).
    let shown = clearsight::text::visible(&html);
    let report = stage(&out("report.html"), shown.as_bytes())?;
    let pdf = match a.pdf {
        true => {
            let target = out("report.pdf");
            let chromium = clearsight::io::evidence::pdf::find_chromium(&target)?;
            let pending = clearsight::io::atomic::PendingFile::new(&target)?;
            clearsight::io::evidence::pdf::print_pdf(
                &chromium,
                shown.as_bytes(),
                pending.path(),
                &target,
            )?;
            Some(pending)
        }
        false => None,
    };
    let styles = site_styles(zone_feats, det_feats, truth_feats.as_deref(), &reference);
    let project = site_project(a, &inp.grid, &meta.site, &styles)?;
    bundle.output("geopackage", gpkg()?)?;
    bundle.output("QGIS project", stage_qgz(&out("report.qgz"), &project)?)?;
    bundle.output("summary", summary)?;
    bundle.output("report", report)?;
    if let Some(pdf) = pdf {
        bundle.output("report (PDF)", pdf)?;
    }
    if let Some(root) = &a.bag_root {
        bundle.as_bag(
            root.clone(),
            clearsight::io::evidence::bagit::BagInfo {
                site: meta.site.clone(),
                created: meta.generated.clone(),
                description: "clearsight evidence report: detectability, missed-mine estimates per zone, GIS layers, manifest".into(),
            },
        );
    }
    let committed = bundle.commit_signed(Some(&a.signing));
    // Trees and texts the size of the inputs: freeing them costs a fifth of a second
    // at 10⁵ detections, which the end of the process does for nothing.
    drop(map);
    super::super::free_at_exit((summary_text, page, html, shown, meta));
    committed
}

/// `report.qgz`'s project: the orthomosaic (with `--ortho`), detectability, zones,
/// detections and truth, drawn in that order from the bottom up, from the GeoPackage
/// beside it, in the raster's CRS.
fn site_project(a: &Args, grid: &Grid, site: &str, styles: &SiteStyles) -> anyhow::Result<String> {
    let gpkg = "./report.gpkg";
    let vector = |name: &str, shape| Source::Vector(format!("{gpkg}|layername={name}"), shape);
    let mut layers = Vec::new();
    // Over an orthomosaic the map is drawn at the page's opacity, so the ground shows.
    let over_ortho;
    let detectability = match &a.ortho {
        Some(o) => {
            layers.push(Layer {
                name: "orthomosaic",
                source: Source::Raster(project_relative(&a.output, o)),
                style: None,
            });
            let title = styles.detectability.name.clone();
            let mut ramp = BandRamp::detectability(1, &title);
            ramp.opacity = 0.55;
            over_ortho = band_style(&ramp);
            &over_ortho
        }
        None => &styles.detectability,
    };
    layers.push(Layer {
        name: "detectability",
        source: Source::Raster(format!("GPKG:{gpkg}:detectability")),
        style: Some(detectability),
    });
    layers.push(Layer {
        name: "zones",
        source: vector("zones", clearsight::style::vector::Shape::Polygon),
        style: Some(&styles.zones),
    });
    layers.push(Layer {
        name: "detections",
        source: vector("detections", styles.detections_shape),
        style: Some(&styles.detections),
    });
    if let Some(t) = &styles.truth {
        layers.push(Layer {
            name: "truth",
            source: vector("truth", styles.truth_shape),
            style: Some(t),
        });
    }
    let g = &grid.geotransform;
    let (x1, y1) = (
        g[0] + grid.width as f64 * g[1],
        g[3] + grid.height as f64 * g[5],
    );
    let extent = [g[0].min(x1), g[3].min(y1), g[0].max(x1), g[3].max(y1)];
    Ok(qgs(site, &grid.crs_wkt, extent, &layers))
}

fn manifest_parameters(a: &Args, params: &SiteParams) -> Value {
    let t = &a.terrain;
    json!({
        "site": params,
        "band": a.band,
        "grid_m": a.grid.map(Length::metres),
        "site_name": a.site,
        "vector_crs": a.vector_crs,
        "native_crs": a.native_crs,
        "window": a.window,
        "match_distance_m": a.match_distance.metres(),
        "dsm_terrain": a.dsm.as_ref().map(|_| json!({
            "sigma_m": t.sigma.metres(), "cell_m": t.cell.metres(),
            "quantile": t.quantile, "min_valid": t.min_valid,
        })),
    })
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
    let geometries = footprint_geometries(q.truth.iter().map(|t| &t.item.footprint), project)?;
    Ok(q.truth
        .iter()
        .zip(geometries)
        .map(|(t, g)| {
            let props = serde_json::to_value(TruthFields::of(t)).unwrap_or_default();
            clearsight::io::vector::feature(g, obj(props))
        })
        .collect())
}
