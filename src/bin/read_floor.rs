//! The I/O floors of `clearsight detectability`, used by `bench/run`.
//!
//! `read_floor DSM` reads the DSM through clearsight's reader in full-width strips of
//! about 256 rows (whole storage blocks) on one thread. `read_floor DSM --parallel` decodes every storage block once,
//! spread over all cores (one dataset handle per thread, opened as clearsight opens its
//! readers: the georeferencing checked once, not once a thread; one buffer per thread,
//! reused), and does nothing else: the least time any reader of the file can take here.

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use clearsight::io::raster::DsmReader;
use clearsight::terrain::prefetch::bounds;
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

/// Full-width strips of about 256 rows, in order, on this thread; each strip whole
/// storage blocks (a VRT mosaic's are its tiles' blocks, wherever they lie), so that
/// no block is decoded twice.
fn strips(path: &std::path::Path) -> anyhow::Result<(usize, f64)> {
    let mut reader = DsmReader::open(path, 1)?;
    let (width, height) = reader.size();
    let (mut valid, mut sum) = (0, 0.0);
    let mut buf = Vec::new();
    for rows in bounds(&reader.row_starts(), 256, height).windows(2) {
        let (n, s) = tally(read(&mut reader, (rows[0], rows[1]), (0, width), &mut buf)?);
        valid += n;
        sum += s;
    }
    Ok((valid, sum))
}

/// Every storage block of every file once, taken in turn by one thread per core.
fn parallel_blocks(paths: &[PathBuf]) -> anyhow::Result<(usize, f64)> {
    // Per file: where its reads begin and end, down and across. Reads are whole
    // storage blocks of at least 512 px (a VRT reports 128 px blocks whatever its
    // sources' tiles; a mosaic's reads are its tiles' blocks): each block is decoded
    // once, not once per small block.
    let mut layout = vec![];
    let mut first = vec![];
    for p in paths {
        let r = DsmReader::open(p, 1)?;
        let (width, height) = r.size();
        let rows = bounds(&r.row_starts(), 512, height);
        let cols = bounds(&r.col_starts(), 512, width);
        layout.push((rows, cols));
        first.push(r);
    }
    let windows = |l: &(Vec<usize>, Vec<usize>)| (l.0.len() - 1) * (l.1.len() - 1);
    let total: usize = layout.iter().map(windows).sum();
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
                        while i >= windows(&layout[f]) {
                            i -= windows(&layout[f]);
                            f += 1;
                        }
                        let (rb, cb) = &layout[f];
                        let (bx, by) = (i % (cb.len() - 1), i / (cb.len() - 1));
                        let rows = (rb[by], rb[by + 1]);
                        let cols = (cb[bx], cb[bx + 1]);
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
