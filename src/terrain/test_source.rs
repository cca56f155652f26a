//! A DSM in memory for the terrain tests, with storage blocks, a refusal to reopen, a
//! failing read and a log of the windows read, as a test needs.

use std::sync::{Arc, Mutex};

use ndarray::{s, Array2};

use super::RowSource;
use crate::error::{Error, Result};

/// The windows `(rows, cols)` read.
pub type Log = Arc<Mutex<Vec<((usize, usize), (usize, usize))>>>;

/// A source with storage blocks of `block_rows` rows, which may refuse to reopen,
/// fails every read that reaches below row `fail_from` and records its reads in `log`.
pub struct TestSource {
    /// The DSM.
    pub data: Array2<f32>,
    /// Rows of a storage block.
    pub block_rows: usize,
    /// Whether [`RowSource::reopen`] makes another reader (sharing `log`).
    pub reopen: bool,
    /// Reads reaching below this row fail.
    pub fail_from: usize,
    /// Where reads are recorded.
    pub log: Option<Log>,
}

impl TestSource {
    /// `data` in blocks of one row, reopening, never failing, not logged.
    pub fn new(data: Array2<f32>) -> Self {
        TestSource {
            data,
            block_rows: 1,
            reopen: true,
            fail_from: usize::MAX,
            log: None,
        }
    }
}

impl RowSource for TestSource {
    fn size(&self) -> (usize, usize) {
        (self.data.ncols(), self.data.nrows())
    }
    fn read_window(&mut self, rows: (usize, usize), cols: (usize, usize)) -> Result<Array2<f32>> {
        if let Some(log) = &self.log {
            log.lock().unwrap().push((rows, cols));
        }
        if rows.1 > self.fail_from {
            return Err(Error::parameter("row", rows.1, "test failure"));
        }
        Ok(self
            .data
            .slice(s![rows.0..rows.1, cols.0..cols.1])
            .to_owned())
    }
    fn block_rows(&self) -> usize {
        self.block_rows
    }
    fn reopen(&self) -> Option<Box<dyn RowSource + Send>> {
        self.reopen.then(|| {
            Box::new(TestSource {
                data: self.data.clone(),
                log: self.log.clone(),
                ..*self
            }) as Box<dyn RowSource + Send>
        })
    }
}
