//! The evidence report: map, plots and the HTML page, plus machine-readable outputs.
//!
//! Rendering only: figures arrive computed; nothing here reads input files.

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
pub mod summary;
pub mod svg;
pub mod zone_csv;
