//! The geometry the reporter works in: rasters' georeferencing ([`grid`]), the items
//! and zones read from vector files ([`items`]), zone polygons' validity ([`validity`]),
//! point-in-polygon over edge indexes ([`ring_index`]), the spatial join of items to
//! zones through an R-tree ([`join`]), where inputs lie when they miss the raster
//! ([`placement`]) and the UTM zone of a place ([`utm`]). Pure: no file is opened here.

pub mod grid;
pub mod items;
pub mod join;
pub mod placement;
pub mod ring_index;
pub mod utm;
pub mod validity;
