//! The horizontal pass's results for a run of rows, stored by column chunk so that the
//! vertical pass reads along memory.
//!
//! Rows of a strip lie a page or more apart in a row-major buffer, so a pass down its
//! columns touches a new page at every row; here chunk `k` holds its [`CHUNK`] columns of
//! every row together (`cap` rows of `CHUNK` values), so the vertical pass over a chunk
//! streams through one contiguous block.

/// Columns per chunk.
pub const CHUNK: usize = 64;

/// Filtered values and filtered nodata indicators of rows `0..rows` (of at most `cap`),
/// `width` columns, by chunk of [`CHUNK`] columns.
#[derive(Debug, Default)]
pub struct RowsByChunk {
    /// Rows held.
    pub rows: usize,
    /// Rows each chunk has room for.
    pub cap: usize,
    /// Columns.
    pub width: usize,
    /// Filtered values: chunk `k`, row `r`, column `c` at `(k·cap + r)·CHUNK + c`.
    pub values: Vec<f32>,
    /// Filtered nodata indicators, laid out as `values`; meaningful only in rows marked
    /// in `dirty` (the others are exactly zero and are not written).
    pub nodata: Vec<f32>,
    /// Per row: whether nodata lies within the filter's reach.
    pub dirty: Vec<bool>,
}

/// One task's rows of every chunk: values, nodata indicators and dirty flags.
pub type TaskRows<'a> = (Vec<&'a mut [f32]>, Vec<&'a mut [f32]>, &'a mut [bool]);

impl RowsByChunk {
    /// Empty, with room for `cap` rows of `width` columns (reusing `self`'s allocations).
    pub fn reset(&mut self, cap: usize, width: usize) {
        let n = width.div_ceil(CHUNK) * cap * CHUNK;
        super::pages::resize(&mut self.values, n, 0.0);
        super::pages::resize(&mut self.nodata, n, 0.0);
        self.dirty.clear();
        self.dirty.resize(cap, false);
        (self.rows, self.cap, self.width) = (0, cap, width);
    }

    /// Chunks across.
    pub fn chunks(&self) -> usize {
        self.width.div_ceil(CHUNK)
    }

    /// Columns of chunk `k`.
    pub fn chunk_width(&self, k: usize) -> usize {
        CHUNK.min(self.width - k * CHUNK)
    }

    /// Row `r` of chunk `k`'s values.
    pub fn value_row(&self, k: usize, r: usize) -> &[f32] {
        let at = (k * self.cap + r) * CHUNK;
        &self.values[at..at + self.chunk_width(k)]
    }

    /// Row `r` of chunk `k`'s nodata indicators, `None` when the row is clean (zeros).
    pub fn nodata_row(&self, k: usize, r: usize) -> Option<&[f32]> {
        let at = (k * self.cap + r) * CHUNK;
        self.dirty[r].then(|| &self.nodata[at..at + self.chunk_width(k)])
    }

    /// Drops the first `k` rows.
    pub fn drop_front(&mut self, k: usize) {
        let (cap, keep) = (self.cap, self.rows - k);
        for c in 0..self.chunks() {
            let base = c * cap * CHUNK;
            let (from, to) = (base + k * CHUNK, base + self.rows * CHUNK);
            self.values.copy_within(from..to, base);
            self.nodata.copy_within(from..to, base);
        }
        self.dirty.copy_within(k..self.rows, 0);
        self.rows = keep;
    }

    /// Room for rows `rows..rows + n`, split at `bounds` (row offsets from `rows`,
    /// increasing, the last one `n`): one [`TaskRows`] per task. Adds the rows.
    pub fn append(&mut self, bounds: &[usize]) -> Vec<TaskRows<'_>> {
        let n = *bounds.last().unwrap_or(&0);
        assert!(self.rows + n <= self.cap, "rows beyond the chunks' room");
        let (base, cap, chunks) = (self.rows, self.cap, self.chunks());
        self.rows += n;
        let mut tasks: Vec<TaskRows<'_>> = Vec::with_capacity(bounds.len());
        let (mut dirty, mut lo) = (&mut self.dirty[base..base + n], 0);
        for &hi in bounds {
            let (d, rest) = std::mem::take(&mut dirty).split_at_mut(hi - lo);
            dirty = rest;
            tasks.push((Vec::with_capacity(chunks), Vec::with_capacity(chunks), d));
            lo = hi;
        }
        for (buf, which) in [(&mut self.values, 0), (&mut self.nodata, 1)] {
            for chunk in buf.chunks_mut(cap * CHUNK).take(chunks) {
                let mut rest = &mut chunk[base * CHUNK..(base + n) * CHUNK];
                let mut lo = 0;
                for (task, &hi) in tasks.iter_mut().zip(bounds) {
                    let (part, r) = std::mem::take(&mut rest).split_at_mut((hi - lo) * CHUNK);
                    rest = r;
                    if which == 0 {
                        task.0.push(part);
                    } else {
                        task.1.push(part);
                    }
                    lo = hi;
                }
            }
        }
        tasks
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn appended_rows_land_where_rows_are_read_and_survive_a_drop() {
        let mut h = RowsByChunk::default();
        let width = CHUNK + 5; // a full chunk and a narrow one
        h.reset(10, width);
        // Two appends (3 + 2 rows, then 4) with each row's value = row · 1000 + column.
        for (first, bounds) in [(0usize, vec![3, 5]), (5, vec![4])] {
            let mut tasks = h.append(&bounds);
            let mut row0 = first;
            let mut lo = 0;
            for ((vals, nod, dirty), &hi) in tasks.iter_mut().zip(&bounds) {
                for (k, (v, n)) in vals.iter_mut().zip(nod.iter_mut()).enumerate() {
                    for r in 0..hi - lo {
                        for c in 0..CHUNK {
                            let col = k * CHUNK + c;
                            v[r * CHUNK + c] = ((row0 + r) * 1000 + col) as f32;
                            n[r * CHUNK + c] = -(((row0 + r) * 1000 + col) as f32);
                        }
                    }
                }
                for (r, d) in dirty.iter_mut().enumerate() {
                    *d = (row0 + r) % 2 == 1;
                }
                row0 += hi - lo;
                lo = hi;
            }
        }
        assert_eq!(h.rows, 9);
        h.drop_front(4);
        assert_eq!(h.rows, 5);
        for r in 0..5 {
            for k in 0..h.chunks() {
                let want: Vec<f32> = (0..h.chunk_width(k))
                    .map(|c| (((r + 4) * 1000) + k * CHUNK + c) as f32)
                    .collect();
                assert_eq!(h.value_row(k, r), &want[..]);
                match h.nodata_row(k, r) {
                    Some(n) => {
                        assert_eq!((r + 4) % 2, 1);
                        assert_eq!(n[0], -want[0]);
                    }
                    None => assert_eq!((r + 4) % 2, 0),
                }
            }
        }
    }
}
