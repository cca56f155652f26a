//! The whole pipeline over a raster: [`run`] hands the recursive Gaussian's plans to
//! [`super::strips`] and runs the exact kernel here, in 2-D tiles of whole cells.
//!
//! Each tile is read with its halo ([`super::Plan::span_rows`], [`super::Plan::span_cols`]),
//! high-passed, summarised into cells and handed to the sink. When the source can be
//! reopened ([`RowSource::reopen`]), rayon's workers read and compute tiles with a reader
//! each; otherwise the caller's thread reads while the workers compute the tiles already
//! read. At most a few tiles are in flight, so memory depends on the tile side and never
//! on the raster. Tiles go down one column of tiles before the next, so the halo rows
//! shared by consecutive tiles are still in the reader's block cache. Every output pixel
//! and cell is computed the same way whatever the tiling, so results are bit-identical
//! for any tile size.
//!
//! # Runtime
//! The high-pass's cost per pixel times `(t + 2h)² / t²` for tiles of side `t` and halo
//! `h`, plus one selection per cell; reading overlaps computing.

use std::sync::{mpsc, Mutex};

use ndarray::Array2;

pub use super::tile::RunStats;
use super::tile::{summarise, Tile, TileResult};
use super::window::DsmWindow;
use super::{CellSink, Plan, RowSource};
use crate::error::Result;

/// Tiles of `side` pixels covering `width × height`, one column of tiles after another.
fn layout(width: usize, height: usize, side: usize) -> Vec<Tile> {
    let mut tiles = Vec::new();
    for x in (0..width).step_by(side) {
        for y in (0..height).step_by(side) {
            tiles.push(Tile {
                rows: (y, (y + side).min(height)),
                cols: (x, (x + side).min(width)),
            });
        }
    }
    tiles
}

/// Runs the whole pipeline: in strips of `tile_cells` cells across with the recursive
/// Gaussian ([`super::strips`]), in square tiles of `tile_cells` cells a side with the
/// exact kernel. `progress(done, total)` is told how many pieces are done
/// ([`Plan::tile_count`]).
///
/// # Errors
/// Source and sink errors.
pub fn run(
    source: &mut dyn RowSource,
    sink: &mut dyn CellSink,
    plan: &Plan,
    tile_cells: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunStats> {
    let with_work;
    let plan = match sink.work() {
        Some(work) => {
            with_work = Plan {
                work: Some(work),
                ..plan.clone()
            };
            &with_work
        }
        None => plan,
    };
    match &plan.fast {
        Some(f) => super::strips::run(source, sink, plan, f, tile_cells, progress),
        None => run_tiles(source, sink, plan, tile_cells, progress),
    }
}

/// The pipeline in square tiles, each read with its halo.
fn run_tiles(
    source: &mut dyn RowSource,
    sink: &mut dyn CellSink,
    plan: &Plan,
    tile_cells: usize,
    progress: &mut dyn FnMut(usize, usize),
) -> Result<RunStats> {
    let (width, height) = source.size();
    let tiles = layout(width, height, tile_cells.max(1) * plan.rule.block_px);
    let total = tiles.len();
    let max_in_flight = rayon::current_num_threads() + 1;
    let wants_veg = sink.wants_veg();
    let (tx, rx) = mpsc::channel::<std::thread::Result<Result<TileResult>>>();
    let mut stats = RunStats::default();
    let mut done = 0;
    let mut deliver =
        |r: std::thread::Result<Result<TileResult>>, sink: &mut dyn CellSink| -> Result<()> {
            let r = r.unwrap_or_else(|panic| std::panic::resume_unwind(panic))?;
            r.deliver(plan, sink, &mut stats)?;
            done += 1;
            progress(done, total);
            Ok(())
        };
    // One reader per task that can run at once, when the source can be reopened: then
    // the workers read (and decode) in parallel; otherwise the caller's thread reads.
    let readers: Mutex<Vec<Box<dyn RowSource + Send>>> =
        Mutex::new((0..max_in_flight).map_while(|_| source.reopen()).collect());
    let parallel_reads = readers.lock().expect("reader pool").len() == max_in_flight;
    rayon::in_place_scope(|scope| -> Result<()> {
        let mut in_flight = 0;
        for &tile in &tiles {
            let span = (
                plan.span_rows(tile.rows.0, tile.rows.1, height),
                plan.span_cols(tile.cols.0, tile.cols.1, width),
            );
            let data = match parallel_reads {
                true => None,
                false => Some(source.read_window(span.0, span.1)?),
            };
            while in_flight >= max_in_flight {
                deliver(rx.recv().expect("a tile in flight"), sink)?;
                in_flight -= 1;
            }
            let (tx, readers) = (tx.clone(), &readers);
            scope.spawn(move |_| {
                let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                    let data = match data {
                        Some(d) => d,
                        None => read_pooled(readers, span)?,
                    };
                    let win = DsmWindow {
                        data: data.view(),
                        row0: span.0 .0,
                        col0: span.1 .0,
                        height,
                        width,
                    };
                    Ok(compute_tile(plan, &win, tile, wants_veg))
                }));
                let _ = tx.send(r);
            });
            in_flight += 1;
        }
        for _ in 0..in_flight {
            deliver(rx.recv().expect("a tile in flight"), sink)?;
        }
        Ok(())
    })?;
    Ok(stats)
}

/// Reads a window with a reader taken from the pool (one per task in flight).
fn read_pooled(
    readers: &Mutex<Vec<Box<dyn RowSource + Send>>>,
    (rows, cols): ((usize, usize), (usize, usize)),
) -> Result<Array2<f32>> {
    let mut reader = readers
        .lock()
        .expect("reader pool")
        .pop()
        .expect("one reader per task in flight");
    let data = reader.read_window(rows, cols);
    readers.lock().expect("reader pool").push(reader);
    data
}

/// High-pass and cell statistics of one tile.
fn compute_tile(plan: &Plan, win: &DsmWindow, tile: Tile, wants_veg: bool) -> TileResult {
    summarise(
        plan,
        plan.highpass(win, tile.rows, tile.cols),
        tile,
        wants_veg,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::{ArraySink, ArraySource, DetectabilityParams};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Terrain with grass-like noise, a tall patch and nodata holes.
    fn dsm(h: usize, w: usize) -> Array2<f32> {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        Array2::from_shape_fn((h, w), |(y, x)| {
            if (x / 3 + 2 * y) % 31 == 0 || rng.random::<f64>() < 0.02 {
                return f32::NAN;
            }
            let patch = if (20..45).contains(&x) && (30..70).contains(&y) {
                0.2
            } else {
                0.0
            };
            (150.0 + 0.002 * (x + 2 * y) as f64 + patch + rng.random::<f64>() * 0.08) as f32
        })
    }

    fn run_with(input: &Array2<f32>, params: &DetectabilityParams, tile: usize) -> ArraySink {
        let plan = params.plan(0.01).unwrap();
        let mut sink = ArraySink::default();
        run(
            &mut ArraySource(input.clone()),
            &mut sink,
            &plan,
            tile,
            &mut |_, _| {},
        )
        .unwrap();
        sink
    }

    fn fast_params() -> DetectabilityParams {
        DetectabilityParams {
            sigma_m: 0.1,
            cell_m: 0.1,
            ..Default::default()
        }
    }

    #[test]
    fn tile_size_does_not_change_fast_results() {
        let params = fast_params();
        assert!(params.plan(0.01).unwrap().fast.is_some());
        let input = dsm(97, 83);
        let whole = run_with(&input, &params, 1000);
        assert_eq!(whole.bands[0].dim(), (10, 9));
        for tile in [1, 3, 7, 64] {
            let got = run_with(&input, &params, tile);
            for (a, b) in got.bands.iter().zip(&whole.bands) {
                assert!(
                    a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits()),
                    "tile {tile}"
                );
            }
        }
    }

    /// A source that cannot be reopened: the caller's thread reads.
    struct OneReader(ArraySource);

    impl RowSource for OneReader {
        fn size(&self) -> (usize, usize) {
            self.0.size()
        }
        fn read_window(
            &mut self,
            rows: (usize, usize),
            cols: (usize, usize),
        ) -> Result<Array2<f32>> {
            self.0.read_window(rows, cols)
        }
    }

    #[test]
    fn reading_on_the_callers_thread_gives_the_same_bits() {
        let input = dsm(97, 83);
        let params = fast_params();
        let plan = params.plan(0.01).unwrap();
        let pooled = run_with(&input, &params, 3);
        let mut sink = ArraySink::default();
        let mut source = OneReader(ArraySource(input));
        assert!(source.reopen().is_none());
        run(&mut source, &mut sink, &plan, 3, &mut |_, _| {}).unwrap();
        for (a, b) in sink.bands.iter().zip(&pooled.bands) {
            assert!(a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits()));
        }
    }

    #[test]
    fn fast_path_is_within_tolerance_of_the_exact_one() {
        // Cells of 2500 px, so that one pixel crossing a height is 0.04 points of cover.
        let input = dsm(200, 150);
        let params = DetectabilityParams {
            cell_m: 0.5,
            ..fast_params()
        };
        let fast = run_with(&input, &params, 1000);
        let exact_params = DetectabilityParams {
            exact_gaussian: true,
            ..params
        };
        assert!(exact_params.plan(0.01).unwrap().fast.is_none());
        let exact = run_with(&input, &exact_params, 1000);
        let worst = |band: usize| {
            fast.bands[band]
                .iter()
                .zip(&exact.bands[band])
                .map(|(p, q)| {
                    assert_eq!(p.is_nan(), q.is_nan());
                    if p.is_nan() {
                        0.0
                    } else {
                        (p - q).abs()
                    }
                })
                .fold(0.0f32, f32::max)
        };
        assert!(worst(0) <= 1e-3, "Hv differs by {} m", worst(0));
        for k in 0..4 {
            let f = worst(1 + 2 * k);
            assert!(f <= 0.2, "Fcover band {k} differs by {f} points");
        }
    }
}
