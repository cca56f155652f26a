//! A programme's site list for `clearsight batch`: one row per site with its name and
//! input files, paths relative to the CSV's folder. Header (case-insensitive):
//! `name,dsm,detections,zones,truth,orthomosaic,model`; `name`, `detections` and one of
//! `dsm` or `detectability` are needed, the others may be absent or left empty.
//!
//! A site's name becomes its output folder, so names must be usable as one folder name
//! and distinct (also when case is ignored, for case-insensitive file systems).

use std::path::Path;

use crate::io::outcomes::{open, Header, TableError};

/// The columns a site list may have.
pub const COLUMNS: [&str; 8] = [
    "name",
    "dsm",
    "detectability",
    "detections",
    "zones",
    "truth",
    "orthomosaic",
    "model",
];

const HINT: &str = "a site list needs columns name, detections and dsm (or detectability), and may have zones, truth, orthomosaic and model; paths are relative to the CSV's folder";

/// One site of the list.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SiteRow {
    /// 1-based line in the file.
    pub line: u64,
    /// The site's name: its output folder's name.
    pub name: String,
    /// Each input as (column, path as written), in [`COLUMNS`] order, empty cells left out.
    pub files: Vec<(&'static str, String)>,
}

impl SiteRow {
    /// The path in `column`, as written.
    pub fn file(&self, column: &str) -> Option<&str> {
        self.files
            .iter()
            .find(|(c, _)| *c == column)
            .map(|(_, p)| p.as_str())
    }

    /// What is wrong with the row's inputs, looked for relative to `base`: an empty
    /// needed cell or a file that is not there. `None` when the site can run.
    pub fn problem(&self, base: &Path) -> Option<String> {
        if self.file("detections").is_none() {
            return Some("column detections: empty; give the detector's output file".into());
        }
        match (self.file("dsm"), self.file("detectability")) {
            (None, None) => {
                return Some(
                    "columns dsm and detectability: both empty; give the site's DSM".into(),
                )
            }
            (Some(_), Some(_)) => {
                return Some("columns dsm and detectability: give one, not both".into())
            }
            _ => {}
        }
        self.files.iter().find_map(|(c, p)| {
            let at = base.join(p);
            if at.is_dir() {
                return Some(format!("column {c}: {p} is a folder; give a file"));
            }
            (!at.is_file()).then(|| {
                format!(
                    "column {c}: no such file {p} (looked for {}; paths are relative to the CSV's folder)",
                    at.display()
                )
            })
        })
    }
}

/// Why a name cannot be a site's folder; `None` when it can.
fn bad_name(name: &str) -> Option<&'static str> {
    if name.is_empty() {
        Some("is empty: every site needs a name, its output folder's")
    } else if name.starts_with('.') {
        Some("starts with '.': give a name that can be a visible folder name")
    } else if name.contains(['/', '\\']) {
        Some("holds a path separator: a name is one folder name, not a path")
    } else if name.chars().any(|c| c.is_control()) {
        Some("holds a control character: give a printable name")
    } else if name.len() > 200 {
        Some("is longer than 200 bytes: give a shorter name")
    } else {
        None
    }
}

/// Each input column present: its name and position.
type InputColumns = Vec<(&'static str, usize)>;

/// The columns of a site list's header: the name's, and every input's in [`COLUMNS`]
/// order.
///
/// # Errors
/// [`TableError`]: an unknown or repeated column, a needed one missing.
fn columns(path: &Path, header: &Header) -> Result<(usize, InputColumns), TableError> {
    if let Some(unknown) = header
        .names()
        .iter()
        .find(|n| !COLUMNS.contains(&n.as_str()))
    {
        return Err(TableError::Read {
            path: path.to_path_buf(),
            message: format!("unknown column '{unknown}'; {HINT}"),
        });
    }
    let names = header.names();
    if let Some((i, n)) = names
        .iter()
        .enumerate()
        .find(|(i, n)| names[..*i].contains(n))
    {
        return Err(TableError::Read {
            path: path.to_path_buf(),
            message: format!(
                "column '{n}' appears twice (column {}); give each column once",
                i + 1
            ),
        });
    }
    let name_col = header.require(path, "name", HINT)?;
    header.require(path, "detections", HINT)?;
    if header.find("dsm").is_none() && header.find("detectability").is_none() {
        header.require(path, "dsm", HINT)?;
    }
    let cols: Vec<(&'static str, usize)> = COLUMNS
        .iter()
        .filter(|c| **c != "name")
        .filter_map(|c| header.find(c).map(|i| (*c, i)))
        .collect();
    Ok((name_col, cols))
}

/// Reads a site list.
///
/// # Errors
/// [`TableError`] naming the file, line and column: an unknown or missing column, a
/// name that cannot be a folder name, a repeated name, or no row at all.
pub fn read_sites(path: &Path) -> Result<Vec<SiteRow>, TableError> {
    let (mut rdr, header) = open(path)?;
    let (name_col, cols) = columns(path, &header)?;
    let mut rows: Vec<SiteRow> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| TableError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        let name = rec.get(name_col).unwrap_or("").to_string();
        if let Some(problem) = bad_name(&name) {
            return Err(TableError::Value {
                path: path.to_path_buf(),
                line,
                column: "name",
                value: name,
                problem,
            });
        }
        if let Some(first) = rows
            .iter()
            .find(|r| r.name.to_lowercase() == name.to_lowercase())
        {
            return Err(TableError::Join {
                path: path.to_path_buf(),
                line,
                message: format!(
                    "site name '{name}' repeats the one on line {} ('{}'); each site needs its own name, which is its output folder",
                    first.line, first.name
                ),
            });
        }
        let files = cols
            .iter()
            .filter_map(|&(c, i)| {
                let v = rec.get(i).unwrap_or("");
                (!v.is_empty()).then(|| (c, v.to_string()))
            })
            .collect();
        rows.push(SiteRow { line, name, files });
    }
    if rows.is_empty() {
        return Err(TableError::Read {
            path: path.to_path_buf(),
            message: format!("no site rows; {HINT}"),
        });
    }
    Ok(rows)
}

/// Which of `n` shards runs the site in row `index` (0-based): round robin, so that
/// shards get sites in turn and an appended row never moves an earlier one.
pub fn shard_of(index: usize, n: usize) -> usize {
    index % n + 1
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, text: &str) -> std::path::PathBuf {
        let p = dir.join("sites.csv");
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_rows_with_optional_columns_and_names_missing_files() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("a.tif"), "").unwrap();
        std::fs::write(dir.path().join("a.geojson"), "").unwrap();
        let p = write(
            dir.path(),
            "Name,DSM,detections,zones\nnorth,a.tif,a.geojson,\nsouth,b.tif,a.geojson,z.geojson\n",
        );
        let rows = read_sites(&p).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].name, "north");
        assert_eq!(rows[0].line, 2);
        assert_eq!(rows[0].file("zones"), None);
        assert_eq!(rows[0].problem(dir.path()), None);
        let p1 = rows[1].problem(dir.path()).unwrap();
        assert!(p1.contains("column dsm: no such file b.tif"), "{p1}");
    }

    #[test]
    fn bad_lists_are_refused_with_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_sites(&write(dir.path(), "name,dsm,detections,colour\n")).unwrap_err();
        assert!(e.to_string().contains("unknown column 'colour'"), "{e}");
        let e = read_sites(&write(dir.path(), "name,dsm\nx,a.tif\n")).unwrap_err();
        assert!(e.to_string().contains("no column 'detections'"), "{e}");
        let e = read_sites(&write(dir.path(), "name,dsm,detections\na,x,y\nA,x,y\n")).unwrap_err();
        assert!(
            e.to_string().contains("line 3") && e.to_string().contains("repeats"),
            "{e}"
        );
        for bad in ["../up", ".hidden", ""] {
            let e = read_sites(&write(
                dir.path(),
                &format!("name,dsm,detections\n\"{bad}\",x,y\n"),
            ))
            .unwrap_err();
            assert!(e.to_string().contains("column 'name'"), "{bad}: {e}");
        }
        let e = read_sites(&write(dir.path(), "name,dsm,dsm,detections\nx,a,b,c\n")).unwrap_err();
        assert!(e.to_string().contains("'dsm' appears twice"), "{e}");
        let rows = read_sites(&write(dir.path(), "name,dsm,detections\nx,.,a\n")).unwrap();
        let p = rows[0].problem(dir.path()).unwrap();
        assert!(p.contains("is a folder"), "{p}");
        let e = read_sites(&write(dir.path(), "name,dsm,detections\n")).unwrap_err();
        assert!(e.to_string().contains("no site rows"), "{e}");
    }

    #[test]
    fn shards_take_rows_in_turn_and_cover_each_once() {
        let n = 3;
        let mut seen = [0; 10];
        for shard in 1..=n {
            for (i, s) in seen.iter_mut().enumerate() {
                if shard_of(i, n) == shard {
                    *s += 1;
                }
            }
        }
        assert!(seen.iter().all(|&c| c == 1));
        assert_eq!(shard_of(4, 3), 2);
    }
}
