//! When the zones or the detections miss the raster altogether: say where they lie
//! relative to it (distance, direction), and whether reading their files with x and y
//! swapped (latitude given first) would make them meet it, with the fix.

use crate::geometry::grid::Grid;
use crate::geometry::items::{Footprint, Item, Zone};
use crate::geometry::placement::{bounds_of, describe, offset, overlaps, Bounds};
use crate::io::vector::features::{read_items, read_zones, swap_fix, ReadOptions};
use crate::io::vector::spatial_ref;
use crate::survey::site::{SiteAnalysis, SiteError, Status};

use super::request::ReportRequest;
use crate::Error;

/// The analysis's refusal, with where the inputs lie and, when it would help, the
/// axes-swapped fix; other errors as they are.
pub(super) fn explain(
    e: SiteError,
    req: &ReportRequest,
    grid: &Grid,
    zones: &[Zone],
    detections: &[Item],
) -> Error {
    let raster = grid.bounds();
    let (what, bounds, swapped_meets, file, flag) = match &e {
        SiteError::NoZoneOverlaps(_) => (
            "the zones",
            bounds_of(zones.iter().flat_map(|z| {
                z.polygons
                    .iter()
                    .flat_map(|p| p.iter().flat_map(|r| r.iter().copied()))
            })),
            req.zones_file()
                .is_some_and(|z| swapped_meets(req, grid, raster, Input::Zones(z))),
            req.zones_file(),
            "--zones-crs",
        ),
        SiteError::AllOutside(_) => (
            "the detections",
            bounds_of(detections.iter().flat_map(|d| corners(&d.footprint))),
            req.detections_file()
                .is_some_and(|d| swapped_meets(req, grid, raster, Input::Items(d))),
            req.detections_file(),
            "--detections-crs",
        ),
        SiteError::Zone { .. } | SiteError::Remaining(_) => return Error::Refused(e.to_string()),
    };
    let place = match bounds.and_then(|b| offset(raster, b, grid.metres_per_unit)) {
        Some(o) => format!("{}.", describe(what, &o)),
        None => format!("{what} lie within the raster's extent, but only on its nodata cells."),
    };
    let fix = match (swapped_meets, file) {
        (true, Some(f)) => format!(
            " Read with x and y swapped they would meet it: {} gives latitude before longitude (GeoJSON and CSV give longitude first). Swap them ({}) and run again",
            f.display(),
            swap_fix(f)
        ),
        _ => format!(
            " Check their CRS ({flag}, or --vector-crs for every input, when the file declares none) and that they belong to this site"
        ),
    };
    Error::Refused(format!("{}: {place}{fix}", first_clause(&e)))
}

/// The refusal's first sentence, without its generic hint.
fn first_clause(e: &SiteError) -> String {
    let text = e.to_string();
    text.split(": check").next().unwrap_or(&text).to_string()
}

/// A footprint's bounding-box corners (its point twice, for a point).
fn corners(f: &Footprint) -> [(f64, f64); 2] {
    let (xmin, ymin, xmax, ymax) = f.bbox();
    [(xmin, ymin), (xmax, ymax)]
}

/// A vector input to read again.
enum Input<'a> {
    Zones(&'a std::path::Path),
    Items(&'a std::path::Path),
}

/// Whether the input, read again with every position's x and y swapped, overlaps
/// `raster`. Reading errors (swapped positions that are no longitude/latitude) say no.
fn swapped_meets(req: &ReportRequest, grid: &Grid, raster: Bounds, input: Input) -> bool {
    let Ok(srs) = spatial_ref(&grid.crs_wkt, "raster CRS") else {
        return false;
    };
    let vector_crs = req.input_crs.vector.as_deref();
    let points: Option<Vec<(f64, f64)>> = match input {
        Input::Zones(z) => {
            let opts = ReadOptions::new(
                &srs,
                "--zones-crs",
                req.input_crs.zones.as_deref(),
                vector_crs,
            )
            .with_axes_swapped();
            read_zones(z, opts).ok().map(|(zones, _)| {
                zones
                    .iter()
                    .flat_map(|z| z.polygons.iter().flatten().flatten().copied())
                    .collect()
            })
        }
        Input::Items(d) => {
            let opts = ReadOptions::new(
                &srs,
                "--detections-crs",
                req.input_crs.detections.as_deref(),
                vector_crs,
            )
            .with_axes_swapped();
            read_items(d, opts)
                .ok()
                .map(|(items, _)| items.iter().flat_map(|i| corners(&i.footprint)).collect())
        }
    };
    points
        .and_then(bounds_of)
        .is_some_and(|b| overlaps(raster, b))
}

/// Where the zones left out and the detections outside the raster lie, for the
/// warnings that count them: ` (they lie 120 m north of the raster …)`, or nothing when
/// they touch its extent (outside only its data).
pub(super) fn where_outside(
    analysis: &SiteAnalysis,
    zones: &[Zone],
    grid: &Grid,
) -> (String, String) {
    let note = |what: &str, b: Option<Bounds>| {
        b.and_then(|b| offset(grid.bounds(), b, grid.metres_per_unit))
            .map_or_else(String::new, |o| format!(" ({})", describe(what, &o)))
    };
    let left_out = zones
        .iter()
        .filter(|z| analysis.zones_outside.contains(&z.name))
        .flat_map(|z| {
            z.polygons
                .iter()
                .flat_map(|p| p.iter().flat_map(|r| r.iter().copied()))
        });
    let outside = analysis
        .detections
        .iter()
        .filter(|d| d.status == Status::OutsideRaster)
        .flat_map(|d| corners(&d.item.footprint));
    (
        note("they", bounds_of(left_out)),
        note("they", bounds_of(outside)),
    )
}
