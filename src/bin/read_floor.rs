//! The I/O floors of `clearsight detectability`, used by `bench/run`.
//!
//! `read_floor DSM` reads the DSM through clearsight's reader in full-width strips of
//! 256 rows on one thread. `read_floor DSM --parallel` decodes every storage block once,
//! spread over all cores (one dataset handle per thread), and does nothing else: the
//! least time any reader of the file can take here.

use std::sync::atomic::{AtomicUsize, Ordering};

use clearsight::io::raster::DsmReader;
use clearsight::terrain::RowSource;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args_os().skip(1);
    let path = args
        .next()
        .ok_or_else(|| anyhow::anyhow!("usage: read_floor DSM [--parallel]"))?;
    let parallel = args.next().is_some_and(|a| a == "--parallel");
    let path = std::path::Path::new(&path);
    clearsight::io::init_gdal();
    let (valid, sum) = if parallel {
        parallel_blocks(path)?
    } else {
        strips(path)?
    };
    println!(
        "{valid} valid pixels, mean {:.4}",
        sum / valid.max(1) as f64
    );
    Ok(())
}

/// Sums the valid pixels of one window.
fn tally(rows: &ndarray::Array2<f32>) -> (usize, f64) {
    rows.iter()
        .filter(|v| !v.is_nan())
        .fold((0, 0.0), |(n, s), &v| (n + 1, s + v as f64))
}

/// Full-width strips of 256 rows, in order, on this thread.
fn strips(path: &std::path::Path) -> anyhow::Result<(usize, f64)> {
    let mut reader = DsmReader::open(path, 1)?;
    let (width, height) = reader.size();
    let (mut valid, mut sum) = (0, 0.0);
    for lo in (0..height).step_by(256) {
        let (n, s) = tally(&reader.read_window((lo, (lo + 256).min(height)), (0, width))?);
        valid += n;
        sum += s;
    }
    Ok((valid, sum))
}

/// Every storage block once, taken in turn by one thread per core.
fn parallel_blocks(path: &std::path::Path) -> anyhow::Result<(usize, f64)> {
    let first = DsmReader::open(path, 1)?;
    let (width, height) = first.size();
    let (bw, bh) = first.block_size();
    let (nx, ny) = (width.div_ceil(bw), height.div_ceil(bh));
    let next = AtomicUsize::new(0);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let results: Vec<anyhow::Result<(usize, f64)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| -> anyhow::Result<(usize, f64)> {
                    let mut reader = DsmReader::open(path, 1)?;
                    let (mut valid, mut sum) = (0, 0.0);
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= nx * ny {
                            return Ok((valid, sum));
                        }
                        let (bx, by) = (i % nx, i / nx);
                        let rows = (by * bh, ((by + 1) * bh).min(height));
                        let cols = (bx * bw, ((bx + 1) * bw).min(width));
                        let (n, s) = tally(&reader.read_window(rows, cols)?);
                        valid += n;
                        sum += s;
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a reader thread panicked"))
            .collect()
    });
    results.into_iter().try_fold((0, 0.0), |(n, s), r| {
        let (a, b) = r?;
        Ok((n + a, s + b))
    })
}
