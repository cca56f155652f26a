//! Aggregated field results: one row per site or environment with its mean predicted
//! detectability, mean Hv, and the items found of those present (the paper's Table 1 is
//! one such table). Header (case-insensitive): `name,predicted,hv_m,found,present`, and
//! optionally `class`: the object class the row's items are (a class of the model);
//! without it every row is the model's default class.

use std::path::Path;

use crate::io::outcomes::{open, TableError};
use crate::model::RecallModel;

/// One row of a field table.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldRow {
    /// 1-based line in the file.
    pub line: u64,
    /// Site or environment name.
    pub name: String,
    /// Mean predicted detectability, 0–1.
    pub predicted: f64,
    /// Mean Hv, metres.
    pub hv_m: f64,
    /// Items found.
    pub found: u32,
    /// Items present.
    pub present: u32,
    /// The row's class, when the table has a `class` column.
    pub class: Option<String>,
}

const HINT: &str = "a field table needs columns name, predicted (mean detectability 0-1), hv_m (mean Hv in metres), found and present (item counts)";

/// Reads a field table.
///
/// # Errors
/// [`TableError`] naming the file, line and column: a missing column, a prediction
/// outside 0–1, counts that are not whole numbers, more found than present, none
/// present, a repeated name, or no row at all.
pub fn read_field_table(path: &Path) -> Result<Vec<FieldRow>, TableError> {
    let (mut rdr, header) = open(path)?;
    let col = |c: &'static str| header.require(path, c, HINT);
    let cols = Columns {
        name: col("name")?,
        pred: col("predicted")?,
        hv: col("hv_m")?,
        found: col("found")?,
        present: col("present")?,
        class: header.find("class"),
    };
    let mut rows: Vec<FieldRow> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| TableError::Read {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let row = read_row(path, &rec, &cols, &rows)?;
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(TableError::Join {
            path: path.to_path_buf(),
            line: 1,
            message: "the table has no rows".into(),
        });
    }
    Ok(rows)
}

/// Where a field table's columns are.
struct Columns {
    name: usize,
    pred: usize,
    hv: usize,
    found: usize,
    present: usize,
    class: Option<usize>,
}

/// One record of a field table, after the rows `earlier` (whose names it must not
/// repeat).
///
/// # Errors
/// [`TableError::Value`] naming the line, column and fix.
fn read_row(
    path: &Path,
    rec: &csv::StringRecord,
    cols: &Columns,
    earlier: &[FieldRow],
) -> Result<FieldRow, TableError> {
    let line = rec.position().map(|p| p.line()).unwrap_or(0);
    let cell = |i: usize| rec.get(i).unwrap_or("");
    let bad = TableError::value_at(path, rec);
    let predicted = cell(cols.pred)
        .parse::<f64>()
        .ok()
        .filter(|v| (0.0..=1.0).contains(v))
        .ok_or_else(|| bad("predicted", cell(cols.pred), "is not a detectability: give the mean predicted detectability as a fraction 0-1 (0.97, not 97)"))?;
    let hv_m = cell(cols.hv)
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite() && (0.0..10.0).contains(v))
        .ok_or_else(|| {
            bad(
                "hv_m",
                cell(cols.hv),
                "is not a vegetation height: give the mean Hv in metres (0.033 for 3.3 cm)",
            )
        })?;
    let count = |i: usize, column| {
        cell(i)
            .parse::<u32>()
            .map_err(|_| bad(column, cell(i), "is not a whole number of items"))
    };
    let (f, p) = (count(cols.found, "found")?, count(cols.present, "present")?);
    if p == 0 {
        return Err(bad(
            "present",
            cell(cols.present),
            "is 0: a row needs items present",
        ));
    }
    if f > p {
        return Err(bad("found", cell(cols.found), "is more than present"));
    }
    let n = cell(cols.name).to_string();
    if n.is_empty() {
        return Err(bad("name", "", "is empty: name the site or environment"));
    }
    if earlier.iter().any(|r| r.name == n) {
        return Err(bad(
            "name",
            &n,
            "repeats an earlier row's name: give each row its own",
        ));
    }
    let class = match cols.class.map(cell) {
        Some("") => {
            return Err(bad(
                "class",
                "",
                "is empty: name the row's object class, as the model names it",
            ))
        }
        c => c.map(str::to_string),
    };
    Ok(FieldRow {
        line,
        name: n,
        predicted,
        hv_m,
        found: f,
        present: p,
        class,
    })
}

/// The class each row's items belong to, as an index into `model`'s classes: the row's
/// `class` cell when the table has one, else the model's default class.
///
/// # Errors
/// [`TableError::Join`] naming the file, line and column when a row names a class the
/// model does not have (or the model's default class is not one of its classes).
pub fn row_classes(
    path: &Path,
    rows: &[FieldRow],
    model: &RecallModel,
) -> Result<Vec<usize>, TableError> {
    let names: Vec<&str> = model.classes.iter().map(|c| c.name.as_str()).collect();
    rows.iter()
        .map(|r| {
            let name = r.class.as_deref().unwrap_or(&model.default_class);
            names.iter().position(|&c| c == name).ok_or_else(|| TableError::Join {
                path: path.to_path_buf(),
                line: r.line,
                message: match &r.class {
                    Some(c) => format!(
                        "column 'class': '{}' is not a class of the model ({}); name one of them, or leave the column out for the model's default class ({})",
                        crate::text::short(c, 40),
                        names.join(", "),
                        model.default_class
                    ),
                    None => format!(
                        "the model's default class '{}' is not one of its classes ({}); add a 'class' column naming each row's class, or fix the model's default_class",
                        model.default_class,
                        names.join(", ")
                    ),
                },
            })
        })
        .collect()
}
