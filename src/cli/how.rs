//! How a writing command runs: the options every one of them shares.

/// Options every writing command shares.
#[derive(Debug, Clone, Copy)]
pub struct How {
    /// No progress output.
    pub quiet: bool,
    /// Replace existing outputs.
    pub force: bool,
}
