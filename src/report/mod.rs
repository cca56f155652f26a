//! The evidence report: map, plots and the HTML page, plus machine-readable outputs.
//!
//! Rendering: figures arrive computed; nothing here reads input files, except [`mod@run`],
//! which makes a whole report from its input files into a folder ([`run()`]).

pub mod field_page;
pub mod forecast_page;
pub mod frame;
pub mod geojson;
pub mod html;
pub mod image;
pub mod map;
pub mod ortho;
pub mod page;
pub mod plots;
pub mod programme_map;
pub mod programme_page;
pub mod run;
pub mod summary;
pub mod svg;
pub mod zone_csv;

pub use run::{run, ReportRequest};
