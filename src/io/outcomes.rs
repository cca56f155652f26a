//! CSV tables of calibration runs: the detector's results (`occlusion_pct`, `detected`,
//! optional `score`, `class`, `file`), the `occlusion.csv` written by `clearsight
//! occlude`, and their join by file name.
//!
//! Column names are matched case-insensitively after trimming; other columns are ignored.
//! Errors name the file, the line (1-based, the header is line 1), the column and the fix.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use crate::calibrate::Outcome;

/// Why a table is unusable.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// The file cannot be read or is not CSV.
    #[error("{path}: cannot read as CSV: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the reader said.
        message: String,
    },
    /// A needed column is absent.
    #[error("{path}: no column '{column}' (columns found: {found}); {hint}")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The missing column.
        column: &'static str,
        /// The header as found.
        found: String,
        /// What the file needs.
        hint: &'static str,
    },
    /// A cell holds an unusable value.
    #[error("{path} line {line}, column '{column}': '{value}' {problem}")]
    Value {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// The column.
        column: &'static str,
        /// The value found.
        value: String,
        /// What is wrong and what is allowed.
        problem: &'static str,
    },
    /// A row cannot be joined.
    #[error("{path} line {line}: {message}")]
    Join {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: u64,
        /// What is wrong, and the fix.
        message: String,
    },
}

impl TableError {
    /// The [`TableError::Value`] of a cell of `rec` in `path`: what a row's reader
    /// calls with the column, the value found and the problem.
    pub fn value_at<'a>(
        path: &'a Path,
        rec: &csv::StringRecord,
    ) -> impl Fn(&'static str, &str, &'static str) -> TableError + 'a {
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        move |column, value, problem| TableError::Value {
            path: path.to_path_buf(),
            line,
            column,
            value: value.to_string(),
            problem,
        }
    }
}

/// One row of a detector results table.
#[derive(Debug, Clone, PartialEq)]
pub struct ResultRow {
    /// 1-based line in the file.
    pub line: u64,
    /// Image file name, when the table has a `file` column.
    pub file: Option<String>,
    /// Occlusion in percent, when the table has an `occlusion_pct` column.
    pub occlusion_pct: Option<f64>,
    /// Whether the detector found the object.
    pub detected: bool,
    /// Detector confidence, when given.
    pub score: Option<f64>,
    /// Object class, when the table has a `class` column.
    pub class: Option<String>,
}

const RESULTS_HINT: &str = "a results table needs columns occlusion_pct (0-100) and detected (0 or 1), optionally score, class and file; or file and detected with --occlusion occlusion.csv";

/// A table's header, names lowercased.
pub(crate) struct Header {
    names: Vec<String>,
}

impl Header {
    /// The column names, lowercased, in file order.
    pub(crate) fn names(&self) -> &[String] {
        &self.names
    }

    /// The position of a column.
    pub(crate) fn find(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The position of a column that must be there.
    pub(crate) fn require(
        &self,
        path: &Path,
        column: &'static str,
        hint: &'static str,
    ) -> Result<usize, TableError> {
        self.find(column).ok_or_else(|| TableError::MissingColumn {
            path: path.to_path_buf(),
            column,
            found: self.names.join(", "),
            hint,
        })
    }
}

/// Opens a CSV table and reads its header.
pub(crate) fn open(path: &Path) -> Result<(csv::Reader<std::fs::File>, Header), TableError> {
    let err = |message: String| TableError::Read {
        path: path.to_path_buf(),
        message,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_path(path)
        .map_err(|e| err(e.to_string()))?;
    let names = rdr
        .headers()
        .map_err(|e| err(e.to_string()))?
        .iter()
        .map(|h| h.trim_start_matches('\u{feff}').to_ascii_lowercase())
        .collect();
    Ok((rdr, Header { names }))
}

fn percent(path: &Path, line: u64, text: &str) -> Result<f64, TableError> {
    match text.parse::<f64>() {
        Ok(v) if (0.0..=100.0).contains(&v) => Ok(v),
        _ => Err(TableError::Value {
            path: path.to_path_buf(),
            line,
            column: "occlusion_pct",
            value: text.to_string(),
            problem: "is not a percentage: give a number from 0 to 100",
        }),
    }
}

/// Reads a detector results table. `occlusion_pct` is required unless
/// `occlusion_from_join` (then `file` is required instead, and `occlusion_pct` ignored).
///
/// # Errors
/// [`TableError`] naming the file, line and column: a missing column, `detected` not 0
/// or 1, `occlusion_pct` outside 0–100, a `score` that is not a number.
pub fn read_results(path: &Path, occlusion_from_join: bool) -> Result<Vec<ResultRow>, TableError> {
    let (mut rdr, header) = open(path)?;
    let detected = header.require(path, "detected", RESULTS_HINT)?;
    let (occ, file) = if occlusion_from_join {
        (None, Some(header.require(path, "file", "to join with --occlusion, the results need a file column naming each image as in occlusion.csv")?))
    } else {
        (
            Some(header.require(path, "occlusion_pct", RESULTS_HINT)?),
            header.find("file"),
        )
    };
    let (score, class) = (header.find("score"), header.find("class"));
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| TableError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let cell = |i: usize| rec.get(i).unwrap_or("");
        let bad = TableError::value_at(path, &rec);
        let det = match cell(detected) {
            "0" => false,
            "1" => true,
            other => return Err(bad("detected", other, "must be 0 (missed) or 1 (detected)")),
        };
        let occlusion_pct = occ.map(|i| percent(path, line, cell(i))).transpose()?;
        let score =
            match score.map(cell).filter(|s| !s.is_empty()) {
                Some(s) => Some(s.parse::<f64>().ok().filter(|v| v.is_finite()).ok_or_else(
                    || {
                        bad(
                            "score",
                            s,
                            "is not a number: give the detector's confidence, or leave it empty",
                        )
                    },
                )?),
                None => None,
            };
        let file = file.map(|i| cell(i).to_string());
        if file.as_deref() == Some("") && occlusion_from_join {
            return Err(bad(
                "file",
                "",
                "is empty: name the image this row is about",
            ));
        }
        rows.push(ResultRow {
            line,
            file,
            occlusion_pct,
            detected: det,
            score,
            class: class.map(|i| cell(i).to_string()),
        });
    }
    Ok(rows)
}

/// The key a file is joined on: its final path component.
pub fn join_key(file: &str) -> String {
    let f = file.replace('\\', "/");
    f.rsplit('/').next().unwrap_or(&f).to_string()
}

/// Reads `occlusion.csv` (columns `file`, `occlusion_pct`) into file name → (occlusion, line).
///
/// # Errors
/// [`TableError`] for a missing column, a bad percentage, or a file named twice.
pub fn read_occlusion(path: &Path) -> Result<HashMap<String, (f64, u64)>, TableError> {
    let (mut rdr, header) = open(path)?;
    let hint = "give the occlusion.csv written by `clearsight occlude`";
    let file = header.require(path, "file", hint)?;
    let occ = header.require(path, "occlusion_pct", hint)?;
    let mut map = HashMap::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| TableError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let key = join_key(rec.get(file).unwrap_or(""));
        let v = percent(path, line, rec.get(occ).unwrap_or(""))?;
        if let Some((_, first)) = map.insert(key.clone(), (v, line)) {
            return Err(TableError::Join {
                path: path.to_path_buf(),
                line,
                message: format!(
                    "file '{key}' already appears on line {first}: each image must appear once"
                ),
            });
        }
    }
    Ok(map)
}

/// Joins results (with `file`) to occlusions by file name.
///
/// # Errors
/// [`TableError::Join`] for a result whose file is not in the occlusion table, or an
/// image with two result rows.
pub fn join(
    results_path: &Path,
    rows: &[ResultRow],
    occlusion: &HashMap<String, (f64, u64)>,
    occlusion_path: &Path,
) -> Result<Vec<Outcome>, TableError> {
    let mut seen: HashMap<String, u64> = HashMap::new();
    let mut out = Vec::with_capacity(rows.len());
    for r in rows {
        let key = join_key(r.file.as_deref().unwrap_or(""));
        let err = |message: String| TableError::Join {
            path: results_path.to_path_buf(),
            line: r.line,
            message,
        };
        if let Some(first) = seen.insert(key.clone(), r.line) {
            return Err(err(format!("image '{key}' already has a result on line {first}: give one row per image, detected = 1 if any box found the object")));
        }
        let (occ, _) = occlusion.get(&key).ok_or_else(|| err(format!("image '{key}' is not in {}: check the file names, or pass the occlusion.csv of the same run", occlusion_path.display())))?;
        out.push(Outcome {
            occlusion_pct: *occ,
            detected: r.detected,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn results_are_read_and_checked() {
        let d = tempfile::tempdir().unwrap();
        let p = write(d.path(), "r.csv", "File, Occlusion_pct ,detected,score,class\na.png,12.5,1,0.8,PFM-1\nb.png,90,0,,PFM-1\n");
        let rows = read_results(&p, false).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            (
                rows[0].line,
                rows[0].occlusion_pct,
                rows[0].detected,
                rows[0].score
            ),
            (2, Some(12.5), true, Some(0.8))
        );
        assert_eq!(
            (rows[1].score, rows[1].class.as_deref()),
            (None, Some("PFM-1"))
        );
        let cases = [
            ("occlusion_pct\n5\n", "'detected'"),
            ("detected\n1\n", "'occlusion_pct'"),
            ("occlusion_pct,detected\n5,2\n", "line 2, column 'detected'"),
            (
                "occlusion_pct,detected\n5,1\n101,0\n",
                "line 3, column 'occlusion_pct'",
            ),
            ("occlusion_pct,detected\n-1,0\n", "0 to 100"),
            ("occlusion_pct,detected,score\n5,1,high\n", "column 'score'"),
        ];
        for (text, want) in cases {
            let p = write(d.path(), "bad.csv", text);
            let e = read_results(&p, false).unwrap_err().to_string();
            assert!(e.contains("bad.csv") && e.contains(want), "{want}: {e}");
        }
    }

    #[test]
    fn join_by_file_name() {
        let d = tempfile::tempdir().unwrap();
        let occ = write(
            d.path(),
            "occlusion.csv",
            "file,base_image,occlusion_pct\nx_00001.png,x.png,10\nx_00002.png,x.png,55.5\n",
        );
        let res = write(
            d.path(),
            "r.csv",
            "file,detected\nimages/x_00002.png,0\nx_00001.png,1\n",
        );
        let map = read_occlusion(&occ).unwrap();
        let rows = read_results(&res, true).unwrap();
        let o = join(&res, &rows, &map, &occ).unwrap();
        assert_eq!(
            o,
            [
                Outcome {
                    occlusion_pct: 55.5,
                    detected: false
                },
                Outcome {
                    occlusion_pct: 10.0,
                    detected: true
                }
            ]
        );
        let res = write(d.path(), "r2.csv", "file,detected\nx_00003.png,0\n");
        let e = join(&res, &read_results(&res, true).unwrap(), &map, &occ)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("r2.csv line 2") && e.contains("x_00003.png"),
            "{e}"
        );
        let res = write(
            d.path(),
            "r3.csv",
            "file,detected\nx_00001.png,0\nx_00001.png,1\n",
        );
        let e = join(&res, &read_results(&res, true).unwrap(), &map, &occ)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("line 2"), "{e}");
        let dup = write(d.path(), "o2.csv", "file,occlusion_pct\na,1\na,2\n");
        assert!(read_occlusion(&dup)
            .unwrap_err()
            .to_string()
            .contains("line 3"));
    }
}
