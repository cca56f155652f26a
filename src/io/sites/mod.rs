//! What a programme, a batch or a field calibration reads and runs: a finished report
//! folder ([`site_folder`]) or one read as field truth ([`field_bundle`]), a batch's site
//! list ([`sites_csv`]) and its child processes ([`child_runs`]), and aggregated field
//! results ([`field_table`]).

pub mod child_runs;
pub mod field_bundle;
pub mod field_table;
pub mod site_folder;
pub mod sites_csv;
