//! When and where to fly: detectability forecasts as vegetation grows (paper §5).
//!
//! A growth rate turns each future date into a threshold on today's vegetation height
//! ([`growth`]), so one pass over the DSM gives every date's foliar cover ([`counts`],
//! [`plan`]). Zone means stream in as the cells do ([`zones`]). Two surveys of one site
//! measure the rate per zone ([`rates`]) once their misregistration is checked
//! ([`registration`]). [`run`] is the whole command: a DSM (or two) and zones in,
//! forecast.tif, summary.json, zones.geojson and forecast.html staged out ([`outputs`],
//! [`page`]).

pub mod counts;
pub mod growth;
pub mod outputs;
pub mod page;
pub mod plan;
pub mod rates;
pub mod registration;
pub mod request;
pub mod results;
pub mod run;
pub mod sink;
pub mod two_dates;
pub mod zones;
