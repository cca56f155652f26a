//! What remains per zone, through the site's analysis: "nothing found" weighed by how
//! well the ground could be seen, the ranking on that figure, the ground outside every
//! zone, and the site as the sum of its parts, without and with a calibration.

use clearsight::field::table1;
use clearsight::geometry::grid::Grid;
use clearsight::geometry::items::{grid_zones, Footprint, Item, Zone, OUTSIDE_ZONE_ID};
use clearsight::model::{ObjectClass, RecallCurve};
use clearsight::survey::calibrated::FieldModel;
use clearsight::survey::remaining::{Hyper, RankBy, Status};
use clearsight::survey::site::{
    analyse, CalibrationSource, ClassLayer, Layers, SiteAnalysis, SiteParams,
};
use clearsight::survey::zone::EstimateParams;
use ndarray::Array2;

/// A 20 × 20 m raster of 1 m cells whose four 10 m quadrants have the given
/// detectability: [top-left, top-right, bottom-left, bottom-right].
fn quadrants(d: [f32; 4]) -> Array2<f32> {
    Array2::from_shape_fn((20, 20), |(r, c)| d[2 * (r / 10) + c / 10])
}

fn grid() -> Grid {
    Grid {
        width: 20,
        height: 20,
        geotransform: [0.0, 1.0, 0.0, 20.0, 0.0, -1.0],
        crs_wkt: String::new(),
        partial_px: None,
        metres_per_unit: 1.0,
    }
}

fn find(id: &str, x: f64, y: f64) -> Item {
    Item {
        id: id.into(),
        class: Some("PFM-1".into()),
        score: Some(0.9),
        footprint: Footprint::Point { x, y },
        feature: 1,
    }
}

fn params(calibration: CalibrationSource) -> SiteParams {
    SiteParams {
        min_score: 0.25,
        estimate: EstimateParams::default(),
        rank_by: RankBy::RemainingPerHa,
        density: Hyper::EmpiricalBayes(Default::default()),
        calibration,
    }
}

fn run(
    band: &Array2<f32>,
    finds: &[Item],
    zones: &[Zone],
    field: Option<&FieldModel>,
) -> SiteAnalysis {
    let g = grid();
    let layers = Layers {
        grid: &g,
        classes: vec![ClassLayer {
            class: ObjectClass {
                name: "PFM-1".into(),
                height_m: 0.04,
                curve: RecallCurve::PAPER,
            },
            detectability: band.view(),
            fcover: None,
        }],
        reference: 0,
        hv: None,
        hv_around: None,
        field,
    };
    let source = match field {
        Some(_) => CalibrationSource::Table1,
        None => CalibrationSource::MapAsIs,
    };
    analyse(&layers, finds, zones, &params(source)).unwrap()
}

/// Every zone's figures hang together: E ≥ P(≥ 1), the interval holds E.
fn coherent(a: &SiteAnalysis) {
    for z in a.zones.iter().chain(&a.outside).chain([&a.site]) {
        let r = z.estimate.remaining.as_ref().unwrap();
        if let (Some(e), Some(p), Some([lo, hi])) = (r.expected, r.p_any, r.interval_95) {
            assert!(e >= p, "{}: E {e} < P(≥1) {p}", z.name);
            assert!(
                lo as f64 <= e && e <= hi as f64,
                "{}: {e} outside {lo}–{hi}",
                z.name
            );
        }
    }
}

/// The four zones of the issue: dense with nothing found, bare with one find, bare with
/// none, medium with two.
fn four_zones(field: Option<&FieldModel>) -> SiteAnalysis {
    let band = quadrants([0.10, 0.99, 0.99, 0.60]);
    let finds = [
        find("1", 15.0, 15.0),
        find("2", 14.0, 4.0),
        find("3", 16.0, 6.0),
    ];
    run(
        &band,
        &finds,
        &grid_zones((0.0, 0.0, 20.0, 20.0), 10.0),
        field,
    )
}

#[test]
fn nothing_found_under_dense_cover_ranks_above_bare_ground_without_and_with_a_calibration() {
    let cal = table1::calibration("PFM-1", false).unwrap();
    let model = FieldModel::new(&cal, 2000);
    for field in [None, Some(&model)] {
        let a = four_zones(field);
        let names: Vec<&str> = a.zones.iter().map(|z| z.id.as_str()).collect();
        // The dense zone where nothing was found ranks above both bare zones, and only
        // the medium zone with two finds (about 1.3 more expected at 60 %) may rank
        // above it.
        let at = |id: &str| names.iter().position(|n| *n == id).unwrap();
        assert!(
            at("A1") <= 1 && at("A1") < at("A2") && at("A1") < at("B1"),
            "{names:?}"
        );
        let dense = a.zones[at("A1")].estimate.remaining.as_ref().unwrap();
        assert!(dense.expected.unwrap() > 0.5, "{dense:?}");
        // The bare zone where nothing was found holds least: far less than the dense one
        // in expected count and in the chance that anything remains (a quarter or more
        // under dense cover: four zones leave the share of clean ground uncertain).
        assert_eq!(names[3], "B1", "{names:?}");
        let bare = a.zones[at("B1")].estimate.remaining.as_ref().unwrap();
        assert!(bare.expected.unwrap() < dense.expected.unwrap() / 5.0);
        assert!(dense.p_any.unwrap() > 0.25, "{dense:?}");
        assert!(bare.p_any.unwrap() < dense.p_any.unwrap() / 5.0, "{bare:?}");
        coherent(&a);
        // No ground outside the zones: the site is the sum of the four.
        assert!(a.outside.is_none());
        let sum: f64 = a
            .zones
            .iter()
            .map(|z| z.estimate.remaining.as_ref().unwrap().expected.unwrap())
            .sum();
        let site = a.site.estimate.remaining.as_ref().unwrap();
        assert!((site.expected.unwrap() - sum).abs() < 1e-9 * sum.max(1.0));
    }
}

#[test]
fn a_calibration_below_the_map_leaves_more_remaining() {
    let cal = table1::calibration("PFM-1", false).unwrap();
    let model = FieldModel::new(&cal, 2000);
    let (map, calibrated) = (four_zones(None), four_zones(Some(&model)));
    let total = |a: &SiteAnalysis| {
        a.site
            .estimate
            .remaining
            .as_ref()
            .unwrap()
            .expected
            .unwrap()
    };
    // Table 1's recall runs below the map's prediction: more was missed.
    assert!(
        total(&calibrated) > total(&map),
        "{} ≤ {}",
        total(&calibrated),
        total(&map)
    );
    assert_eq!(calibrated.remaining_model.detectability, "calibrated");
    assert_eq!(map.remaining_model.detectability, "map");
}

#[test]
fn a_zone_not_imaged_ranks_first_without_and_with_a_calibration() {
    let cal = table1::calibration("PFM-1", false).unwrap();
    let model = FieldModel::new(&cal, 2000);
    // Top-left quadrant a nodata hole.
    let band = quadrants([f32::NAN, 0.99, 0.30, 0.60]);
    let finds = [find("1", 15.0, 15.0), find("2", 14.0, 4.0)];
    for field in [None, Some(&model)] {
        let a = run(
            &band,
            &finds,
            &grid_zones((0.0, 0.0, 20.0, 20.0), 10.0),
            field,
        );
        let first = &a.zones[0];
        assert_eq!(first.id, "A1");
        let r = first.estimate.remaining.as_ref().unwrap();
        assert_eq!(r.status, Status::NotImaged);
        assert_eq!((r.expected, r.interval_95, r.p_any), (None, None, None));
        // No finite total for the site either.
        assert_eq!(a.site.estimate.remaining.as_ref().unwrap().expected, None);
        coherent(&a);
    }
}

#[test]
fn the_ground_outside_every_zone_is_a_row_and_part_of_the_site() {
    let band = quadrants([0.5, 0.9, 0.7, 0.3]);
    // Zones over the top half only; two finds in the bottom half, one in a zone.
    let zones: Vec<Zone> = grid_zones((0.0, 10.0, 20.0, 20.0), 10.0);
    let finds = [
        find("1", 5.0, 5.0),
        find("2", 15.0, 3.0),
        find("3", 5.0, 15.0),
    ];
    let a = run(&band, &finds, &zones, None);
    let out = a.outside.as_ref().expect("ground outside the zones");
    assert_eq!(out.id, OUTSIDE_ZONE_ID);
    assert!((out.estimate.area_m2 - 200.0).abs() < 1e-9);
    assert_eq!(out.estimate.n_found, 2);
    // Its D̄ is the bottom half's: (0.7 + 0.3) / 2.
    let d = (0.7f32 as f64 + 0.3f32 as f64) / 2.0;
    assert!((out.estimate.mean_detectability.unwrap() - d).abs() < 1e-9);
    let part = |z: &clearsight::survey::site::ZoneResult| {
        z.estimate.remaining.as_ref().unwrap().expected.unwrap()
    };
    let sum: f64 = a.zones.iter().map(part).sum::<f64>() + part(out);
    let site = a.site.estimate.remaining.as_ref().unwrap();
    assert!((site.expected.unwrap() - sum).abs() < 1e-9 * sum);
    assert!((site.area_m2 - 400.0).abs() < 1e-9);
    coherent(&a);
}
