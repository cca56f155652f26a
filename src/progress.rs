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

/// Runs `work` as one stage of `total` units of `what`, for work that counts its units
/// on many threads: `work` gets a tick to call once per unit done (from any thread),
/// and the ticks reach `progress` on this thread, which [`Progress`] needs. The stage is
/// finished when `work` returns; a panic in `work` goes on in the caller.
pub fn counted<T, F>(progress: &mut dyn Progress, what: &str, total: u64, work: F) -> T
where
    T: Send,
    F: FnOnce(&(dyn Fn() + Sync)) -> T + Send,
{
    progress.start(what, total);
    let (tick, ticks) = std::sync::mpsc::channel::<()>();
    let outcome = std::thread::scope(|scope| {
        let worker = scope.spawn(move || {
            let tick = move || {
                let _ = tick.send(());
            };
            work(&tick)
        });
        let mut done = 0;
        for () in ticks {
            done += 1;
            progress.set(done);
        }
        worker.join()
    });
    progress.finish();
    outcome.unwrap_or_else(|panic| std::panic::resume_unwind(panic))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Records what a run reports.
    #[derive(Default)]
    struct Log(Vec<String>);

    impl Progress for Log {
        fn start(&mut self, what: &str, total: u64) {
            self.0.push(format!("start {what} {total}"));
        }
        fn set(&mut self, done: u64) {
            self.0.push(format!("set {done}"));
        }
        fn finish(&mut self) {
            self.0.push("finish".into());
        }
        fn note(&mut self, text: &str) {
            self.0.push(text.into());
        }
    }

    #[test]
    fn ticks_from_many_threads_count_up_to_the_total_in_order() {
        use rayon::prelude::*;
        let mut log = Log::default();
        let sum = counted(&mut log, "items", 50, |tick| {
            (0..50u64)
                .into_par_iter()
                .map(|i| {
                    tick();
                    i
                })
                .sum::<u64>()
        });
        assert_eq!(sum, 1225);
        let mut want = vec!["start items 50".to_string()];
        want.extend((1..=50).map(|i| format!("set {i}")));
        want.push("finish".into());
        assert_eq!(log.0, want);
    }
}
