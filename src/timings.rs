//! Thread time spent in each stage of a detectability run, summed over threads, for
//! `clearsight detectability --timings` and the benchmark.
//!
//! Thread time is the CPU time of the thread that ran the stage
//! (`CLOCK_THREAD_CPUTIME_ID`), so a thread waiting for a core, as readers and workers
//! do when there are more of them than cores, adds nothing. The counters are
//! process-wide and always on: a stage is timed once per task (a read, a block's filter
//! pass, a cell), never per pixel, so the clock costs nothing measurable.

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// A stage of the pipeline.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// GDAL reading and decoding the DSM, and turning it into metres with NaN for nodata.
    Decode,
    /// The high-pass along rows: the Gaussian's horizontal pass (on the coarse grid, the
    /// box sums and the pass along coarse rows).
    BlurRows,
    /// The high-pass down columns: the vertical pass and `DSM − blur` (on the coarse
    /// grid, the pass down coarse columns and the interpolation back to pixels).
    BlurColumns,
    /// Hv: the quantile of each cell.
    Quantile,
    /// Fcover: the counts above each object height, and detectability.
    Cover,
    /// Handing results to the output rasters (GDAL encoding and writing them).
    Write,
    /// SHA-256 of the inputs and outputs for the manifest.
    Hash,
}

impl Stage {
    /// Every stage, in pipeline order.
    pub const ALL: [Stage; 7] = [
        Stage::Decode,
        Stage::BlurRows,
        Stage::BlurColumns,
        Stage::Quantile,
        Stage::Cover,
        Stage::Write,
        Stage::Hash,
    ];

    /// The stage's name, lowercase.
    pub fn name(self) -> &'static str {
        match self {
            Stage::Decode => "decode",
            Stage::BlurRows => "blur rows",
            Stage::BlurColumns => "blur columns",
            Stage::Quantile => "quantile",
            Stage::Cover => "cover counts",
            Stage::Write => "write",
            Stage::Hash => "hash",
        }
    }
}

static NANOS: [AtomicU64; 7] = [const { AtomicU64::new(0) }; 7];

/// Runs `f`, adding the CPU time the calling thread spent in it to `stage`.
pub fn time<T>(stage: Stage, f: impl FnOnce() -> T) -> T {
    let t = thread_cpu();
    let out = f();
    add(stage, thread_cpu().saturating_sub(t));
    out
}

/// CPU time of the calling thread so far (zero where the clock cannot be read).
fn thread_cpu() -> Duration {
    use nix::time::{clock_gettime, ClockId};
    clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).map_or(Duration::ZERO, Duration::from)
}

/// Adds `d` to `stage`.
pub fn add(stage: Stage, d: Duration) {
    let nanos = u64::try_from(d.as_nanos()).unwrap_or(u64::MAX);
    NANOS[stage as usize].fetch_add(nanos, Ordering::Relaxed);
}

/// The thread time of every stage so far.
pub fn totals() -> Vec<(Stage, Duration)> {
    Stage::ALL
        .iter()
        .map(|&s| {
            (
                s,
                Duration::from_nanos(NANOS[s as usize].load(Ordering::Relaxed)),
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Spins for `wall` of wall-clock time, returning the thread CPU time it took.
    fn spin(wall: Duration) -> Duration {
        let (t0, c0) = (std::time::Instant::now(), thread_cpu());
        let mut x = 0u64;
        while t0.elapsed() < wall {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        thread_cpu() - c0
    }

    #[test]
    fn a_timed_stage_grows_by_at_least_the_cpu_time_of_its_work() {
        let before = totals()[Stage::Write as usize].1;
        // Other tests may time the same stage meanwhile: the total can only grow more.
        let worked = time(Stage::Write, || spin(Duration::from_millis(20)));
        let after = totals()[Stage::Write as usize].1;
        assert!(worked > Duration::ZERO);
        assert!(
            after - before >= worked,
            "{:?} < {worked:?}",
            after - before
        );
    }

    #[test]
    fn the_thread_clock_counts_work_and_not_waiting() {
        let t0 = std::time::Instant::now();
        let worked = spin(Duration::from_millis(20));
        // A thread's CPU time never exceeds the wall time it covers.
        assert!(worked > Duration::ZERO && worked <= t0.elapsed());
        let c0 = thread_cpu();
        std::thread::sleep(Duration::from_millis(50));
        let slept = thread_cpu() - c0;
        assert!(
            slept < Duration::from_millis(25),
            "{slept:?} of CPU while asleep"
        );
    }
}
