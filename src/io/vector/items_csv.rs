//! CSV detections and truth items: columns `x,y` (points) or `xmin,ymin,xmax,ymax`
//! (boxes), optional `score` (or `confidence`), `class` (or `label`), `id`.
//! Coordinates are WGS84 longitude/latitude unless `--vector-crs` names the CRS.

use std::path::Path;

use crate::error::{Error, Result};
use crate::geometry::items::{Footprint, Item};
use crate::io::vector::read_options::{choose_crs, ReadNotes, ReadOptions};
use crate::io::vector::Reprojector;

fn verr(path: &Path, message: impl Into<String>) -> Error {
    Error::Vector {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// Reads items from a CSV file with a header row.
///
/// # Errors
/// [`Error::Vector`] naming the row and column.
pub fn read_items_csv(path: &Path, opts: ReadOptions) -> Result<(Vec<Item>, ReadNotes)> {
    if !path.exists() {
        return Err(Error::Missing {
            path: path.to_path_buf(),
        });
    }
    let file = std::fs::File::open(path).map_err(|e| verr(path, format!("cannot read: {e}")))?;
    items_from_csv(file, path, opts)
}

/// Parses items from CSV read from `input`; `path` names the source in errors.
///
/// # Errors
/// As [`read_items_csv`].
pub fn items_from_csv(
    input: impl std::io::Read,
    path: &Path,
    opts: ReadOptions,
) -> Result<(Vec<Item>, ReadNotes)> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .flexible(false)
        .from_reader(input);
    let headers: Vec<String> = rdr
        .headers()
        .map_err(|e| verr(path, format!("cannot read the header row: {e}")))?
        .iter()
        .map(|h| h.to_ascii_lowercase())
        .collect();
    let cols = Columns::find(path, &headers)?;
    let (crs, label, check_wgs) = choose_crs(path, None, opts, true)?;
    let label = if check_wgs {
        "WGS84 longitude/latitude (default; CSV has no CRS)".to_string()
    } else {
        label
    };
    let rows = Rows {
        path,
        cols,
        proj: opts.reprojector(&crs)?,
        check_wgs,
        opts,
    };
    let mut notes = ReadNotes {
        crs: label,
        warnings: vec![],
    };
    let mut items = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 2;
        let rec = rec.map_err(|e| verr(path, format!("row {row}: {e}")))?;
        items.push(rows.item(&rec, row)?);
    }
    let unscored = items.iter().filter(|i| i.score.is_none()).count();
    if unscored > 0 {
        notes.warnings.push(format!(
            "{}: {unscored} of {} rows have no score; they are kept whatever --min-score says",
            path.display(),
            items.len()
        ));
    }
    Ok((items, notes))
}

/// Where the header puts each column.
#[derive(Debug, Clone, Copy)]
struct Columns {
    /// `x`, `y` of points.
    xy: (Option<usize>, Option<usize>),
    /// `xmin`, `ymin`, `xmax`, `ymax` of boxes, when all four are there (they win).
    boxed: Option<[usize; 4]>,
    score: Option<usize>,
    class: Option<usize>,
    id: Option<usize>,
}

impl Columns {
    /// The columns of a (lower-cased) header row.
    ///
    /// # Errors
    /// [`Error::Vector`] when it has neither points' nor boxes' coordinates.
    fn find(path: &Path, headers: &[String]) -> Result<Columns> {
        let col = |names: &[&str]| {
            names
                .iter()
                .find_map(|n| headers.iter().position(|h| h == n))
        };
        let xy = (col(&["x"]), col(&["y"]));
        let bx = (
            col(&["xmin"]),
            col(&["ymin"]),
            col(&["xmax"]),
            col(&["ymax"]),
        );
        let boxed = match (xy, bx) {
            (_, (Some(a), Some(b), Some(c), Some(d))) => Some([a, b, c, d]),
            ((Some(_), Some(_)), _) => None,
            _ => {
                return Err(verr(
                    path,
                    format!(
                    "needs columns x,y (points) or xmin,ymin,xmax,ymax (boxes); the header has: {}",
                    crate::text::short(&headers.join(","), 200)
                ),
                ))
            }
        };
        Ok(Columns {
            xy,
            boxed,
            score: col(&["score", "confidence", "conf"]),
            class: col(&["class", "label"]),
            id: col(&["id"]),
        })
    }
}

/// How each row becomes an item: its columns, and the CRS it is read in.
struct Rows<'a> {
    path: &'a Path,
    cols: Columns,
    proj: Reprojector,
    /// WGS84 was assumed: coordinates must be longitude/latitude.
    check_wgs: bool,
    opts: ReadOptions<'a>,
}

impl Rows<'_> {
    /// The item of row `row` (1-based, the header being row 1).
    ///
    /// # Errors
    /// [`Error::Vector`] naming the row and column.
    fn item(&self, rec: &csv::StringRecord, row: usize) -> Result<Item> {
        // The coordinates' errors before the score's.
        let footprint = self.footprint(rec, row)?;
        let score = self.score(rec, row)?;
        let text = |c: Option<usize>| {
            c.and_then(|c| rec.get(c))
                .filter(|s| !s.is_empty())
                .map(str::to_string)
        };
        Ok(Item {
            id: text(self.cols.id).unwrap_or_else(|| (row - 1).to_string()),
            class: text(self.cols.class),
            score,
            footprint,
            feature: row - 1,
        })
    }

    /// The row's point or box, in the target CRS.
    fn footprint(&self, rec: &csv::StringRecord, row: usize) -> Result<Footprint> {
        let path = self.path;
        let num = |c: usize, name: &str| -> Result<f64> {
            let t = rec.get(c).unwrap_or("");
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    verr(
                        path,
                        format!(
                            "row {row}, column {name}: '{}' is not a finite number",
                            crate::text::short(t, 80)
                        ),
                    )
                })
        };
        let (xy, boxed) = (self.cols.xy, self.cols.boxed);
        let mut pts = match boxed {
            Some([a, b, c, d]) => vec![
                (num(a, "xmin")?, num(b, "ymin")?),
                (num(c, "xmax")?, num(d, "ymax")?),
            ],
            None => vec![(num(xy.0.unwrap_or(0), "x")?, num(xy.1.unwrap_or(0), "y")?)],
        };
        if self.check_wgs && pts.iter().any(|p| p.0.abs() > 180.0 || p.1.abs() > 90.0) {
            return Err(verr(path, format!(
                "row {row}: ({}, {}) is not longitude/latitude; CSV has no CRS, so WGS84 was assumed: give it with --vector-crs ({})",
                pts[0].0, pts[0].1, crate::io::vector::read_options::crs_example(self.opts.target)
            )));
        }
        pts = self
            .proj
            .points(&pts)
            .map_err(|e| verr(path, format!("row {row}: cannot be reprojected: {e}")))?;
        Ok(if boxed.is_some() {
            let (a, b) = (pts[0], pts[1]);
            Footprint::Box {
                xmin: a.0.min(b.0),
                ymin: a.1.min(b.1),
                xmax: a.0.max(b.0),
                ymax: a.1.max(b.1),
            }
        } else {
            Footprint::Point {
                x: pts[0].0,
                y: pts[0].1,
            }
        })
    }

    /// The row's score, if it has one.
    ///
    /// # Errors
    /// A score that is not a number in 0–1.
    fn score(&self, rec: &csv::StringRecord, row: usize) -> Result<Option<f64>> {
        match self.cols.score.map(|c| rec.get(c).unwrap_or("")) {
            None | Some("") => Ok(None),
            Some(t) => match t.parse::<f64>() {
                Ok(s) if (0.0..=1.0).contains(&s) => Ok(Some(s)),
                _ => Err(verr(
                    self.path,
                    format!(
                        "row {row}, column score: '{}' is not a number in 0–1",
                        crate::text::short(t, 80)
                    ),
                )),
            },
        }
    }
}
