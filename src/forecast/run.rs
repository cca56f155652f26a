//! `clearsight forecast` as a library call: a [`ForecastRequest`] in, forecast.tif,
//! forecast.qml, summary.json, zones.geojson and forecast.html staged out
//! ([`ForecastOutputs`]), in one pass over the DSM (paper §5: when and where to fly).

use std::path::{Path, PathBuf};

use crate::error::{refuse, Context, Error, Result};
use crate::forecast::outputs::{self, ForecastOutputs};
use crate::forecast::plan::ForecastPlan;
use crate::forecast::results::Dates;
use crate::forecast::sink::{self, ForecastSink};
use crate::forecast::two_dates::{self, GrowthSource};
use crate::forecast::zones::ZoneWeights;
use crate::geometry::grid::Grid;
use crate::geometry::items::{grid_zones, Zone};
use crate::io::atomic::NewFolders;
use crate::io::raster::DsmReader;
use crate::io::targets::{check_targets, same_file};
use crate::io::vector::features::{read_zones, ReadOptions};
use crate::io::vector::spatial_ref;
use crate::model::RecallModel;
use crate::progress::Progress;
use crate::survey::coverage::Polygon;
use crate::survey::site::polygons;
use crate::terrain::job::{check_gsd, check_heights, classes};
use crate::terrain::{self, DetectabilityParams, Plan};
use crate::units::Length;

pub use super::request::ForecastRequest;

/// Most zones a forecast takes (each holds a sum per class, scenario and day).
const MAX_ZONES: usize = 20_000;

impl ForecastRequest {
    /// The files a forecast writes, in its folder.
    pub fn output_names(&self) -> Vec<&'static str> {
        let mut v = vec![
            "forecast.tif",
            "forecast.qml",
            "summary.json",
            "zones.geojson",
            "forecast.html",
            "manifest.json",
        ];
        if self.sign_key.is_some() {
            v.push("manifest.json.minisig");
        }
        v
    }

    /// The inputs, with the option that gave each (the DSM first).
    pub fn inputs(&self) -> Vec<(&'static str, &Path)> {
        let mut inputs = vec![("the DSM", self.dsm.as_path())];
        inputs.extend(self.earlier.as_deref().map(|p| ("--earlier", p)));
        inputs.extend(self.zones.as_deref().map(|p| ("--zones", p)));
        inputs.extend(self.model.as_deref().map(|p| ("--model", p)));
        inputs.extend(self.sign_key.as_deref().map(|p| ("--sign", p)));
        inputs
    }

    /// Everything checked before the DSM is read: the days, the rates, the dates.
    ///
    /// # Errors
    /// A value out of range, naming its option and the fix.
    pub fn check(&self) -> Result<Option<Dates>> {
        if let Some(w) = self.days.windows(2).find(|w| w[1] <= w[0]) {
            refuse!(
                "--days: {} comes after {}; give days in increasing order, e.g. --days 7,14,30",
                w[1],
                w[0]
            );
        }
        if self.growth.is_none() && self.earlier.is_none() {
            refuse!("give --growth RATE (e.g. 1cm/day or 3%/day), or --earlier DSM with --earlier-date and --date to measure it");
        }
        if !(self.threshold > 0.0 && self.threshold < 1.0) {
            refuse!(
                "--threshold {}: give a detectability between 0 and 1, e.g. 0.8",
                self.threshold
            );
        }
        let v0 = self.vegetated_above.metres();
        if !(v0.is_finite() && (0.0..=0.5).contains(&v0)) {
            refuse!("--vegetated-above {v0} m: give a height of 0 to 50 cm, e.g. 1cm");
        }
        if let Some(c) = self.cut_to {
            if !(c.metres().is_finite() && c.metres() >= 0.0 && c.metres() <= 2.0) {
                refuse!("--cut-to {}: give a height of 0 to 2 m, e.g. 5cm", c);
            }
        }
        if let Some(m) = self.map_day {
            if m != 0 && !self.days.contains(&m) {
                refuse!("--map-day {m}: not one of --days (or 0, today)");
            }
        }
        self.dates().map(Some)
    }

    /// The survey's date and the days since the earlier survey, when given.
    fn dates(&self) -> Result<Dates> {
        let date = self
            .date
            .as_deref()
            .map(|d| outputs::parse_date("--date", d))
            .transpose()?;
        let Some((e, d)) = self.earlier_date.as_ref().zip(date) else {
            return Ok(Dates {
                today: date,
                between: None,
            });
        };
        let e = outputs::parse_date("--earlier-date", e)?;
        let between = (d - e) as f64;
        if between <= 0.0 {
            refuse!(
                "--earlier-date {} is not before --date {}: the earlier survey must come first",
                self.earlier_date.as_deref().unwrap_or_default(),
                self.date.as_deref().unwrap_or_default()
            );
        }
        Ok(Dates {
            today: Some(d),
            between: Some(between),
        })
    }
}

/// Runs the forecast: checks the request, reads the DSM once and stages every output.
/// An output folder this run made is removed again if it fails.
///
/// # Errors
/// Bad input or parameters, I/O failures, outputs that exist (without `force`).
pub fn run(r: &ForecastRequest, progress: &mut dyn Progress) -> Result<ForecastOutputs> {
    let existed = r.output.exists();
    let result = forecast(r, progress);
    if result.is_err() && !existed {
        // Only an empty folder is removed: one this run made and wrote nothing into.
        let _ = std::fs::remove_dir(&r.output);
    }
    result
}

/// The site read: its model, its DSM's grids and plan, its zones and their weights.
struct Site {
    model: RecallModel,
    reference: usize,
    grid: Grid,
    params: DetectabilityParams,
    tplan: Plan,
    cells: Grid,
    zones: Vec<Zone>,
    parts: Vec<Vec<Polygon>>,
    weights: ZoneWeights,
    warnings: Vec<String>,
}

fn forecast(r: &ForecastRequest, progress: &mut dyn Progress) -> Result<ForecastOutputs> {
    let dates = r.check()?;
    let (site, reader) = read_site(r)?;
    let Site {
        model, reference, ..
    } = &site;
    let mut warnings = site.warnings.clone();
    let growth = match &r.earlier {
        Some(earlier) => two_dates::measure(
            &two_dates::Surveys {
                earlier,
                later: &r.dsm,
                band: r.band,
                params: &site.params,
                between_days: dates.as_ref().and_then(|d| d.between).unwrap_or(1.0),
                vegetated_above_m: r.vegetated_above.metres(),
                reference: &model.classes[*reference],
                z_unit: r.method.z_unit,
            },
            (&site.parts, &site.zones),
            progress,
            &mut warnings,
        )?,
        None => GrowthSource::given(r.growth.context("--growth or --earlier")?),
    };
    let plan = ForecastPlan::new(
        model.classes.clone(),
        *reference,
        &r.days,
        growth.groups.clone(),
        r.vegetated_above.metres(),
        r.cut_to.map(Length::metres),
    );
    // Made now, removed again if the run fails.
    let folders = NewFolders::create(&r.output)
        .with_context(|| format!("cannot create folder {}", r.output.display()))?;
    let map_days = outputs::map_days(&plan.days, r.map_day);
    let (tif, sums, maps) = count(r, (&site, reader), &plan, &growth, &map_days, progress)?;
    outputs::write(outputs::Forecast {
        request: r,
        plan: &plan,
        cells: &site.cells,
        zones: &site.zones,
        weights: &site.weights,
        sums: &sums,
        growth: &growth,
        dates: dates.as_ref(),
        tif,
        maps: map_days.into_iter().zip(maps).collect(),
        warnings,
        detector: &model.detector,
        reference_name: &model.classes[*reference].name,
        folders,
    })
}

/// The one pass over the DSM: forecast.tif staged, the zones' sums, the mapped days'
/// bands.
fn count(
    r: &ForecastRequest,
    (site, mut reader): (&Site, DsmReader),
    plan: &ForecastPlan,
    growth: &GrowthSource,
    map_days: &[u32],
    progress: &mut dyn Progress,
) -> Result<sink::Finished> {
    let keep: Vec<usize> = map_days
        .iter()
        .filter_map(|&d| plan.entry(0, site.reference, d))
        .collect();
    let mut sink = ForecastSink::create(
        &r.output.join("forecast.tif"),
        plan,
        &site.tplan.rule,
        &site.cells,
        &site.weights,
        &growth.zone_group,
        sink::Metadata {
            dsm: &r.dsm,
            growth: &growth.label,
            params: &site.params,
            source_px: (site.grid.width, site.grid.height),
            keep: &keep,
        },
    )?;
    let tplan = &site.tplan;
    let tile = r
        .method
        .tile_cells
        .unwrap_or_else(|| tplan.default_tile_cells());
    progress.start(
        "DSM tiles",
        tplan.tile_count(site.grid.width, site.grid.height, tile) as u64,
    );
    let stats = terrain::run(&mut reader, &mut sink, tplan, tile, &mut |done, _| {
        progress.set(done as u64)
    })?;
    progress.finish();
    if stats.valid_cells == 0 {
        refuse!(
            "{}: no cell has {:.0} % valid pixels; fill the DSM's gaps first (gdal_fillnodata.py) or lower --min-valid",
            r.dsm.display(),
            r.method.min_valid * 100.0
        );
    }
    let unit = reader.vertical_unit().to_string();
    check_heights(&r.dsm, &unit, r.method.z_unit, &stats, &site.grid)?;
    sink.finish()
}

/// Reads the model and the DSM's grid, checks the outputs and the GSD, and reads the
/// zones (the whole raster last: the site's own series).
fn read_site(r: &ForecastRequest) -> Result<(Site, DsmReader)> {
    let model = classes(r.model.as_deref(), &r.object_heights)?;
    let reference = model
        .classes
        .iter()
        .position(|c| c.name == model.default_class)
        .unwrap_or(0);
    let targets: Vec<PathBuf> = r.output_names().iter().map(|n| r.output.join(n)).collect();
    let target_refs: Vec<&Path> = targets.iter().map(PathBuf::as_path).collect();
    check_targets(&r.inputs(), &target_refs, r.force)?;
    if let Some(e) = r.earlier.as_deref().filter(|e| same_file(e, &r.dsm)) {
        refuse!(
            "--earlier {} is the same file as the DSM: give the survey of an earlier date",
            e.display()
        );
    }
    let mut warnings = Vec::new();
    if model.field_calibration.is_some() {
        warnings.push(format!(
            "{} carries a field calibration; the forecast's figures are the map's own, not calibrated: the report's calibrated detectability of today may be lower",
            r.model.as_deref().map_or("the model".into(), |m| m.display().to_string())
        ));
    }
    let reader = DsmReader::open_as(&r.dsm, r.band, r.method.z_unit)?;
    let grid = reader.grid().clone();
    warnings.extend(check_gsd(
        &r.dsm,
        &model.classes,
        grid.pixel_size_m(),
        r.method.allow_coarse_gsd,
    )?);
    let params = r.method.params(model.classes.clone());
    let tplan = params
        .plan(grid.pixel_size_m())
        .with_context(|| format!("parameters for {}", r.dsm.display()))?;
    let cells = grid.coarsen(tplan.rule.block_px);
    let srs = spatial_ref(&grid.crs_wkt, &format!("{}: CRS", r.dsm.display()))?;
    let zones = read_zone_list(r, &srs, &grid, &mut warnings)?;
    let (x0, y0, x1, y1) = cells.bounds();
    let mut parts: Vec<Vec<Polygon>> = zones.iter().map(polygons).collect();
    parts.push(vec![Polygon::rect(x0, y0, x1, y1)]);
    let weights = ZoneWeights::new(&cells, &parts).map_err(|(z, e)| {
        let name = zones.get(z).map_or("the site", |z| z.name.as_str());
        Error::Refused(format!("zone '{name}': {e}"))
    })?;
    let site = Site {
        model,
        reference,
        grid,
        params,
        tplan,
        cells,
        zones,
        parts,
        weights,
        warnings,
    };
    Ok((site, reader))
}

/// The zones: read from --zones (into the DSM's CRS) or a --grid over it.
fn read_zone_list(
    r: &ForecastRequest,
    srs: &gdal::spatial_ref::SpatialRef,
    grid: &Grid,
    warnings: &mut Vec<String>,
) -> Result<Vec<Zone>> {
    let Some(z) = &r.zones else {
        let side = r.grid.map_or(10.0, Length::metres);
        let cell = r.method.cell.metres().max(grid.pixel_size_m());
        if !(side.is_finite() && side >= cell) {
            refuse!("--grid {side} m: give a zone side of at least one cell ({cell} m), e.g. --grid 10m");
        }
        let (x0, y0, x1, y1) = grid.bounds();
        let n = ((x1 - x0) * grid.metres_per_unit / side).ceil()
            * ((y1 - y0) * grid.metres_per_unit / side).ceil();
        if n > MAX_ZONES as f64 {
            refuse!("--grid {side} m makes {n:.0} zones over this DSM; at most {MAX_ZONES}: give a larger side");
        }
        return Ok(grid_zones(grid.bounds(), side / grid.metres_per_unit));
    };
    let (zones, notes) = read_zones(
        z,
        ReadOptions::new(srs, "--zones-crs", r.zones_crs.as_deref(), None),
    )?;
    warnings.extend(notes.warnings);
    if zones.is_empty() {
        refuse!(
            "{}: no usable zone polygon; give Polygon features, or use --grid 10m",
            z.display()
        );
    }
    if zones.len() > MAX_ZONES {
        refuse!(
            "{}: {} zones; a forecast takes at most {MAX_ZONES}: merge them or forecast parts of the site",
            z.display(),
            zones.len()
        );
    }
    Ok(zones)
}
