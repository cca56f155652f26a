//! The I/O floors of `clearsight detectability`, used by `bench/run`.
//!
//! `read_floor DSM` reads the DSM through clearsight's reader in full-width strips of
//! 256 rows on one thread. `read_floor DSM --parallel` decodes every storage block once,
//! spread over all cores (one dataset handle per thread, opened as clearsight opens its
//! readers: the georeferencing checked once, not once a thread; one buffer per thread,
//! reused), and does nothing else: the least time any reader of the file can take here.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use clearsight::io::raster::DsmReader;
use clearsight::terrain::RowSource;

fn main() -> anyhow::Result<()> {
    let mut args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    let parallel = args.iter().any(|a| a == "--parallel");
    args.retain(|a| a != "--parallel");
    let paths: Vec<PathBuf> = args.into_iter().map(PathBuf::from).collect();
    if paths.is_empty() || (!parallel && paths.len() > 1) {
        anyhow::bail!("usage: read_floor DSM | read_floor --parallel DSM [DSM …]");
    }
    clearsight::io::init_gdal();
    let (valid, sum) = if parallel {
        parallel_blocks(&paths)?
    } else {
        strips(&paths[0])?
    };
    println!(
        "{valid} valid pixels, mean {:.4}",
        sum / valid.max(1) as f64
    );
    Ok(())
}

/// Sums the valid pixels of one window.
fn tally(rows: &[f32]) -> (usize, f64) {
    rows.iter()
        .filter(|v| !v.is_nan())
        .fold((0, 0.0), |(n, s), &v| (n + 1, s + v as f64))
}

/// Full-width strips of 256 rows, in order, on this thread.
fn strips(path: &std::path::Path) -> anyhow::Result<(usize, f64)> {
    let mut reader = DsmReader::open(path, 1)?;
    let (width, height) = reader.size();
    let (mut valid, mut sum) = (0, 0.0);
    let mut buf = Vec::new();
    for lo in (0..height).step_by(256) {
        let rows = (lo, (lo + 256).min(height));
        let (n, s) = tally(read(&mut reader, rows, (0, width), &mut buf)?);
        valid += n;
        sum += s;
    }
    Ok((valid, sum))
}

/// Every storage block of every file once, taken in turn by one thread per core.
fn parallel_blocks(paths: &[PathBuf]) -> anyhow::Result<(usize, f64)> {
    // Per file: its size and read window. Windows are the storage block, or 512 px when
    // the format reports smaller blocks (a VRT reports 128 px whatever its sources'
    // tiles): each source tile is then decoded once, not once per small block.
    let mut layout = vec![];
    let mut first = vec![];
    for p in paths {
        let r = DsmReader::open(p, 1)?;
        let (width, height) = r.size();
        let (bw, bh) = r.block_size();
        let (bw, bh) = (bw.max(512).min(width), bh.max(512).min(height));
        layout.push((
            width,
            height,
            bw,
            bh,
            width.div_ceil(bw),
            height.div_ceil(bh),
        ));
        first.push(r);
    }
    let total: usize = layout.iter().map(|l| l.4 * l.5).sum();
    let next = AtomicUsize::new(0);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    // One handle per thread and file, opened here as clearsight opens its readers: the
    // georeferencing checked once, not once a thread.
    let mut handles = vec![];
    for _ in 0..threads {
        let readers: Vec<DsmReader> = first
            .iter()
            .map(DsmReader::reopened)
            .collect::<clearsight::error::Result<_>>()?;
        handles.push(readers);
    }
    let results: Vec<anyhow::Result<(usize, f64)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = handles
            .into_iter()
            .map(|mut readers| {
                let next = &next;
                let layout = &layout;
                scope.spawn(move || -> anyhow::Result<(usize, f64)> {
                    let (mut valid, mut sum) = (0, 0.0);
                    let mut buf = Vec::new();
                    loop {
                        let mut i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= total {
                            return Ok((valid, sum));
                        }
                        let mut f = 0;
                        while i >= layout[f].4 * layout[f].5 {
                            i -= layout[f].4 * layout[f].5;
                            f += 1;
                        }
                        let (width, height, bw, bh, nx, _) = layout[f];
                        let (bx, by) = (i % nx, i / nx);
                        let rows = (by * bh, ((by + 1) * bh).min(height));
                        let cols = (bx * bw, ((bx + 1) * bw).min(width));
                        let (n, s) = tally(read(&mut readers[f], rows, cols, &mut buf)?);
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

/// A window read as clearsight reads it, straight into `buf` (memory reused from one
/// window to the next, as clearsight reuses its own).
fn read<'a>(
    reader: &mut DsmReader,
    rows: (usize, usize),
    cols: (usize, usize),
    buf: &'a mut Vec<f32>,
) -> anyhow::Result<&'a [f32]> {
    buf.resize((rows.1 - rows.0) * (cols.1 - cols.0), f32::NAN);
    reader.read_window_into(rows, cols, buf)?;
    Ok(buf)
}
