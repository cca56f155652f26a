//! What a programme view is asked for: the typed request [`ProgrammeRequest`] that
//! [`super::run::run`] carries out.

use std::path::PathBuf;

/// What a programme is asked for, as the command line gives it.
#[derive(Debug, Clone)]
pub struct ProgrammeRequest {
    /// Report folders, or folders holding them (a batch's output).
    pub dirs: Vec<PathBuf>,
    /// The output folder.
    pub output: PathBuf,
    /// The programme's name, for the page.
    pub title: String,
    /// Pool sites whose reports used different recall models.
    pub allow_mixed_models: bool,
    /// Leave out folders that fail verification or cannot be read.
    pub exclude_failing: bool,
    /// Items per rolling window in the pooled field recall.
    pub window: usize,
    /// Zones listed on the page.
    pub zones_listed: usize,
    /// The key the bundle will be signed with (adds manifest.json.minisig).
    pub sign_key: Option<PathBuf>,
    /// Replace outputs that exist.
    pub force: bool,
}
