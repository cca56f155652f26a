//! Writing the report's outputs: GeoJSON layers, the GeoPackage (on a thread of its
//! own), summary.json, report.html, the QGIS project and the manifest, staged and
//! committed together.

use std::sync::OnceLock;

use askama::Template;

use crate::error::Context;
use crate::io::atomic::{stage, PendingFile};
use crate::io::evidence::bagit::BagInfo;
use crate::io::evidence::bundle::Bundle;
use crate::io::evidence::provenance::{command_line, sha256_file, timestamp};
use crate::io::styles::{stage_qgz, stage_sidecar};
use crate::io::vector::{spatial_ref, stage_feature_collection, wgs84, Reprojector};
use crate::report::geojson::Entries;
use crate::report::page::{build_page, pct, qa_view, trust_note, MapInput, PageMeta};
use crate::report::summary::{FieldCalibrationUsed, InputDigest, RasterSummary, ReportSummary};
use crate::style::raster::{band_style, BandRamp};
use crate::style::{site_styles, SiteStyles};
use crate::survey::site::Layers;
use crate::{Error, Result};

use super::analysis::Analysed;
use super::features::{feature_sets, FeatureSets, Figures};
use super::host::Retained;
use super::inputs::Inputs;
use super::manifest::{site_name, ManifestParameters};
use super::request::{OutputCrs, ReportRequest};
use super::targets::Output;
use super::{gpkg, project};

/// What the report is made of.
#[derive(Clone, Copy)]
pub(super) struct Made<'a, 'b> {
    pub req: &'b ReportRequest,
    pub out: &'b Output,
    pub inputs: &'a Inputs,
    pub layers: &'b Layers<'a>,
    pub analysed: &'b Analysed,
}

/// Writes every output, committed together with the detectability raster made from a
/// DSM; what the outputs were made from goes to `retained`.
///
/// # Errors
/// An output that cannot be made or written.
pub(super) fn write_outputs(m: Made, retained: &mut Retained) -> Result<()> {
    let (inp, layers) = (m.inputs, m.layers);
    let srs = spatial_ref(&inp.grid.crs_wkt, "raster CRS")?;
    let (to_out, crs_member) = match m.req.output_crs {
        OutputCrs::Native => {
            let mut s = srs.clone();
            let name = match s.auto_identify_epsg().ok().and_then(|_| s.auth_code().ok()) {
                Some(code) => format!("urn:ogc:def:crs:EPSG::{code}"),
                None => inp.grid.crs_wkt.clone(),
            };
            (Reprojector::new(&srs, &srs)?, Some(name))
        }
        OutputCrs::Wgs84 => (Reprojector::new(&srs, &wgs84()?)?, None),
    };
    let generated = timestamp();
    let band = layers.classes[layers.reference].detectability;
    let reference = layers.classes[layers.reference].class.name.as_str();
    let a = &m.analysed;
    let figures: Figures = (&a.analysis, &inp.zones, a.qa.as_ref());
    let reproject = m.req.output_crs == OutputCrs::Wgs84;
    // The features and their layers' styles, once made here, are shared with the
    // GeoPackage's thread, which writes the raster and makes its own geometries meanwhile.
    let built: OnceLock<(FeatureSets, SiteStyles)> = OnceLock::new();
    let shared = &built;
    let written = std::thread::scope(|scope| {
        let (ready, made) = std::sync::mpsc::channel::<&(FeatureSets, SiteStyles)>();
        // The GeoPackage is written on a thread of its own while the rest is made: SQLite
        // takes about a second for 10⁵ detections.
        let target = m.out.folder.join("report.gpkg");
        let (grid, generated) = (&inp.grid, &generated);
        let gpkg = scope.spawn(move || {
            let features = move || made.recv().ok();
            gpkg::geopackage(
                &target,
                figures,
                (features, reproject),
                (band, reference),
                grid,
                generated,
            )
        });
        let wait_gpkg = move || {
            gpkg.join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
        };
        let features = feature_sets(figures, &|pts| to_out.points(pts))?;
        let (zf, df, tf) = &features;
        let styles = site_styles(zf, df, tf.as_deref(), reference);
        let both = shared.get_or_init(|| (features, styles));
        // The thread is waiting for them (it ends on its own if this thread fails).
        let _ = ready.send(both);
        let (features, styles) = (&both.0, &both.1);
        let rest = Rest {
            generated,
            crs_member: crs_member.as_deref(),
            features,
            styles,
        };
        write_rest(m, rest, wait_gpkg, retained)
    });
    retained.0.push(Box::new(built));
    written
}

/// The features in the output CRS, their layers' styles, and when they were made.
struct Rest<'b> {
    generated: &'b str,
    crs_member: Option<&'b str>,
    features: &'b FeatureSets,
    styles: &'b SiteStyles,
}

/// The outputs besides the GeoPackage, which `gpkg` waits for, committed together.
fn write_rest(
    m: Made,
    r: Rest,
    gpkg: impl FnOnce() -> Result<PendingFile>,
    retained: &mut Retained,
) -> Result<()> {
    let inp = m.inputs;
    let mut input_rows = Vec::new();
    for (role, path) in &inp.files {
        input_rows.push((role.clone(), path.display().to_string(), sha256_file(path)?));
    }
    let site = site_name(m.req);
    let summary_text = summary_json(m, r.generated, &site, &input_rows)?;
    let meta = page_meta(m, site, r.generated.to_string(), input_rows);
    let html = page_html(m, &meta)?;
    // Controls and bidi overrides from input text are shown, not obeyed (crate::text).
    let shown = crate::text::visible(&html);
    let mut bundle = Bundle::new(
        m.out.folder.join("manifest.json"),
        serde_json::to_value(ManifestParameters::of(m.req, &m.analysed.params))
            .map_err(|e| Error::Refused(format!("the manifest's parameters: {e}")))?,
    );
    for ((role, path), (_, _, sha)) in inp.files.iter().zip(&meta.inputs) {
        bundle.input_hashed(role, path, sha.clone())?;
    }
    stage_layers(m, &r, &mut bundle)?;
    let out = |name: &str| m.out.folder.join(name);
    // Staged before the GeoPackage is waited for, recorded after it as before.
    let summary = stage(&out("summary.json"), &summary_text)?;
    let report = stage(&out("report.html"), shown.as_bytes())?;
    let pdf = match m.req.pdf {
        true => Some(print_pdf(m, shown.as_bytes())?),
        false => None,
    };
    let qgs = project::site_project(m.req, &m.out.folder, &inp.grid, &meta.site, r.styles)?;
    bundle.output("geopackage", gpkg()?)?;
    bundle.output("QGIS project", stage_qgz(&out("report.qgz"), &qgs)?)?;
    bundle.output("summary", summary)?;
    bundle.output("report", report)?;
    if let Some(pdf) = pdf {
        bundle.output("report (PDF)", pdf)?;
    }
    if let Some(root) = &m.out.bag_root {
        bundle.as_bag(
            root.clone(),
            BagInfo {
                site: meta.site.clone(),
                created: meta.generated.clone(),
                description: "clearsight evidence report: detectability, missed-mine estimates per zone, GIS layers, manifest".into(),
            },
        );
    }
    let committed = bundle.commit_signed(m.req.signing.as_ref());
    // Texts the size of the inputs: freeing them is the caller's to choose.
    retained.0.push(Box::new((summary_text, html, shown, meta)));
    committed
}

/// summary.json's text.
fn summary_json(
    m: Made,
    generated: &str,
    site: &str,
    input_rows: &[(String, String, String)],
) -> Result<Vec<u8>> {
    let (inp, a) = (m.inputs, m.analysed);
    let reference = &m.layers.classes[m.layers.reference].class.name;
    let command = command_line();
    let doc = ReportSummary {
        tool: "clearsight",
        version: env!("CARGO_PKG_VERSION"),
        generated,
        command: &command,
        site,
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
        parameters: &a.params,
        model: &inp.model,
        field_calibration: inp
            .model
            .field_calibration
            .as_ref()
            .map(|c| FieldCalibrationUsed::of(c, m.req.draws)),
        reference_class: reference,
        raster: RasterSummary::of(&inp.grid, &inp.map_settings),
        warnings: &a.warnings,
        counts: &a.analysis.counts,
        calibration: a.params.calibration,
        remaining_model: &a.analysis.remaining_model,
        site_figures: &a.analysis.site,
        zones: &a.analysis.zones,
        outside_zones: a.analysis.outside.as_ref(),
        qa: a.qa.as_ref(),
    };
    let text = serde_json::to_string_pretty(&doc)
        .map_err(|e| Error::Refused(format!("summary.json: {e}")))?;
    Ok((text + "\n").into_bytes())
}

/// The page's provenance, inputs and warnings.
fn page_meta(
    m: Made,
    site: String,
    generated: String,
    inputs: Vec<(String, String, String)>,
) -> PageMeta {
    let (req, inp) = (m.req, m.inputs);
    let provenance = vec![
        (
            "tool".to_string(),
            format!("clearsight {}", env!("CARGO_PKG_VERSION")),
        ),
        ("command".into(), command_line()),
        ("generated".into(), generated.clone()),
        ("min score".into(), req.min_score.to_string()),
        (
            "min detectability (HT floor)".into(),
            req.min_detectability.to_string(),
        ),
        (
            "upper bound".into(),
            format!("95 % (α = {})", m.analysed.params.estimate.alpha),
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
    PageMeta {
        site,
        generated,
        provenance,
        inputs,
        warnings: m.analysed.warnings.clone(),
        cell_m: inp.grid.pixel_size_m(),
    }
}

/// report.html, rendered.
fn page_html(m: Made, meta: &PageMeta) -> Result<String> {
    let (inp, layers, a) = (m.inputs, m.layers, m.analysed);
    let qa = a.qa.as_ref();
    let truth_marks = qa
        .map(|q| {
            q.truth
                .iter()
                .map(|t| {
                    // The cells of page::MARK_TABLES' reference table.
                    let row = vec![
                        t.item.id.clone(),
                        t.item.class.clone().unwrap_or_else(|| "no class".into()),
                        pct(t.predicted),
                        t.detection
                            .as_deref()
                            .map_or("missed".to_string(), |d| format!("by detection {d}")),
                    ];
                    (t.item.clone(), t.found, row)
                })
                .collect()
        })
        .unwrap_or_default();
    let r = &layers.classes[layers.reference];
    let used_band = layers.field.map(|f| {
        crate::survey::calibrated::calibrated_band(
            f,
            r.detectability,
            layers.hv_around,
            r.class.height_m,
            f.calibration.class_index(&r.class.name),
        )
    });
    let map = MapInput {
        band: used_band
            .as_ref()
            .map_or(r.detectability.view(), |b| b.view()),
        calibrated: used_band.is_some(),
        grid: &inp.grid,
        zones: &inp.zones,
        truth: truth_marks,
        backdrop: &inp.backdrop,
    };
    let p = &a.params;
    let mut page = build_page(
        &a.analysis,
        &inp.model,
        &r.class.name,
        p.rank_by,
        meta,
        &map,
    );
    page.qa = qa.map(|q| qa_view(q, &r.class.curve));
    page.trust_note = trust_note(&inp.model, p.calibration, qa);
    page.render()
        .map_err(|e| Error::Refused(e.to_string()))
        .context("rendering the HTML report")
}

/// Stages the map's style, the GeoJSON layers and the zone table into `bundle`, after
/// the detectability raster made from a DSM.
fn stage_layers(m: Made, r: &Rest, bundle: &mut Bundle) -> Result<()> {
    let inp = m.inputs;
    let out = |name: &str| m.out.folder.join(name);
    for f in inp.staged.borrow_mut().drain(..) {
        bundle.output("detectability", f)?;
    }
    if let Some(band) = inp.made_band {
        let reference = &m.layers.classes[m.layers.reference].class.name;
        let title = format!("detectability of {reference}");
        let style = band_style(&BandRamp::detectability(band, &title));
        let qml = stage_sidecar(&out("detectability.tif"), &style)?;
        bundle.output("style (QGIS) of detectability.tif", qml)?;
    }
    let (zone_feats, det_feats, truth_feats) = r.features;
    let crs = r.crs_member;
    let zones = stage_feature_collection(&out("zones.geojson"), zone_feats, crs)?;
    bundle.output("zones", zones)?;
    let table = crate::report::zone_csv::zones_csv(&m.analysed.analysis)
        .map_err(|e| Error::Refused(e.to_string()))
        .context("the zone table")?;
    bundle.output("zone table", stage(&out("zones.csv"), table.as_bytes())?)?;
    let dets = stage_feature_collection(&out("detections.geojson"), det_feats, crs)?;
    bundle.output("detections", dets)?;
    if let Some(t) = truth_feats {
        let truth = stage_feature_collection(&out("truth.geojson"), t, crs)?;
        bundle.output("truth", truth)?;
    }
    Ok(())
}

/// report.pdf, printed from the page with headless Chromium, staged.
fn print_pdf(m: Made, html: &[u8]) -> Result<PendingFile> {
    let target = m.out.folder.join("report.pdf");
    let chromium = crate::io::evidence::pdf::find_chromium(&target)?;
    let pending = PendingFile::new(&target)?;
    crate::io::evidence::pdf::print_pdf(&chromium, html, pending.path(), &target)?;
    Ok(pending)
}
