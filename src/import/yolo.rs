//! YOLO's text outputs: one label file per image, one box per line as
//! `class cx cy w h [confidence]`, coordinates normalised to the image's width and
//! height (what Ultralytics writes with `save_txt=True, save_conf=True`), and the class
//! names of a `data.yaml` (`names: [a, b]` or `names: {0: a, 1: b}`) or a names file
//! (one name per line, as `classes.txt` / `coco.names`).

use yaml_rust2::{Yaml, YamlLoader};

/// One line of a label file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YoloBox {
    /// Class index into the names.
    pub class: usize,
    /// Centre and size, as fractions of the image's width and height.
    pub cx: f64,
    /// Centre, fraction of the height from the top.
    pub cy: f64,
    /// Width, fraction of the image's width.
    pub w: f64,
    /// Height, fraction of the image's height.
    pub h: f64,
    /// Confidence, when written.
    pub conf: Option<f64>,
    /// 1-based line number, for messages.
    pub line: usize,
}

impl YoloBox {
    /// Pixel box `(left, top, right, bottom)` in an image of `width` × `height` px.
    pub fn pixels(&self, width: usize, height: usize) -> (f64, f64, f64, f64) {
        let (w, h) = (width as f64, height as f64);
        (
            (self.cx - 0.5 * self.w) * w,
            (self.cy - 0.5 * self.h) * h,
            (self.cx + 0.5 * self.w) * w,
            (self.cy + 0.5 * self.h) * h,
        )
    }
}

/// How far outside 0–1 a normalised coordinate may stray (rounding in the writer)
/// before the line is refused.
const SLACK: f64 = 1e-3;

/// Parses a label file's text. Errors are `(line, message)`.
///
/// # Errors
/// A line that is not 5 or 6 numbers, a negative or fractional class, a coordinate
/// outside 0–1, a box of no size, a confidence outside 0–1.
pub fn parse_labels(text: &str) -> Result<Vec<YoloBox>, (usize, String)> {
    let mut out = Vec::new();
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        let t = raw.trim();
        if t.is_empty() {
            continue;
        }
        let fields: Vec<&str> = t.split_whitespace().collect();
        if fields.len() != 5 && fields.len() != 6 {
            return Err((line, format!("{} fields; a detection box is `class cx cy w h [confidence]` (segmentation or oriented-box labels are not boxes: export boxes)", fields.len())));
        }
        let class: usize = fields[0].parse().map_err(|_| {
            (
                line,
                format!("class `{}` is not a class index (0, 1, …)", fields[0]),
            )
        })?;
        let mut v = [0.0f64; 5];
        for (i, f) in fields[1..].iter().enumerate() {
            v[i] = f
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| (line, format!("`{f}` is not a number")))?;
        }
        let [cx, cy, w, h, conf] = v;
        for (name, x) in [("cx", cx), ("cy", cy), ("w", w), ("h", h)] {
            if !(-SLACK..=1.0 + SLACK).contains(&x) {
                return Err((line, format!("{name} = {x} is outside 0–1: YOLO labels are normalised to the image's size (pixel boxes? give COCO results instead)")));
            }
        }
        if w <= 0.0 || h <= 0.0 {
            return Err((line, "a box of no width or height".into()));
        }
        let edges = [cx - 0.5 * w, cy - 0.5 * h, cx + 0.5 * w, cy + 0.5 * h];
        if edges.iter().any(|e| !(-SLACK..=1.0 + SLACK).contains(e)) {
            return Err((line, format!("the box reaches outside the image (edges {:.4}, {:.4}, {:.4}, {:.4} of 0–1): not a box on this image", edges[0], edges[1], edges[2], edges[3])));
        }
        let conf = (fields.len() == 6).then_some(conf);
        if conf.is_some_and(|c| !(0.0..=1.0).contains(&c)) {
            return Err((line, format!("confidence {conf:?} is outside 0–1")));
        }
        out.push(YoloBox {
            class,
            cx,
            cy,
            w,
            h,
            conf,
            line,
        });
    }
    Ok(out)
}

/// Class names from a YOLO `data.yaml` text: `names` as a list or as a map from index to
/// name.
///
/// # Errors
/// Not YAML, no `names`, or names that are not strings indexed 0, 1, ….
pub fn names_from_yaml(text: &str) -> Result<Vec<String>, String> {
    let docs = YamlLoader::load_from_str(text).map_err(|e| format!("not YAML: {e}"))?;
    let doc = docs.first().ok_or("an empty YAML file")?;
    let names = &doc["names"];
    let as_name = |y: &Yaml| -> Result<String, String> {
        match y {
            Yaml::String(s) => Ok(s.clone()),
            Yaml::Integer(i) => Ok(i.to_string()),
            other => Err(format!("a class name that is not text: {other:?}")),
        }
    };
    match names {
        Yaml::Array(list) => list.iter().map(as_name).collect(),
        Yaml::Hash(map) => {
            let mut pairs = Vec::new();
            for (k, v) in map {
                let i = k
                    .as_i64()
                    .filter(|&i| i >= 0)
                    .ok_or_else(|| format!("names key {k:?} is not a class index"))?;
                pairs.push((i as usize, as_name(v)?));
            }
            pairs.sort();
            for (want, (i, _)) in pairs.iter().enumerate() {
                if *i != want {
                    return Err(format!(
                        "names are not indexed 0, 1, …: index {want} is missing"
                    ));
                }
            }
            Ok(pairs.into_iter().map(|(_, n)| n).collect())
        }
        Yaml::BadValue => Err("no `names` entry (e.g. `names: [PFM-1, PMN-2]`)".into()),
        other => Err(format!("`names` is neither a list nor a map: {other:?}")),
    }
}

/// Class names from a names file: one per line, blank lines ignored.
pub fn names_from_lines(text: &str) -> Vec<String> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(str::to_string)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_lines_with_and_without_confidence() {
        let b = parse_labels("0 0.5 0.25 0.1 0.2 0.87\n\n2 0.1 0.9 0.05 0.05\n").unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!(b[0].conf, Some(0.87));
        assert_eq!(b[1].conf, None);
        assert_eq!(b[1].line, 3);
        let (l, t, r, bo) = b[0].pixels(640, 640);
        assert!((l - 288.0).abs() < 1e-9 && (t - 96.0).abs() < 1e-9);
        assert!((r - 352.0).abs() < 1e-9 && (bo - 224.0).abs() < 1e-9);
    }

    #[test]
    fn bad_lines_name_their_line_and_fault() {
        let e = parse_labels("0 0.5 0.5 0.1 0.1\n0 0.5 0.5 0.1\n").unwrap_err();
        assert_eq!(e.0, 2);
        assert!(e.1.contains("4 fields"));
        assert!(parse_labels("0 320 240 20 20 0.9")
            .unwrap_err()
            .1
            .contains("normalised"));
        assert!(parse_labels("-1 0.5 0.5 0.1 0.1")
            .unwrap_err()
            .1
            .contains("class"));
        assert!(parse_labels("0 0.5 0.5 0 0.1")
            .unwrap_err()
            .1
            .contains("no width"));
        assert!(parse_labels("0 0.5 0.5 0.1 0.1 1.5")
            .unwrap_err()
            .1
            .contains("confidence"));
        assert!(parse_labels("0 0.5 nan 0.1 0.1")
            .unwrap_err()
            .1
            .contains("not a number"));
        assert!(parse_labels("0 0.95 0.5 1.0 0.1")
            .unwrap_err()
            .1
            .contains("outside the image"));
        assert!(parse_labels("0 0.95 0.5 0.1 0.1").is_ok());
    }

    #[test]
    fn names_as_list_map_or_lines() {
        assert_eq!(
            names_from_yaml("path: x\nnames: [PFM-1, PMN-2]\n").unwrap(),
            vec!["PFM-1", "PMN-2"]
        );
        assert_eq!(
            names_from_yaml("names:\n  1: PMN-2\n  0: PFM-1\n").unwrap(),
            vec!["PFM-1", "PMN-2"]
        );
        assert!(names_from_yaml("names:\n  0: a\n  2: c\n")
            .unwrap_err()
            .contains("index 1"));
        assert!(names_from_yaml("nc: 2\n")
            .unwrap_err()
            .contains("no `names`"));
        assert_eq!(names_from_lines("a\n\n b \n"), vec!["a", "b"]);
    }
}
