//! Reading ahead for the strip pipeline: one reader thread per part of a strip's
//! columns decodes the DSM's rows while the workers filter the rows already read.
//!
//! Every strip reads its rows from top to bottom in batches of whole storage blocks
//! ([`Schedule`]). Reader `k` reads the `k`-th part of every batch's columns (parts
//! are whole storage blocks too, so that no block is decoded by two readers) and sends
//! it down a bounded channel; [`Batches::rows_into`] copies the rows a strip asks for
//! out of the batches, in order. The readers run at most [`LOOKAHEAD`] batches ahead,
//! so memory depends on a strip's width, never on the raster's size. Decoding is the
//! larger part of the work on a compressed DSM; on threads of its own it overlaps the
//! filters, which run on rayon's workers.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender};

use super::RowSource;
use crate::error::Result;
use crate::timings::{time, Stage};

/// Batches each reader may have read beyond the one being copied.
pub const LOOKAHEAD: usize = 1;

/// What the strips read, in order: for each strip its columns, for all of them the
/// batches of rows.
#[derive(Debug, Clone)]
pub struct Schedule {
    /// Each strip's input columns (its span), in the order the strips run.
    pub spans: Vec<(usize, usize)>,
    /// Where the batches of rows begin and end, from row 0 to the raster's height
    /// (whole storage blocks: [`bounds`]).
    pub row_bounds: Vec<usize>,
    /// Where parts of a batch's columns may begin, sorted, from column 0 (whole
    /// storage blocks).
    pub col_starts: Vec<usize>,
    /// Readers (parts), at least 1.
    pub parts: usize,
}

impl Schedule {
    /// Where the parts of `span` begin and end: `parts + 1` cuts at most, on column
    /// starts but for the first and last; a part too narrow to cut is left out.
    pub fn cuts(&self, span: (usize, usize)) -> Vec<usize> {
        let sw = span.1 - span.0;
        let mut cuts = vec![span.0];
        for k in 1..self.parts {
            let target = span.0 + sw * k / self.parts;
            let below = self.col_starts.partition_point(|&c| c <= target);
            let at = below.checked_sub(1).map_or(0, |i| self.col_starts[i]);
            if at > cuts[cuts.len() - 1] && at < span.1 {
                cuts.push(at);
            }
        }
        cuts.push(span.1);
        cuts
    }

    /// The batches of rows, top to bottom.
    fn batches(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.row_bounds.windows(2).map(|w| (w[0], w[1]))
    }

    /// The batch that holds row `r`.
    fn batch_of(&self, r: usize) -> (usize, usize) {
        let i = self.row_bounds.partition_point(|&b| b <= r);
        let lo = i.checked_sub(1).map_or(0, |i| self.row_bounds[i]);
        (lo, self.row_bounds.get(i).copied().unwrap_or(lo))
    }
}

/// Bounds of reads of about `min` from `starts` (sorted, from 0), up to `end`: 0, then
/// each time the start nearest `min` past the bound before (the later one of two as
/// near), then `end`. Reads between two bounds are whole storage blocks when `starts`
/// are where the blocks begin: `min` long when the blocks divide `min`, no longer than
/// `min` plus a block when they do not. Where no block starts within [`MAX_READ`] times
/// `min` (rows no tile of a mosaic covers, or blocks longer than that), reads are cut
/// every `min`, so that no read is longer than that.
pub fn bounds(starts: &[usize], min: usize, end: usize) -> Vec<usize> {
    let min = min.max(1);
    let mut out = vec![0];
    let mut i = 0;
    loop {
        let last = out[out.len() - 1];
        let want = last + min;
        // The first start past `last` at `want` or beyond, and the one before it.
        while i < starts.len() && starts[i] < want {
            i += 1;
        }
        let after = starts.get(i).copied().filter(|&s| s < end);
        let before = i
            .checked_sub(1)
            .map(|j| starts[j])
            .filter(|&s| s > last && s < end);
        let next = match (before, after) {
            (Some(b), Some(a)) if want - b < a - want => b,
            (_, Some(a)) if a - last <= MAX_READ * min => a,
            (Some(b), None) if end > want && end - want >= want - b => b,
            (None, _) if end - last > MAX_READ * min => want,
            _ => break,
        };
        out.push(next);
    }
    if end > 0 {
        out.push(end);
    }
    out
}

/// The longest read [`bounds`] makes, in multiples of its `min`.
pub const MAX_READ: usize = 4;

/// One reader's part of one batch.
type Piece = Result<Vec<f32>>;

/// Starts one reader thread per reader in `scope`, reading what `schedule` says, and
/// returns the strips' end of them. The threads end when everything is read, on the
/// first read that fails (after sending its error), when `cancel` is set, or when the
/// [`Batches`] is dropped.
pub fn start<'scope, 'env>(
    scope: &'scope std::thread::Scope<'scope, 'env>,
    readers: Vec<Box<dyn RowSource + Send>>,
    schedule: &'env Schedule,
    cancel: &'env AtomicBool,
) -> Batches<'env> {
    let mut pieces = Vec::new();
    let mut spare = Vec::new();
    for (k, mut reader) in readers.into_iter().enumerate() {
        let (tx, rx) = sync_channel::<Piece>(LOOKAHEAD);
        let (back_tx, back_rx) = sync_channel::<Vec<f32>>(LOOKAHEAD + 2);
        pieces.push(rx);
        spare.push(back_tx);
        scope.spawn(move || {
            read_all(&mut *reader, k, schedule, cancel, &tx, &back_rx);
        });
    }
    Batches {
        pieces,
        spare,
        current: None,
        strip: 0,
        schedule,
    }
}

/// Reader `k`'s loop: its part of every batch of every strip.
fn read_all(
    reader: &mut dyn RowSource,
    k: usize,
    schedule: &Schedule,
    cancel: &AtomicBool,
    tx: &SyncSender<Piece>,
    spare: &Receiver<Vec<f32>>,
) {
    for &span in &schedule.spans {
        let cuts = schedule.cuts(span);
        for rows in schedule.batches() {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            let mut buf = spare.try_recv().unwrap_or_default();
            let piece = match cuts.get(k + 1) {
                // This strip has fewer parts than readers: nothing to read.
                None => Ok(Vec::new()),
                Some(&end) => {
                    let part = (cuts[k], end);
                    super::pages::resize(&mut buf, (rows.1 - rows.0) * (part.1 - part.0), 0.0);
                    time(Stage::Decode, || {
                        reader.read_window_into(rows, part, &mut buf)
                    })
                    .map(|()| buf)
                }
            };
            let failed = piece.is_err();
            if tx.send(piece).is_err() || failed {
                return;
            }
        }
    }
}

/// A batch's rows and each reader's piece of it.
type Batch = ((usize, usize), Vec<Vec<f32>>);

/// The strips' end of the readers: the batch being copied and the ones read ahead.
pub struct Batches<'a> {
    pieces: Vec<Receiver<Piece>>,
    spare: Vec<SyncSender<Vec<f32>>>,
    /// The batch being copied: its rows and each reader's piece.
    current: Option<Batch>,
    /// The strip being read (index into the schedule's spans).
    strip: usize,
    schedule: &'a Schedule,
}

impl Batches<'_> {
    /// Moves on to the next strip of the schedule; the rest of the current strip's
    /// batches, if any, are received and dropped.
    ///
    /// # Errors
    /// A read of the skipped batches that failed.
    pub fn next_strip(&mut self) -> Result<()> {
        let left = match &self.current {
            Some(((_, hi), _)) => self.schedule.batches().filter(|b| b.0 >= *hi).count(),
            None => self.schedule.batches().count(),
        };
        for _ in 0..left {
            self.receive()?;
        }
        self.recycle();
        self.strip += 1;
        Ok(())
    }

    /// Copies rows `rows` of the current strip's span into `out` (row-major, the span
    /// wide). Rows must be asked for in order, each once, from row 0.
    ///
    /// # Errors
    /// The reader's error for a batch that failed.
    pub fn rows_into(&mut self, rows: (usize, usize), out: &mut [f32]) -> Result<()> {
        let span = self.schedule.spans[self.strip];
        let sw = span.1 - span.0;
        let cuts = self.schedule.cuts(span);
        let mut r = rows.0;
        while r < rows.1 {
            let batch = match &self.current {
                Some((b, _)) if b.0 <= r && r < b.1 => *b,
                _ => {
                    self.recycle();
                    let b = self.schedule.batch_of(r);
                    let parts = self.receive()?;
                    self.current = Some((b, parts));
                    b
                }
            };
            let hi = rows.1.min(batch.1);
            let parts = &self.current.as_ref().expect("a batch is held").1;
            for (k, w) in cuts.windows(2).enumerate() {
                let pw = w[1] - w[0];
                let x0 = w[0] - span.0;
                for y in r..hi {
                    let src = &parts[k][(y - batch.0) * pw..][..pw];
                    out[(y - rows.0) * sw + x0..][..pw].copy_from_slice(src);
                }
            }
            r = hi;
        }
        Ok(())
    }

    /// Each reader's next piece.
    fn receive(&mut self) -> Result<Vec<Vec<f32>>> {
        self.pieces
            .iter()
            .map(|rx| {
                // A reader sends every piece, or its error, before it ends: only a
                // panic ends it early, and the scope passes that panic on.
                rx.recv()
                    .unwrap_or_else(|_| panic!("a DSM reader thread panicked"))
            })
            .collect()
    }

    /// Gives the current batch's buffers back to their readers.
    fn recycle(&mut self) {
        if let Some((_, parts)) = self.current.take() {
            for (tx, buf) in self.spare.iter().zip(parts) {
                let _ = tx.try_send(buf);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::test_source::TestSource;
    use crate::terrain::ArraySource;
    use ndarray::{s, Array2};

    /// Bounds every `step` up to `end`, as a regular grid of blocks gives them.
    fn every(step: usize, end: usize) -> Vec<usize> {
        let starts: Vec<usize> = (0..end).step_by(step).collect();
        bounds(&starts, step, end)
    }

    /// Each pixel's value says where it is.
    fn raster(h: usize, w: usize) -> Array2<f32> {
        Array2::from_shape_fn((h, w), |(y, x)| (y * 1000 + x) as f32)
    }

    #[test]
    fn bounds_are_block_starts_about_min_apart() {
        // A regular grid: multiples of the least multiple of the block not below `min`.
        let starts: Vec<usize> = (0..4000).step_by(128).collect();
        let want: Vec<usize> = (0..4000).step_by(512).chain([4000]).collect();
        assert_eq!(bounds(&starts, 512, 4000), want);
        let starts: Vec<usize> = (0..2000).step_by(300).collect();
        assert_eq!(bounds(&starts, 512, 2000), vec![0, 600, 1200, 1800, 2000]);
        // Nothing to cut, and nothing at all.
        assert_eq!(bounds(&[0], 512, 45), vec![0, 45]);
        assert_eq!(bounds(&[], 512, 0), vec![0]);
        // Rows no block covers (two survey areas far apart), and blocks far longer than
        // `min`: cut every `min` where no block starts within four times it.
        let b = bounds(&[0, 512, 1024, 50_000, 50_512], 512, 51_024);
        assert_eq!(&b[..4], &[0, 512, 1024, 1536]);
        assert!(b.contains(&50_000) && b.contains(&50_512), "{b:?}");
        assert!(b.windows(2).all(|w| w[1] - w[0] <= 4 * 512), "{b:?}");
        assert_eq!(bounds(&[0], 512, 3000), vec![0, 512, 1024, 3000]);
        assert_eq!(bounds(&[0, 2048], 512, 4096), vec![0, 2048, 4096]);
        // A mosaic of 4000-row tiles in 512-row blocks: block rows 0, 512, …, 3584, 4000,
        // 4512, …. Every bound is a block start; no read is longer than `min` and a
        // block, and only the last may be shorter than `min` less a block.
        let starts: Vec<usize> = (0..10)
            .flat_map(|t| (0..4000).step_by(512).map(move |r| t * 4000 + r))
            .collect();
        let b = bounds(&starts, 512, 40_000);
        assert_eq!((b[0], b[b.len() - 1]), (0, 40_000));
        assert!(b.contains(&4000) && b.contains(&3584), "{b:?}");
        for (i, w) in b.windows(2).enumerate() {
            assert!(starts.contains(&w[0]), "{} is not a block start", w[0]);
            let len = w[1] - w[0];
            assert!(len <= 1024, "{w:?}");
            assert!(len > 0 && (len >= 416 || i == b.len() - 2), "{w:?}");
        }
    }

    #[test]
    fn cuts_are_whole_parts_and_cover_the_span() {
        let schedule = Schedule {
            spans: vec![],
            row_bounds: every(1, 1),
            col_starts: (0..4096).step_by(8).collect(),
            parts: 3,
        };
        assert_eq!(schedule.cuts((5, 61)), vec![5, 16, 40, 61]);
        // Too narrow to cut at a multiple of 8 inside the span: one part.
        assert_eq!(schedule.cuts((9, 15)), vec![9, 15]);
        // The middle cut would repeat the first: two parts.
        assert_eq!(schedule.cuts((0, 20)), vec![0, 8, 20]);
    }

    #[test]
    fn rows_come_out_as_read_whatever_the_requests() {
        let (h, w) = (37, 61);
        let data = raster(h, w);
        let schedule = Schedule {
            spans: vec![(0, 30), (22, 61), (40, 60)],
            row_bounds: every(8, h),
            col_starts: (0..4096).step_by(8).collect(),
            parts: 3,
        };
        let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let cancel = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let readers: Vec<Box<dyn RowSource + Send>> = (0..3)
                .map(|_| {
                    Box::new(TestSource {
                        fail_from: usize::MAX,
                        log: Some(log.clone()),
                        ..TestSource::new(data.clone())
                    }) as Box<dyn RowSource + Send>
                })
                .collect();
            let mut batches = start(scope, readers, &schedule, &cancel);
            // Requests that end inside batches, span several, and stop short of the
            // last rows of the second strip (its rest is skipped).
            let requests: [&[(usize, usize)]; 3] = [
                &[(0, 3), (3, 20), (20, 37)],
                &[(0, 17), (17, 18), (18, 30)],
                &[(0, 37)],
            ];
            for (strip, asks) in requests.iter().enumerate() {
                let span = schedule.spans[strip];
                let sw = span.1 - span.0;
                for &rows in *asks {
                    let mut out = vec![f32::NAN; (rows.1 - rows.0) * sw];
                    batches.rows_into(rows, &mut out).unwrap();
                    let want = data.slice(s![rows.0..rows.1, span.0..span.1]);
                    assert_eq!(
                        out,
                        want.iter().copied().collect::<Vec<_>>(),
                        "{strip} {rows:?}"
                    );
                }
                batches.next_strip().unwrap();
            }
        });
        // Every window read lies within one batch and one part, and no part of a batch
        // was read twice.
        let log = log.lock().unwrap();
        let mut seen = std::collections::HashSet::new();
        for &(rows, cols) in log.iter() {
            assert_eq!(rows.0 % 8, 0);
            assert!(rows.1 - rows.0 <= 8);
            assert!(seen.insert((rows, cols)), "{rows:?} {cols:?} read twice");
        }
        // Strip 1's span 22..61 is cut at 32 and 48; its batches are all read.
        for lo in (0..h).step_by(8) {
            let rows = (lo, (lo + 8).min(h));
            for cols in [(22, 32), (32, 48), (48, 61)] {
                assert!(seen.contains(&(rows, cols)), "{rows:?} {cols:?}");
            }
        }
    }

    #[test]
    fn a_failed_read_reaches_the_strip_and_the_readers_end() {
        let data = raster(40, 20);
        let schedule = Schedule {
            spans: vec![(0, 20), (0, 20)],
            row_bounds: every(8, 40),
            col_starts: (0..4096).step_by(8).collect(),
            parts: 2,
        };
        let cancel = AtomicBool::new(false);
        let log = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let err = std::thread::scope(|scope| {
            let readers: Vec<Box<dyn RowSource + Send>> = (0..2)
                .map(|_| {
                    Box::new(TestSource {
                        fail_from: 20,
                        log: Some(log.clone()),
                        ..TestSource::new(data.clone())
                    }) as Box<dyn RowSource + Send>
                })
                .collect();
            let mut batches = start(scope, readers, &schedule, &cancel);
            let mut out = vec![0.0; 40 * 20];
            batches.rows_into((0, 40), &mut out).unwrap_err()
            // `batches` is dropped here: the scope ends only if the readers end.
        });
        assert!(err.to_string().contains("test failure"), "{err}");
        // Nothing was read past the failing batch (rows 16..24).
        assert!(log.lock().unwrap().iter().all(|&(rows, _)| rows.0 <= 16));
    }

    #[test]
    fn an_array_source_read_through_one_part_is_the_array() {
        let data = raster(9, 5);
        let schedule = Schedule {
            spans: vec![(1, 4)],
            row_bounds: every(4, 9),
            col_starts: (0..4096).step_by(512).collect(),
            parts: 2,
        };
        let cancel = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let src = ArraySource(data.clone());
            let readers = vec![src.reopen().unwrap(), src.reopen().unwrap()];
            let mut batches = start(scope, readers, &schedule, &cancel);
            let mut out = vec![0.0; 9 * 3];
            batches.rows_into((0, 9), &mut out).unwrap();
            let want: Vec<f32> = data.slice(s![.., 1..4]).iter().copied().collect();
            assert_eq!(out, want);
        });
    }
}
