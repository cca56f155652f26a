//! How a long run tells its caller what it is doing without printing anything: the
//! library calls a [`Progress`]; the command line shows a bar and notes on stderr, a
//! program may show them its own way or not at all ([`Silent`]).

/// Receives a run's progress and its notes for the person running it.
pub trait Progress {
    /// A stage of `total` units of `what` begins (e.g. 40 "DSM tiles").
    fn start(&mut self, what: &str, total: u64);
    /// `done` units of the current stage are done.
    fn set(&mut self, done: u64);
    /// The current stage is over.
    fn finish(&mut self);
    /// A note for the person running it: what the run noticed or does next. Warnings
    /// that the outputs record are returned with the outputs instead.
    fn note(&mut self, text: &str);
}

/// Progress that goes nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct Silent;

impl Progress for Silent {
    fn start(&mut self, _: &str, _: u64) {}
    fn set(&mut self, _: u64) {}
    fn finish(&mut self) {}
    fn note(&mut self, _: &str) {}
}
