//! A programme of many sites: every site's zones ranked together by the items they
//! probably still hold per hectare, and field recall pooled over every site with truth.
//! The ranking and pooling are pure: the figures come in as each report wrote them ([`zones::ZoneFigures`] from a
//! zone's GeoJSON properties, [`pool::SiteItems`] from its QA), and the reading of
//! report folders lives in [`crate::io::sites::site_folder`]. [`batch`] runs every
//! site's report from one site list; [`run`] makes a programme from report folders
//! ([`contents`] holds what it shows, [`density`] the density of items pooled over its sites, [`outputs`] the files it stages, [`page`] its page).

pub mod batch;
pub mod contents;
pub mod density;
pub mod outputs;
pub mod page;
pub mod pool;
pub mod request;
pub mod run;
pub mod zones;
