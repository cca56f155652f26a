//! CSV detections and truth items: columns `x,y` (points) or `xmin,ymin,xmax,ymax`
//! (boxes), optional `score` (or `confidence`), `class` (or `label`), `id`.
//! Coordinates are WGS84 longitude/latitude unless `--vector-crs` names the CRS.

use std::path::Path;

use crate::error::{Error, Result};
use crate::geometry::items::{Footprint, Item};
use crate::io::vector::read_options::{choose_crs, ReadNotes, ReadOptions};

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
    let col = |names: &[&str]| {
        names
            .iter()
            .find_map(|n| headers.iter().position(|h| h == n))
    };
    let (xy, bx) = (
        (col(&["x"]), col(&["y"])),
        (
            col(&["xmin"]),
            col(&["ymin"]),
            col(&["xmax"]),
            col(&["ymax"]),
        ),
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
    let (score_c, class_c, id_c) = (
        col(&["score", "confidence", "conf"]),
        col(&["class", "label"]),
        col(&["id"]),
    );
    let (crs, label, check_wgs) = choose_crs(path, None, opts, true)?;
    let label = if check_wgs {
        "WGS84 longitude/latitude (default; CSV has no CRS)".to_string()
    } else {
        label
    };
    let proj = opts.reprojector(&crs)?;
    let mut notes = ReadNotes {
        crs: label,
        warnings: vec![],
    };
    let mut items = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let row = i + 2;
        let rec = rec.map_err(|e| verr(path, format!("row {row}: {e}")))?;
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
        let mut pts = match boxed {
            Some([a, b, c, d]) => vec![
                (num(a, "xmin")?, num(b, "ymin")?),
                (num(c, "xmax")?, num(d, "ymax")?),
            ],
            None => vec![(num(xy.0.unwrap_or(0), "x")?, num(xy.1.unwrap_or(0), "y")?)],
        };
        if check_wgs && pts.iter().any(|p| p.0.abs() > 180.0 || p.1.abs() > 90.0) {
            return Err(verr(path, format!(
                "row {row}: ({}, {}) is not longitude/latitude; CSV has no CRS, so WGS84 was assumed: give it with --vector-crs ({})",
                pts[0].0, pts[0].1, crate::io::vector::read_options::crs_example(opts.target)
            )));
        }
        pts = proj
            .points(&pts)
            .map_err(|e| verr(path, format!("row {row}: cannot be reprojected: {e}")))?;
        let footprint = if boxed.is_some() {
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
        };
        let score = match score_c.map(|c| rec.get(c).unwrap_or("")) {
            None | Some("") => None,
            Some(t) => match t.parse::<f64>() {
                Ok(s) if (0.0..=1.0).contains(&s) => Some(s),
                _ => {
                    return Err(verr(
                        path,
                        format!(
                            "row {row}, column score: '{}' is not a number in 0–1",
                            crate::text::short(t, 80)
                        ),
                    ))
                }
            },
        };
        let text = |c: Option<usize>| {
            c.and_then(|c| rec.get(c))
                .filter(|s| !s.is_empty())
                .map(str::to_string)
        };
        items.push(Item {
            id: text(id_c).unwrap_or_else(|| (row - 1).to_string()),
            class: text(class_c),
            score,
            footprint,
            feature: row - 1,
        });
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
