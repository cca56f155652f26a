//! The fast path over a whole raster: vertical strips of whole cells, one after the
//! other, each walked down in the recursive filter's blocks of rows.
//!
//! A strip reads each DSM row of its columns (plus the horizontal halo) once and filters
//! it horizontally once; the rows a block shares with the next (its halo of `2W` rows)
//! are kept, not read again. The rows come from [`super::prefetch`]: one reader thread
//! per rayon worker decodes its own part of the strip's columns (whole storage blocks,
//! about 512 columns), in batches of whole block rows (about 512 rows), ahead of the
//! filters, so that each storage block is decoded once per strip. Where the blocks
//! begin is the source's to say ([`RowSource::row_starts`]): a GeoTIFF's are a regular
//! grid, a VRT mosaic's are its tiles' blocks wherever the tiles lie. The horizontal pass, the
//! vertical pass and the cell statistics run in parallel on rayon's workers, and
//! finished blocks wait in a bounded channel for the caller's thread. Strips are as
//! wide as a memory budget allows (whole restart periods of the filter across), so
//! that the storage blocks under their side halos, which both neighbours decode, are
//! few; the memory held is one strip's block of rows with its halos and the batches
//! read ahead, whatever the raster's size. A source that cannot be reopened is read on
//! the strip's thread instead.
//!
//! Every pixel is computed by the same operations as [`super::fast_gaussian::highpass_tile`]
//! on the whole raster at the raster's [`super::reference::reference_elevation`], so any
//! strip width gives bit-identical results.
//!
//! # Runtime
//! Per pixel, the filter's constant cost times `(1 + W/p)` across and `(1 + W/P)` down
//! for restart periods of `p` columns and `P` rows and warm-up `W`; each storage block
//! is decoded once, or twice under a side halo of strips `t` wide (about `1 + 2b/t`
//! times for blocks `b` wide).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Mutex};

use ndarray::{s, Array2, ArrayView2};
use rayon::prelude::*;

use super::chunked::RowsByChunk;
use super::coarse_gaussian::{self, Scratch};
use super::fast_gaussian::{horizontal, ones_response, vertical, FastGaussian};
use super::prefetch::{self, Batches, Schedule};
use super::tile::{summarise, summarise_view, Tile, TileResult};
use super::window::DsmWindow;
use super::{CellSink, FastFilter, Plan, RowSource, RunStats};
use crate::error::Result;
use crate::timings::{time, Stage};

/// Rows per read, at least (rounded up to the source's blocks): the usual tile height
/// of survey DSMs.
const MIN_TASK_ROWS: usize = 512;

/// Columns per part of a read, at least (rounded up to the source's blocks): the usual
/// tile width of survey DSMs (a VRT of 512² tiles reports 128² blocks).
const MIN_PART_COLS: usize = 512;

/// Rows per task of the horizontal pass.
const HORIZONTAL_TASK_ROWS: usize = 64;

/// One strip's rows `lo..hi` of the DSM and of the horizontal pass.
struct StripRows {
    /// First raster row held.
    lo: usize,
    /// Input columns (the strip with its halo).
    span: (usize, usize),
    /// Output columns.
    cols: (usize, usize),
    /// DSM, `rows × span width`, NaN for nodata.
    dsm: Vec<f32>,
    /// Horizontal pass of the values and of the nodata indicator, by column chunk (the
    /// recursive filter only).
    h: RowsByChunk,
    /// Working memory of the coarse-grid filter.
    coarse: Scratch,
    /// A block's vegetation height done with, whose memory the next block's takes.
    spare: Vec<f32>,
}

/// The allocations of a [`StripRows`], kept for the next strip so that memory stays
/// flat however many strips a raster has.
#[derive(Default)]
struct Buffers {
    dsm: Vec<f32>,
    h: RowsByChunk,
    coarse: Scratch,
    spare: Vec<f32>,
}

impl StripRows {
    /// An empty strip in `buffers`, with room for `max_rows` rows, and for their
    /// horizontal pass when `recursive`.
    fn new(
        mut b: Buffers,
        span: (usize, usize),
        cols: (usize, usize),
        max_rows: usize,
        recursive: bool,
    ) -> Self {
        b.dsm.clear();
        super::pages::reserve(&mut b.dsm, max_rows * (span.1 - span.0));
        b.h.reset(if recursive { max_rows } else { 0 }, cols.1 - cols.0);
        StripRows {
            lo: 0,
            span,
            cols,
            dsm: b.dsm,
            h: b.h,
            coarse: b.coarse,
            spare: b.spare,
        }
    }

    /// Gives the allocations back.
    fn into_buffers(self) -> Buffers {
        Buffers {
            dsm: self.dsm,
            h: self.h,
            coarse: self.coarse,
            spare: self.spare,
        }
    }

    /// Rows held: `lo..lo + rows`.
    fn rows(&self) -> usize {
        self.dsm.len() / self.sw().max(1)
    }

    fn sw(&self) -> usize {
        self.span.1 - self.span.0
    }

    /// Drops the rows above `lo` (all of them when `lo` is outside what is held).
    fn keep_from(&mut self, lo: usize) {
        if lo < self.lo || lo > self.lo + self.rows() {
            self.dsm.clear();
            self.h.rows = 0;
            self.lo = lo;
            return;
        }
        let k = lo - self.lo;
        let sw = self.sw();
        self.dsm.drain(..k * sw);
        if self.h.rows > 0 {
            self.h.drop_front(k);
        }
        self.lo = lo;
    }
}

/// Runs the fast pipeline in strips of `strip_cells` cells across, one after the other
/// on a thread of their own, their rows decoded ahead by one reader per rayon worker
/// ([`prefetch`]) and their stages parallel on the workers. The caller's thread writes
/// results as they come.
///
/// # Errors
/// Source and sink errors.
pub fn run(
    source: &mut dyn RowSource,
    sink: &mut dyn CellSink,
    plan: &Plan,
    f: &FastFilter,
    strip_cells: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunStats> {
    let (width, height) = source.size();
    let f = &f
        .clone()
        .with_reference(super::reference::reference_elevation(source)?);
    let side = strip_cells.max(1) * plan.rule.block_px;
    // Reads are whole storage blocks: batches of at least MIN_TASK_ROWS rows and parts of
    // at least MIN_PART_COLS columns, each from a block's first row or column.
    let row_bounds = prefetch::bounds(&source.row_starts(), MIN_TASK_ROWS, height);
    let col_starts = prefetch::bounds(&source.col_starts(), MIN_PART_COLS, width);
    // Blocks of rows must be whole cells, as [`Plan`] makes them.
    debug_assert_eq!(f.block_rows() % plan.rule.block_px, 0);
    // One strip at a time, read through one reader per worker, each for its own part
    // of the strip's columns.
    let parts = rayon::current_num_threads().max(1);
    let (max_rows, wants_veg) = (max_block_rows(f, height), sink.wants_veg());
    let geometry = |x: usize| Geometry {
        cols: (x, (x + side).min(width)),
        size: (width, height),
        row_bounds: &row_bounds,
        max_rows,
        wants_veg,
    };
    let mut out = Delivery {
        plan,
        sink,
        progress,
        stats: RunStats::default(),
        done: 0,
        total: plan.tile_count(width, height, strip_cells),
    };
    let pool = Mutex::new(Vec::new());
    let readers: Vec<Box<dyn RowSource + Send>> =
        (0..parts).map_while(|_| source.reopen()).collect();
    if readers.len() < parts {
        // The source cannot be shared: one strip at a time, read on this thread.
        drop(readers);
        for x in (0..width).step_by(side) {
            let mut reads = Reads::Caller(&mut *source);
            strip(plan, f, &pool, geometry(x), &mut reads, &mut |r| {
                out.deliver(r)
            })?;
        }
        return Ok(out.stats);
    }
    let strips: Vec<Geometry> = (0..width).step_by(side).map(geometry).collect();
    let schedule = Schedule {
        spans: strips
            .iter()
            .map(|g| f.span_x(g.cols.0, g.cols.1, width))
            .collect(),
        row_bounds: row_bounds.clone(),
        col_starts,
        parts: readers.len(),
    };
    let strips = Strips {
        plan,
        f,
        pool: &pool,
        strips: &strips,
    };
    run_ahead(&strips, readers, &schedule, &mut out)?;
    Ok(out.stats)
}

/// The most rows a block of rows needs with its halo: the room every strip reserves.
fn max_block_rows(f: &FastFilter, height: usize) -> usize {
    f.row_blocks(height)
        .iter()
        .map(|&(a, e)| {
            let need = f.span_y(a, e, height);
            need.1 - need.0
        })
        .max()
        .unwrap_or(0)
}

/// The caller's side of a run: each block's result written to the sink, counted and
/// reported.
struct Delivery<'a> {
    plan: &'a Plan,
    sink: &'a mut dyn CellSink,
    progress: &'a mut dyn FnMut(usize, usize),
    stats: RunStats,
    /// Blocks written, of `total`.
    done: usize,
    total: usize,
}

impl Delivery<'_> {
    /// Writes a block's result.
    fn deliver(&mut self, r: TileResult) -> Result<()> {
        let (plan, sink, stats) = (self.plan, &mut *self.sink, &mut self.stats);
        time(Stage::Write, || r.deliver(plan, sink, stats))?;
        self.done += 1;
        (self.progress)(self.done, self.total);
        Ok(())
    }
}

/// The strips of a run and what computes them.
struct Strips<'a> {
    plan: &'a Plan,
    f: &'a FastFilter,
    pool: &'a Mutex<Vec<Buffers>>,
    strips: &'a [Geometry<'a>],
}

/// Runs the strips one after another on a thread of their own, whose stages' parallel
/// work goes to rayon's workers, their rows read ahead by `readers`; this thread
/// writes what they send. (A strip is not a rayon job: a worker waiting inside a
/// parallel stage could take it up.)
fn run_ahead(
    strips: &Strips,
    readers: Vec<Box<dyn RowSource + Send>>,
    schedule: &Schedule,
    out: &mut Delivery,
) -> Result<()> {
    // Results wait for the caller's thread in a bounded channel: when the sink is
    // slower than the workers, the strips wait instead of piling up blocks.
    let (tx, rx) = mpsc::sync_channel::<Message>(2);
    let cancel = AtomicBool::new(false);
    let cancel = &cancel;
    let outcome = std::thread::scope(|scope| {
        let mut batches = prefetch::start(scope, readers, schedule, cancel);
        scope.spawn(move || send_strips(strips, &mut batches, cancel, &tx));
        receive(&rx, out, cancel)
    });
    match outcome {
        None => Ok(()),
        Some(Ok(e)) => Err(e),
        Some(Err(panic)) => std::panic::resume_unwind(panic),
    }
}

/// The strip thread: computes each strip from the rows read ahead and sends its
/// blocks, then how it ended; stops after the first failure or when cancelled.
fn send_strips(
    s: &Strips,
    batches: &mut Batches,
    cancel: &AtomicBool,
    tx: &mpsc::SyncSender<Message>,
) {
    for &geometry in s.strips {
        if cancel.load(Ordering::Relaxed) {
            break;
        }
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut emit = |r: TileResult| -> Result<()> {
                // The receiver lives until the strip thread has ended.
                let _ = tx.send(Message::Block(r));
                Ok(())
            };
            let mut reads = Reads::Ahead(&mut *batches, cancel);
            strip(s.plan, s.f, s.pool, geometry, &mut reads, &mut emit)?;
            batches.next_strip()
        }));
        let failed = !matches!(r, Ok(Ok(())));
        let _ = tx.send(Message::End(r));
        if failed {
            break;
        }
    }
}

/// Writes the blocks the strip thread sends until it ends; returns the first failure
/// (error or panic). After it, results are dropped and `cancel` stops the strip at its
/// next block. Every message is received, so that the strip never waits on a full
/// channel; the channel closes when the strip thread ends.
fn receive(
    rx: &mpsc::Receiver<Message>,
    out: &mut Delivery,
    cancel: &AtomicBool,
) -> Option<std::thread::Result<crate::error::Error>> {
    let mut failure: Option<std::thread::Result<crate::error::Error>> = None;
    for msg in rx.iter() {
        let failed = match msg {
            Message::Block(r) if failure.is_none() => out.deliver(r).err().map(Ok),
            Message::Block(_) => None,
            Message::End(r) => match r {
                Ok(Ok(())) => None,
                Ok(Err(e)) => Some(Ok(e)),
                Err(panic) => Some(Err(panic)),
            },
        };
        if let (Some(f), None) = (failed, &failure) {
            cancel.store(true, Ordering::Relaxed);
            failure = Some(f);
        }
    }
    failure
}

/// What a strip sends to the caller's thread.
enum Message {
    /// A block's result.
    Block(TileResult),
    /// The strip is done: how it ended.
    End(std::thread::Result<Result<()>>),
}

/// Where a strip lies and what it makes.
#[derive(Debug, Clone, Copy)]
struct Geometry<'a> {
    /// Output columns.
    cols: (usize, usize),
    /// Raster width and height.
    size: (usize, usize),
    /// Where reads of rows begin and end (whole storage blocks).
    row_bounds: &'a [usize],
    /// The most rows a block of rows needs with its halo.
    max_rows: usize,
    /// Whether to keep the full-resolution vegetation height.
    wants_veg: bool,
}

/// Where a strip's rows come from.
enum Reads<'a, 'b> {
    /// The caller's reader, on the caller's thread.
    Caller(&'a mut dyn RowSource),
    /// Rows read ahead ([`prefetch`]), and the flag that stops the strip.
    Ahead(&'a mut Batches<'b>, &'a AtomicBool),
}

/// Computes one strip (output columns `cols`) block of rows after block, handing each
/// block's result to `emit`.
fn strip(
    plan: &Plan,
    f: &FastFilter,
    pool: &Mutex<Vec<Buffers>>,
    geometry: Geometry<'_>,
    reads: &mut Reads,
    emit: &mut dyn FnMut(TileResult) -> Result<()>,
) -> Result<()> {
    let Geometry {
        cols,
        size: (width, height),
        row_bounds,
        max_rows,
        wants_veg,
    } = geometry;
    let span = f.span_x(cols.0, cols.1, width);
    let buffers = pool
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .pop()
        .unwrap_or_default();
    let recursive = match f {
        FastFilter::Recursive(g) => Some(g),
        FastFilter::Coarse(_) => None,
    };
    let mut strip = StripRows::new(buffers, span, cols, max_rows, recursive.is_some());
    strip.coarse.forget();
    let ox = recursive.map_or_else(Vec::new, |g| ones_response(&g.x, cols.0, cols.1, width));
    let cancel = match reads {
        Reads::Ahead(_, cancel) => Some(&**cancel),
        Reads::Caller(_) => None,
    };
    for rows in f.row_blocks(height) {
        if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
            return Ok(());
        }
        let need = f.span_y(rows.0, rows.1, height);
        strip.keep_from(need.0);
        let have = strip.lo + strip.rows();
        if need.1 > have {
            extend(
                &mut strip,
                (have, need.1),
                reads,
                recursive,
                width,
                row_bounds,
            )?;
        }
        let veg = block_highpass(f, &mut strip, rows, (width, height), &ox);
        let tile = Tile { rows, cols };
        if wants_veg {
            emit(summarise(plan, veg, tile, true))?;
        } else {
            // The block's memory serves the next block: fresh pages cost a fault each.
            let result = summarise_view(plan, veg.view(), tile);
            strip.spare = veg.into_raw_vec_and_offset().0;
            emit(result)?;
        }
    }
    pool.lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
        .push(strip.into_buffers());
    Ok(())
}

/// The vegetation height of output rows `rows` of the strip, from the DSM rows it holds
/// (with the recursive filter's horizontal pass, whose ones response across is `ox`),
/// in the memory of the block done before.
fn block_highpass(
    f: &FastFilter,
    strip: &mut StripRows,
    rows: (usize, usize),
    (width, height): (usize, usize),
    ox: &[f32],
) -> Array2<f32> {
    let cols = strip.cols;
    let dsm = ArrayView2::from_shape((strip.rows(), strip.sw()), &strip.dsm[..])
        .expect("the strip holds rows × span values");
    let spare = std::mem::take(&mut strip.spare);
    match f {
        FastFilter::Recursive(g) => {
            let out = dsm.slice(s![
                rows.0 - strip.lo..rows.1 - strip.lo,
                cols.0 - strip.span.0..cols.1 - strip.span.0
            ]);
            vertical(g, rows, height, strip.lo, &strip.h, out, ox, spare)
        }
        FastFilter::Coarse(c) => {
            let win = DsmWindow {
                data: dsm,
                row0: strip.lo,
                col0: strip.span.0,
                height,
                width,
            };
            coarse_gaussian::highpass_block(c, &win, rows, cols, &mut strip.coarse, spare)
        }
    }
}

/// Reads rows `new.0..new.1` of the strip (from the rows read ahead, or in reads of
/// whole storage blocks, between the bounds `row_bounds`), and for the recursive filter `f`
/// filters them horizontally in parallel, [`HORIZONTAL_TASK_ROWS`] rows per task.
fn extend(
    strip: &mut StripRows,
    new: (usize, usize),
    reads: &mut Reads,
    f: Option<&FastGaussian>,
    width: usize,
    row_bounds: &[usize],
) -> Result<()> {
    let sw = strip.sw();
    let (span, cols) = (strip.span, strip.cols);
    let n = new.1 - new.0;
    let base = strip.rows();
    strip.dsm.resize((base + n) * sw, f32::NAN);
    match reads {
        // Reads that end on the bounds in raster rows.
        Reads::Caller(read) => {
            let mut lo = new.0;
            while lo < new.1 {
                let next = row_bounds.partition_point(|&b| b <= lo);
                let hi = row_bounds.get(next).map_or(new.1, |&b| b.min(new.1));
                let out = &mut strip.dsm[(base + lo - new.0) * sw..(base + hi - new.0) * sw];
                time(Stage::Decode, || read.read_window_into((lo, hi), span, out))?;
                lo = hi;
            }
        }
        Reads::Ahead(batches, _) => batches.rows_into(new, &mut strip.dsm[base * sw..])?,
    }
    let Some(f) = f else {
        return Ok(());
    };
    let bounds: Vec<usize> = (HORIZONTAL_TASK_ROWS..n)
        .step_by(HORIZONTAL_TASK_ROWS)
        .chain([n])
        .collect();
    let dsm = &strip.dsm[base * sw..];
    strip
        .h
        .append(&bounds)
        .into_par_iter()
        .enumerate()
        .for_each(|(t, (mut hv, mut hn, dirty))| {
            let r0 = t * HORIZONTAL_TASK_ROWS;
            let data = ArrayView2::from_shape((dirty.len(), sw), &dsm[r0 * sw..])
                .expect("a task holds its rows × span values");
            time(Stage::BlurRows, || {
                horizontal(f, data, span.0, width, cols, &mut hv, &mut hn, dirty)
            });
        });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;
    use crate::terrain::test_source::TestSource;
    use crate::terrain::window::DsmWindow;
    use crate::terrain::{ArraySource, DetectabilityParams};
    use ndarray::{Array2, ArrayView2};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Rough terrain; nodata only in the lower left, so that some blocks of rows and
    /// strips are clean and others are not.
    fn dsm(h: usize, w: usize) -> Array2<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        Array2::from_shape_fn((h, w), |(y, x)| {
            let hole = y > h / 2 && x < w / 3 && (rng.random::<f64>() < 0.05 || (x + y) % 17 == 0);
            if hole {
                f32::NAN
            } else {
                (310.0 + 0.004 * x as f64 - 0.002 * y as f64 + rng.random::<f64>() * 0.06) as f32
            }
        })
    }

    /// Keeps the full-resolution vegetation height too.
    #[derive(Default)]
    struct VegSink {
        cells: crate::terrain::ArraySink,
        veg: Option<Array2<f32>>,
        size: (usize, usize),
    }

    impl CellSink for VegSink {
        fn write_cells(&mut self, r: usize, c: usize, bands: &[Array2<f32>]) -> Result<()> {
            self.cells.write_cells(r, c, bands)
        }
        fn wants_veg(&self) -> bool {
            true
        }
        fn write_veg(&mut self, row0: usize, col0: usize, veg: ArrayView2<f32>) -> Result<()> {
            let size = self.size;
            let all = self
                .veg
                .get_or_insert_with(|| Array2::from_elem(size, f32::INFINITY));
            all.slice_mut(s![row0..row0 + veg.nrows(), col0..col0 + veg.ncols()])
                .assign(&veg);
            Ok(())
        }
    }

    fn small_plan() -> Plan {
        let params = DetectabilityParams {
            sigma_m: 0.09,
            cell_m: 0.05,
            ..Default::default()
        };
        let mut plan = params.plan(0.01).unwrap();
        // Short periods (whole cells of 5 px), so that strips and blocks of rows restart
        // many times over a small raster.
        plan.fast = Some(FastFilter::Recursive(FastGaussian::new(9.0, 25, 20)));
        plan
    }

    /// As [`small_plan`], with the coarse-grid filter (σ = 26 px, `k` = 2) in blocks of
    /// 20 rows.
    fn small_coarse_plan() -> Plan {
        let mut plan = small_plan();
        let coarse = coarse_gaussian::CoarseGaussian::new(26.0, 20).unwrap();
        assert_eq!(coarse.factor, 2);
        plan.fast = Some(FastFilter::Coarse(coarse));
        plan
    }

    #[test]
    fn any_strip_width_gives_the_whole_rasters_bits() {
        // Besides an ordinary raster, ones narrower or shorter than the halo (36 px),
        // where the reflected borders wrap more than once, and one wide enough for
        // strips read in parts (of 512 columns) by several readers.
        for (h, w) in [(131, 97), (7, 300), (300, 7), (3, 2), (40, 1300)] {
            same_bits_for_any_strip_width(&small_plan(), h, w);
        }
    }

    #[test]
    fn any_strip_width_gives_the_whole_rasters_bits_on_the_coarse_grid() {
        // Rasters taller than several blocks and their halos (112 px), so that blocks
        // share coarse rows with the next; others smaller than the halo.
        for (h, w) in [(331, 97), (7, 300), (300, 7), (3, 2), (140, 1300)] {
            same_bits_for_any_strip_width(&small_coarse_plan(), h, w);
        }
    }

    fn same_bits_for_any_strip_width(plan: &Plan, h: usize, w: usize) {
        let input = dsm(h, w);
        // The whole raster at the reference elevation the pipeline takes (the terrain
        // lies about 310 m high).
        let reference =
            crate::terrain::reference::reference_elevation(&mut ArraySource(input.clone()))
                .unwrap();
        assert!((300.0..=320.0).contains(&reference), "{reference}");
        let f = plan.fast.clone().unwrap().with_reference(reference);
        let whole = DsmWindow::whole(input.view());
        let want = f.highpass_tile(&whole, (0, h), (0, w));
        assert!(want.iter().any(|v| !v.is_nan()));
        if h > 100 && w > 10 {
            assert!(want.iter().any(|v| v.is_nan()));
        }
        let mut reference: Option<Vec<Array2<f32>>> = None;
        let sources = [(1, true), (7, true), (1, false), (4, false)];
        for (strip_cells, &(block_rows, reopen)) in
            [1, 2, 5, 7, 100].into_iter().zip(sources.iter().cycle())
        {
            let source = TestSource {
                block_rows,
                reopen,
                ..TestSource::new(input.clone())
            };
            let sink = run_on_three_workers(plan, &f, source, strip_cells);
            assert!(
                same_bits(&[sink.veg.unwrap()], std::slice::from_ref(&want)),
                "{h} × {w}, strips of {strip_cells} cells, blocks of {block_rows} rows, reopen {reopen}"
            );
            match &reference {
                None => reference = Some(sink.cells.bands),
                Some(bands) => assert!(same_bits(&sink.cells.bands, bands)),
            }
        }
        // A sink that does not keep the vegetation height, whose blocks reuse the
        // memory of the ones before, gives the same cells.
        let mut cells = crate::terrain::ArraySink::default();
        assert!(!cells.wants_veg());
        run(
            &mut TestSource::new(input.clone()),
            &mut cells,
            plan,
            &f,
            3,
            &mut |_, _| {},
        )
        .unwrap();
        assert!(
            same_bits(&cells.bands, reference.as_ref().unwrap()),
            "{h} × {w}, cells without the vegetation height"
        );
    }

    /// Whether two lists of arrays hold the same bits, pair by pair.
    fn same_bits(a: &[Array2<f32>], b: &[Array2<f32>]) -> bool {
        a.iter()
            .zip(b)
            .all(|(a, b)| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits()))
    }

    /// Runs `source` in strips of `strip_cells` cells on three workers (so three
    /// readers, whatever this machine has), checking the progress it reports and the
    /// cells it makes; the sink with the vegetation height.
    fn run_on_three_workers(
        plan: &Plan,
        f: &FastFilter,
        mut source: TestSource,
        strip_cells: usize,
    ) -> VegSink {
        let (h, w) = source.data.dim();
        let mut sink = VegSink {
            size: (h, w),
            ..Default::default()
        };
        let mut ticks = 0;
        let workers = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let stats = workers
            .install(|| {
                run(
                    &mut source,
                    &mut sink,
                    plan,
                    f,
                    strip_cells,
                    &mut |done, total| {
                        ticks += 1;
                        assert_eq!(done, ticks);
                        assert_eq!(total, plan.tile_count(w, h, strip_cells));
                    },
                )
            })
            .unwrap();
        assert_eq!(ticks, plan.tile_count(w, h, strip_cells));
        assert_eq!(stats.cells, h.div_ceil(5) * w.div_ceil(5));
        sink
    }

    /// Fails on its `fail_at`-th block.
    struct FailingSink {
        blocks: usize,
        fail_at: usize,
    }

    impl CellSink for FailingSink {
        fn write_cells(&mut self, _: usize, _: usize, _: &[Array2<f32>]) -> Result<()> {
            self.blocks += 1;
            if self.blocks == self.fail_at {
                return Err(Error::parameter("sink", self.blocks, "test failure"));
            }
            Ok(())
        }
    }

    #[test]
    fn a_failed_write_ends_the_run_with_its_error() {
        let plan = small_plan();
        let f = plan.fast.clone().unwrap();
        let mut sink = FailingSink {
            blocks: 0,
            fail_at: 3,
        };
        let mut source = ArraySource(dsm(131, 97));
        let err = run(&mut source, &mut sink, &plan, &f, 2, &mut |_, _| {}).unwrap_err();
        assert!(err.to_string().contains("test failure"), "{err}");
        // Nothing is written after the failure.
        assert_eq!(sink.blocks, 3);
    }

    #[test]
    fn a_failed_read_ends_the_run_with_its_error() {
        let plan = small_plan();
        let f = plan.fast.clone().unwrap();
        for reopen in [true, false] {
            let mut source = TestSource {
                reopen,
                fail_from: 90,
                ..TestSource::new(dsm(131, 97))
            };
            let mut sink = crate::terrain::ArraySink::default();
            let err = run(&mut source, &mut sink, &plan, &f, 3, &mut |_, _| {}).unwrap_err();
            assert!(err.to_string().contains("test failure"), "{err}");
        }
    }
}
