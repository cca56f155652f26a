//! The report from input files to a committed folder: detections × detectability →
//! what was missed per zone, as report.html, summary.json, GeoJSON and GeoPackage
//! layers, a QGIS project and a manifest (signed, as a bag, printed to PDF when asked).
//!
//! [`run`] does what `clearsight report` does, for any program: a [`ReportRequest`] in,
//! the [`ReportOutputs`] written out. It prints nothing: progress lines go to the
//! [`Host`], and the warnings come back with the outputs.

use crate::error::Context;
use crate::io::atomic::NewFolders;
use crate::Result;

mod analysis;
mod backdrop;
mod features;
mod gpkg;
mod host;
mod inputs;
mod layers;
mod manifest;
mod placement;
mod project;
mod request;
mod settings;
mod stale;
mod targets;
mod warnings;
mod write;

pub use host::{Host, ReportOutputs, Retained, Silent};
pub use request::{
    DetectionSource, DsmMap, InputCrs, Layout, MapSource, OutputCrs, ReportRequest, TerrainRecord,
    Weighing, ZoneSource,
};
pub use stale::MAY_WRITE;

/// Makes the report `request` asks for.
///
/// # Errors
/// Bad input or options (named, with the fix), outputs that exist (without `force`),
/// I/O failures; nothing is half-written.
pub fn run(request: &ReportRequest, host: &dyn Host) -> Result<ReportOutputs> {
    request.validate()?;
    let out = targets::Output::of(request)?;
    let folders = NewFolders::create(&out.folder)
        .with_context(|| format!("cannot create output folder {}", out.folder.display()))?;
    let mut inputs = inputs::read_inputs(request, &out.folder, host)?;
    let (classes, band_notes) =
        layers::class_layers(request, &out.folder, &inputs.model, &mut inputs.bands)?;
    let inputs = inputs;
    let cal = analysis::calibration(request, &inputs)?;
    let field = analysis::field_model(&inputs, &cal, request.draws);
    let layers = analysis::layers(&inputs, &classes, &cal, field.as_ref());
    let analysed = analysis::analyse_site(request, &inputs, &layers, &cal, band_notes)?;
    let mut retained = Retained(vec![]);
    let made = write::Made {
        req: request,
        out: &out,
        inputs: &inputs,
        layers: &layers,
        analysed: &analysed,
    };
    write::write_outputs(made, &mut retained)?;
    folders.keep();
    let removed = match request.force {
        true => stale::remove_stale(&out.folder, out.bag_root.as_deref(), &out.names)?,
        false => vec![],
    };
    // Every output is committed: no staged file is left for a drop to remove.
    debug_assert!(inputs.staged.borrow().is_empty());
    let (zones, warnings) = (analysed.analysis.zones.len(), analysed.warnings.clone());
    drop(layers);
    drop(field);
    retained.0.push(Box::new((analysed, cal)));
    retained.0.push(Box::new(inputs));
    Ok(ReportOutputs {
        folder: out.folder,
        files: out.names,
        removed,
        warnings,
        zones,
        retained,
    })
}
