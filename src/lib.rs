//! # clearsight
//!
//! What a UAV mine detector could not see. From a photogrammetric Digital Surface Model
//! (DSM) clearsight maps how well the ground could be seen, and from a detector's boxes
//! it estimates how many mines were probably missed, following Baur, Dewey, Steinberg &
//! Nitsche (2024), *Modeling the Effect of Vegetation Coverage on UAV-Based Object
//! Detection*, Remote Sensing 16(12):2046.
//!
//! The pipeline:
//! 1. [`terrain`]: `veg = DSM − Gaussian(DSM, σ)`; per cell the 99th percentile of `veg`
//!    (Hv) and the share of pixels above the object height (Fcover); detectability =
//!    Recall(Fcover) through the detector's [`model::RecallCurve`].
//! 2. [`io`]: the only code that touches files, by concern (rasters, vector files, the
//!    GeoPackage, evidence, programmes' site folders).
//! 3. [`survey`]: per zone, the area-weighted detectability D̄ and Table 1 statistics,
//!    and what probably remains there (expected, 95 % interval, P(at least one)), found
//!    items weighed by how well the ground could be seen through a field calibration,
//!    which ranks the zones for clearance; Horvitz–Thompson, per-area figures and the
//!    one-sided bound as diagnostics; with ground truth, detection matching, field
//!    recall against prediction and calibration (paper §3.2, §4.5); [`field`] fits the
//!    calibration from QA sites.
//! 4. [`sim`]: a deterministic synthetic survey site for tests and demonstrations.
//! 5. [`calibrate`]: a detector's own recall curve: synthetic grass occlusion over
//!    images of the object (§2.2) and the sigmoid fitted to detection outcomes (§3.1).
//!
//! The command-line tool `clearsight` wraps these; see the README.
//!
//! # Examples
//!
//! Detectability of an in-memory DSM: a metre square at 1 cm per pixel, its left half
//! bare ground, its right half grass 15 cm tall, read as 0.5 m cells. The bands are Hv,
//! then each class's Fcover and detectability (PFM-1, 2 cm tall, first).
//!
//! ```
//! use clearsight::terrain::{run, ArraySink, ArraySource, DetectabilityParams};
//! use ndarray::Array2;
//!
//! let dsm = Array2::from_shape_fn((100, 100), |(y, x)| {
//!     let ground = 200.0 + 0.0005 * y as f32;
//!     let grass = x >= 50 && (x * 7 + y * 3) % 4 != 0;
//!     if grass { ground + 0.15 } else { ground }
//! });
//! let plan = DetectabilityParams::default().plan(0.01)?;
//! let mut cells = ArraySink::default();
//! run(&mut ArraySource(dsm), &mut cells, &plan, 64, &mut |_, _| {})?;
//! let (hv, fcover, detectability) = (&cells.bands[0], &cells.bands[1], &cells.bands[2]);
//! assert_eq!(detectability.dim(), (2, 2));
//! // Bare ground is seen; a PFM-1 under the grass (three pixels in four above 2 cm)
//! // hardly ever is.
//! assert!(hv[[0, 0]] < 0.01 && hv[[0, 1]] > 0.05);
//! assert!(fcover[[0, 0]] == 0.0 && fcover[[0, 1]] > 70.0);
//! assert!(detectability[[0, 0]] > 0.9 && detectability[[0, 1]] < 0.1);
//! # Ok::<(), clearsight::Error>(())
//! ```
//!
//! What probably remains in four zones of 100 m² from what was found in each and how well
//! each could be seen (mean detectability): nothing found under dense cover is not
//! nothing there ([`survey::remaining`]).
//!
//! ```
//! use clearsight::survey::remaining::{remaining, Finds, Hyper, Hyperprior, ZoneEvidence};
//!
//! let zone = |p: f64, found: u64| ZoneEvidence {
//!     area_m2: 100.0,
//!     detectability: vec![p],
//!     finds: Finds::count(found),
//! };
//! let site = [zone(0.10, 0), zone(0.99, 1), zone(0.99, 0), zone(0.60, 2)];
//! let r = remaining(&site, &Hyper::EmpiricalBayes(Hyperprior::default())).unwrap();
//! let dense = r.zones[0].expected.unwrap();
//! let bare_empty = r.zones[2].expected.unwrap();
//! assert!(dense > bare_empty && dense > 0.1);
//! // At least one item remaining is never likelier than the items expected.
//! assert!(r.zones.iter().all(|z| z.p_any.unwrap() <= z.expected.unwrap()));
//! ```
//!
//! A report from detections and zones in memory, on a detectability map of 0.5 m cells
//! whose west half was seen well and whose east half hardly at all, into a folder:
//! report.html, summary.json, GeoJSON and GeoPackage layers and a manifest
//! ([`report::run()`]).
//!
//! ```
//! use clearsight::geometry::grid::Grid;
//! use clearsight::geometry::items::{Footprint, Item, Zone};
//! use clearsight::io::raster::{GeoTiffWriter, RasterSpec};
//! use clearsight::report::run::{DetectionSource, MapSource, Silent, ZoneSource};
//! use clearsight::report::{run, ReportRequest};
//! use ndarray::Array2;
//!
//! clearsight::io::init_gdal();
//! let dir = tempfile::tempdir()?;
//! let (x0, y0) = (500_000.0, 5_600_020.0);
//! let utm36n = gdal::spatial_ref::SpatialRef::from_epsg(32636)?.to_wkt()?;
//! let grid = Grid::new(40, 40, [x0, 0.5, 0.0, y0, 0.0, -0.5], utm36n);
//! let map = dir.path().join("detectability.tif");
//! let spec = RasterSpec {
//!     grid,
//!     band_names: vec!["detectability".into()],
//!     band_metadata: vec![vec![]],
//!     metadata: vec![],
//! };
//! let mut tif = GeoTiffWriter::create(&map, &spec)?;
//! let seen = Array2::from_shape_fn((40, 40), |(_, x)| if x < 20 { 0.9f32 } else { 0.05 });
//! tif.write_rows(0, 0, seen.view())?;
//! tif.finish()?;
//!
//! let found = |i: usize, x: f64, y: f64| Item {
//!     id: format!("D{i}"),
//!     class: None,
//!     score: Some(0.9),
//!     footprint: Footprint::Point { x, y },
//!     feature: i,
//! };
//! let square = |name: &str, west: f64| Zone {
//!     id: name.into(),
//!     name: name.into(),
//!     polygons: vec![vec![vec![
//!         (west, y0 - 20.0),
//!         (west + 10.0, y0 - 20.0),
//!         (west + 10.0, y0),
//!         (west, y0),
//!         (west, y0 - 20.0),
//!     ]]],
//! };
//! let detections = vec![found(1, x0 + 3.0, y0 - 5.0), found(2, x0 + 6.0, y0 - 15.0)];
//! let mut request = ReportRequest::new(
//!     DetectionSource::Items(detections),
//!     MapSource::Raster(map),
//!     dir.path().join("report"),
//! );
//! request.zones = ZoneSource::Zones(vec![square("west", x0), square("east", x0 + 10.0)]);
//! request.band = Some(1);
//! let written = run(&request, &Silent)?;
//! assert_eq!(written.zones, 2);
//! assert!(written.report().is_file());
//! assert!(written.files.contains(&"summary.json"));
//! let summary = std::fs::read_to_string(written.folder.join("summary.json"))?;
//! assert!(summary.contains("\"east\"") && summary.contains("\"west\""));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]
#![deny(unsafe_code)]

pub mod calibrate;
pub mod error;
pub mod field;
pub mod forecast;
pub mod geometry;
pub mod import;
pub mod io;
pub mod model;
pub mod programme;
pub mod progress;
pub mod report;
pub mod sim;
pub mod style;
pub mod survey;
pub mod terrain;
pub mod text;
pub mod timings;
pub mod units;

pub use error::{Error, Result};
