//! COCO's detection results (`[{image_id, category_id, bbox: [x, y, w, h], score}]`,
//! pixel boxes from the image's top-left corner) and the instances file that names the
//! images (`images: [{id, file_name, width, height}]`) and the classes
//! (`categories: [{id, name}]`).

use std::collections::BTreeMap;

use serde::Deserialize;

/// An image or category id: COCO uses integers, some tools strings.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Deserialize)]
#[serde(untagged)]
pub enum CocoId {
    /// An integer id.
    Int(i64),
    /// A string id.
    Text(String),
}

impl std::fmt::Display for CocoId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CocoId::Int(i) => write!(f, "{i}"),
            CocoId::Text(s) => write!(f, "{s:?}"),
        }
    }
}

/// One result.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CocoResult {
    /// The image.
    pub image_id: CocoId,
    /// The class.
    pub category_id: CocoId,
    /// `[x, y, width, height]` in pixels.
    pub bbox: [f64; 4],
    /// Confidence.
    pub score: Option<f64>,
}

/// An image of the instances file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CocoImage {
    /// Id the results refer to.
    pub id: CocoId,
    /// File name (relative to the images folder).
    pub file_name: String,
    /// Width in pixels.
    pub width: Option<usize>,
    /// Height in pixels.
    pub height: Option<usize>,
}

/// A category of the instances file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CocoCategory {
    /// Id the results refer to.
    pub id: CocoId,
    /// Class name.
    pub name: String,
}

/// An instances file's images and class names, by id.
pub type CocoIndex<'a> = (
    BTreeMap<&'a CocoId, &'a CocoImage>,
    BTreeMap<&'a CocoId, &'a str>,
);

/// The parts of an instances file the import needs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct CocoInstances {
    /// The images.
    pub images: Vec<CocoImage>,
    /// The classes.
    pub categories: Vec<CocoCategory>,
}

impl CocoInstances {
    /// Images by id and class names by id.
    ///
    /// # Errors
    /// A duplicated image or category id.
    pub fn index(&self) -> Result<CocoIndex<'_>, String> {
        let mut images = BTreeMap::new();
        for im in &self.images {
            if images.insert(&im.id, im).is_some() {
                return Err(format!("image id {} appears twice in `images`", im.id));
            }
        }
        let mut cats = BTreeMap::new();
        for c in &self.categories {
            if cats.insert(&c.id, c.name.as_str()).is_some() {
                return Err(format!(
                    "category id {} appears twice in `categories`",
                    c.id
                ));
            }
        }
        Ok((images, cats))
    }
}

/// Parses a results file: a JSON array of results.
///
/// # Errors
/// serde's message (with line and column) for malformed JSON or fields.
pub fn parse_results(text: &str) -> Result<Vec<CocoResult>, String> {
    let r: Vec<CocoResult> = serde_json::from_str(text).map_err(|e| e.to_string())?;
    for (k, x) in r.iter().enumerate() {
        let [_, _, w, h] = x.bbox;
        if !x.bbox.iter().all(|v| v.is_finite()) || w <= 0.0 || h <= 0.0 {
            return Err(format!(
                "result {} (image {}): bbox {:?} is not [x, y, width, height] with a positive width and height",
                k + 1,
                x.image_id,
                x.bbox
            ));
        }
        if x.score.is_some_and(|s| !(0.0..=1.0).contains(&s)) {
            return Err(format!(
                "result {}: score {:?} is outside 0–1",
                k + 1,
                x.score
            ));
        }
    }
    Ok(r)
}

/// Parses an instances file.
///
/// # Errors
/// serde's message for malformed JSON or a missing `images` / `categories`.
pub fn parse_instances(text: &str) -> Result<CocoInstances, String> {
    serde_json::from_str(text).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_and_instances_parse_with_integer_or_string_ids() {
        let r = parse_results(
            r#"[{"image_id": 3, "category_id": 1, "bbox": [10, 20, 5, 6], "score": 0.9},
                {"image_id": "t_2", "category_id": 2, "bbox": [0.5, 1, 2, 2]}]"#,
        )
        .unwrap();
        assert_eq!(r[0].image_id, CocoId::Int(3));
        assert_eq!(r[1].image_id, CocoId::Text("t_2".into()));
        assert_eq!(r[1].score, None);
        let inst = parse_instances(
            r#"{"images": [{"id": 3, "file_name": "a.tif", "width": 640, "height": 480}],
                "categories": [{"id": 1, "name": "PMN-2"}], "annotations": []}"#,
        )
        .unwrap();
        let (im, cat) = inst.index().unwrap();
        assert_eq!(im[&CocoId::Int(3)].file_name, "a.tif");
        assert_eq!(cat[&CocoId::Int(1)], "PMN-2");
    }

    #[test]
    fn bad_boxes_and_duplicate_ids_are_named() {
        let e = parse_results(r#"[{"image_id": 1, "category_id": 1, "bbox": [0, 0, 0, 5]}]"#)
            .unwrap_err();
        assert!(e.contains("result 1"), "{e}");
        let e =
            parse_results(r#"[{"image_id": 1, "category_id": 1, "bbox": [0, 0, 5]}]"#).unwrap_err();
        assert!(e.contains("line 1"), "{e}");
        let inst = parse_instances(
            r#"{"images": [{"id": 1, "file_name": "a"}, {"id": 1, "file_name": "b"}], "categories": []}"#,
        )
        .unwrap();
        assert!(inst.index().unwrap_err().contains("image id 1"));
    }
}
