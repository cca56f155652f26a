//! The recall model: detection probability as a function of foliar cover (paper Eq. 5),
//! per object class, and the TOML file that carries it.
//!
//! `Recall(F) = 1 − 1 / (1 + exp(k · (F − X0)))`, F in percent (Baur et al. 2024, §3.1).
//! The paper's fit for YOLOv8 on PFM-1 is k = −0.132379, X0 = 35.80863.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::units::parse_length_m;

/// Slope of the paper's fitted sigmoid (YOLOv8 on PFM-1), per percent of cover.
pub const PAPER_K: f64 = -0.132379;
/// Midpoint of the paper's fitted sigmoid, in percent of cover.
pub const PAPER_X0: f64 = 35.80863;

/// A sigmoid recall curve over foliar cover in percent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecallCurve {
    /// Slope parameter k (negative: recall falls as cover grows), per percent.
    pub k: f64,
    /// Cover in percent at which recall is 0.5.
    pub x0: f64,
}

impl RecallCurve {
    /// The paper's curve (YOLOv8 trained on PFM-1).
    pub const PAPER: RecallCurve = RecallCurve {
        k: PAPER_K,
        x0: PAPER_X0,
    };

    /// Recall at foliar cover `cover_pct` (0–100), in 0–1.
    ///
    /// ```
    /// use clearsight::model::RecallCurve;
    /// let r = RecallCurve::PAPER;
    /// assert!((r.recall(r.x0) - 0.5).abs() < 1e-12);
    /// assert!(r.recall(60.0) < 0.1);
    /// ```
    pub fn recall(&self, cover_pct: f64) -> f64 {
        // 1 − 1/(1+e^z) = e^z/(1+e^z) = 1/(1+e^−z); written this way it cannot overflow to NaN.
        let z = self.k * (cover_pct - self.x0);
        if z >= 0.0 {
            1.0 / (1.0 + (-z).exp())
        } else {
            let e = z.exp();
            e / (1.0 + e)
        }
    }

    /// Recall at a cell's foliar cover as stored in a raster: NaN (nodata) stays NaN.
    /// The detectability bands are written, and recomputed, through this one function.
    pub fn recall_cell(&self, cover_pct: f32) -> f32 {
        if cover_pct.is_nan() {
            f32::NAN
        } else {
            self.recall(cover_pct as f64) as f32
        }
    }

    /// Whether two curves are the same to the precision a raster's metadata keeps
    /// (relative 1e-9).
    pub fn same_as(&self, other: &RecallCurve) -> bool {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(b.abs()).max(1.0);
        close(self.k, other.k) && close(self.x0, other.x0)
    }

    /// Uncertainty due to foliar cover: `Recall(0) − Recall(F)` (paper §2.1).
    pub fn uncertainty(&self, cover_pct: f64) -> f64 {
        self.recall(0.0) - self.recall(cover_pct)
    }
}

/// One object class: its name, its height above ground and its recall curve.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObjectClass {
    /// Class name as the detector labels it (e.g. `PFM-1`).
    pub name: String,
    /// Height of the object's top surface above the ground, in metres (Ho).
    pub height_m: f64,
    /// The detector's recall curve for this object.
    pub curve: RecallCurve,
}

/// A detector's recall model: one or more object classes.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecallModel {
    /// Free-text description of the detector (shown in reports).
    pub detector: String,
    /// The classes, in the order bands are written.
    pub classes: Vec<ObjectClass>,
    /// Class used for detections whose class is not in the model.
    pub default_class: String,
    /// How the map's predictions translate into field recall, fitted on QA sites'
    /// truth (`clearsight calibrate --field`); `None`: the map is taken as it is.
    /// summary.json carries a digest of it, not the whole posterior grid.
    #[serde(skip)]
    pub field_calibration: Option<crate::field::FieldCalibration>,
}

impl Default for RecallModel {
    /// The paper's model: one class `PFM-1`, 2 cm tall, with the paper's curve.
    fn default() -> Self {
        RecallModel {
            detector: "YOLOv8 trained on PFM-1 (Baur et al. 2024, Eq. 5)".to_string(),
            classes: vec![ObjectClass {
                name: "PFM-1".to_string(),
                height_m: 0.02,
                curve: RecallCurve::PAPER,
            }],
            default_class: "PFM-1".to_string(),
            field_calibration: None,
        }
    }
}

/// Why a model file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read.
    #[error("cannot read model file {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The TOML is malformed or has wrong or unknown keys.
    #[error(
        "model file {path} is malformed: {message}\n  (see docs/model-file.md for the format)"
    )]
    Syntax {
        /// The file.
        path: String,
        /// What the TOML reader said, with the key and line.
        message: String,
    },
    /// A value is present but not acceptable.
    #[error("model file {path}: {key} {problem}")]
    Invalid {
        /// The file.
        path: String,
        /// The key path, e.g. `class[2].height`.
        key: String,
        /// What is wrong and how to fix it.
        problem: String,
    },
}

/// A length in a model file: a number of metres or a string with a unit.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum LengthValue {
    Metres(f64),
    Text(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ModelFile {
    #[serde(default)]
    detector: Option<String>,
    #[serde(default)]
    default_class: Option<String>,
    #[serde(rename = "class")]
    classes: Vec<ClassEntry>,
    /// Free-form provenance (e.g. written by `clearsight calibrate`); kept, not interpreted.
    #[serde(default)]
    #[allow(dead_code)]
    provenance: Option<toml::Table>,
    /// A field calibration written by `clearsight calibrate --field`.
    #[serde(default)]
    field_calibration: Option<crate::field::FieldCalibration>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClassEntry {
    name: String,
    height: LengthValue,
    k: f64,
    x0: f64,
}

impl ClassEntry {
    /// The class this entry gives, after the classes `earlier`; `at` names a field of
    /// it for errors.
    ///
    /// # Errors
    /// The key at fault and what is wrong with it: an empty or repeated name, a height
    /// that is not a positive length, `k` zero or not finite, `x0` not finite.
    fn checked(
        self,
        earlier: &[ObjectClass],
        at: impl Fn(&str) -> String,
    ) -> Result<ObjectClass, (String, String)> {
        let bad = |field: &str, problem: &str| Err((at(field), problem.to_string()));
        let name = self.name.trim().to_string();
        if name.is_empty() {
            return bad("name", "is empty: give the detector's class label");
        }
        if earlier.iter().any(|o| o.name == name) {
            return bad(
                "name",
                "repeats an earlier class: class names must be unique",
            );
        }
        let height_m = match self.height {
            LengthValue::Metres(m) => m,
            LengthValue::Text(t) => match parse_length_m(&t) {
                Ok(m) => m,
                Err(e) => return bad("height", &format!("is not a length: {e}")),
            },
        };
        if !(height_m.is_finite() && height_m > 0.0) {
            return bad(
                "height",
                "must be a positive length (metres, or with a unit like \"2cm\")",
            );
        }
        if !self.k.is_finite() || self.k == 0.0 {
            return bad(
                "k",
                "must be a finite, non-zero number (negative: recall falls with cover)",
            );
        }
        if !self.x0.is_finite() {
            return bad("x0", "must be a finite number of percent");
        }
        Ok(ObjectClass {
            name,
            height_m,
            curve: RecallCurve {
                k: self.k,
                x0: self.x0,
            },
        })
    }
}

impl RecallModel {
    /// Reads a model from a TOML file (format in docs/model-file.md, sample in `samples/`).
    ///
    /// # Errors
    /// [`ModelError`] naming the file and the offending key.
    pub fn from_file(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses a model from TOML text; `origin` names the source in errors.
    ///
    /// # Errors
    /// [`ModelError::Syntax`] or [`ModelError::Invalid`], naming the key.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ModelError> {
        let file: ModelFile = toml::from_str(text).map_err(|e| ModelError::Syntax {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let invalid = |key: String, problem: &str| ModelError::Invalid {
            path: origin.to_string(),
            key,
            problem: problem.to_string(),
        };
        if file.classes.is_empty() {
            return Err(invalid(
                "[[class]]".into(),
                "is missing: add at least one [[class]] table with name, height, k and x0",
            ));
        }
        let mut classes: Vec<ObjectClass> = Vec::with_capacity(file.classes.len());
        for (i, c) in file.classes.into_iter().enumerate() {
            let class = c.checked(&classes, |field| format!("class[{}].{field}", i + 1));
            classes.push(class.map_err(|(key, problem)| invalid(key, &problem))?);
        }
        let default_class = match file.default_class {
            Some(d) if !classes.iter().any(|c| c.name == d) => {
                return Err(invalid(
                    "default_class".into(),
                    &format!("names '{d}', which is not one of the [[class]] names"),
                ))
            }
            Some(d) => d,
            None => classes[0].name.clone(),
        };
        if let Some(f) = &file.field_calibration {
            check_calibration(f)
                .map_err(|problem| invalid("field_calibration".into(), &problem))?;
        }
        Ok(RecallModel {
            detector: file
                .detector
                .unwrap_or_else(|| "unnamed detector".to_string()),
            classes,
            default_class,
            field_calibration: file.field_calibration,
        })
    }

    /// A model with the paper's curve at each of the given object heights (metres);
    /// classes are named by height, e.g. `Ho=4cm`.
    pub fn paper_at_heights(heights_m: &[f64]) -> Self {
        let classes: Vec<ObjectClass> = heights_m
            .iter()
            .map(|&h| ObjectClass {
                name: format!("Ho={}", crate::units::cm_label(h)),
                height_m: h,
                curve: RecallCurve::PAPER,
            })
            .collect();
        RecallModel {
            detector: RecallModel::default().detector,
            default_class: classes.first().map(|c| c.name.clone()).unwrap_or_default(),
            classes,
            field_calibration: None,
        }
    }

    /// The class with this name, if any.
    pub fn class(&self, name: &str) -> Option<&ObjectClass> {
        self.classes.iter().find(|c| c.name == name)
    }

    /// Serialises the model as a TOML model file (readable by [`RecallModel::from_toml_str`]).
    pub fn to_toml(&self, provenance: Option<&toml::Table>) -> String {
        let mut out = String::new();
        out.push_str(&format!("detector = {}\n", toml_str(&self.detector)));
        out.push_str(&format!(
            "default_class = {}\n",
            toml_str(&self.default_class)
        ));
        for c in &self.classes {
            out.push_str("\n[[class]]\n");
            out.push_str(&format!("name = {}\n", toml_str(&c.name)));
            out.push_str(&format!(
                "height = {:?} # metres ({})\n",
                c.height_m,
                crate::units::cm_label(c.height_m)
            ));
            out.push_str(&format!("k = {:?}\n", c.curve.k));
            out.push_str(&format!("x0 = {:?}\n", c.curve.x0));
        }
        if let Some(p) = provenance {
            out.push_str("\n[provenance]\n");
            out.push_str(&toml::to_string(p).unwrap_or_default());
        }
        if let Some(f) = &self.field_calibration {
            #[derive(Serialize)]
            struct Wrap<'a> {
                field_calibration: &'a crate::field::FieldCalibration,
            }
            out.push('\n');
            out.push_str(
                &toml::to_string(&Wrap {
                    field_calibration: f,
                })
                .unwrap_or_default(),
            );
        }
        out
    }

    /// [`RecallModel::to_toml`], checked to read back as a model file (`path` names the
    /// file to be written): what a calibration writes.
    ///
    /// # Errors
    /// The text would not read back (a value the format cannot hold).
    pub fn to_checked_toml(
        &self,
        provenance: Option<&toml::Table>,
        path: &Path,
    ) -> crate::error::Result<String> {
        use crate::error::Context;
        let text = self.to_toml(provenance);
        RecallModel::from_toml_str(&text, &path.display().to_string())
            .context("the model file written would not read back")?;
        Ok(text)
    }

    /// The same model without its field calibration: the detector and its curves, which
    /// two models must share for their figures to be pooled.
    pub fn base(&self) -> RecallModel {
        RecallModel {
            field_calibration: None,
            ..self.clone()
        }
    }
}

/// Checks that a stored field calibration is usable: coefficients of the form's size,
/// a τ posterior whose points carry them, weights that sum to 1.
fn check_calibration(f: &crate::field::FieldCalibration) -> Result<(), String> {
    let k = f.method.n_params(f.classes.len());
    if f.coefficients.len() != k {
        return Err(format!(
            "has {} coefficients; the {} form needs {k}",
            f.coefficients.len(),
            f.method.name()
        ));
    }
    if f.class_mix.len() != f.classes.len() || f.class_mix.iter().any(|m| !(0.0..=1.0).contains(m))
    {
        return Err("class_mix must give a share in 0-1 for every class; refit with clearsight calibrate --field".into());
    }
    if !(f.tau_zone.is_finite() && f.tau_zone >= 0.0) {
        return Err(format!(
            "tau_zone = {}: the spread between zones must be a finite number ≥ 0; refit with clearsight calibrate --field",
            f.tau_zone
        ));
    }
    if f.posterior.points.is_empty() {
        return Err("has an empty posterior grid; refit with clearsight calibrate --field".into());
    }
    for (i, p) in f.posterior.points.iter().enumerate() {
        let ok = p.coefficients.len() == k
            && p.covariance.len() == k * k
            && p.tau.is_finite()
            && p.tau >= 0.0
            && p.weight.is_finite()
            && p.weight >= 0.0
            && p.coefficients
                .iter()
                .chain(&p.covariance)
                .all(|v| v.is_finite());
        if !ok {
            return Err(format!(
                "posterior point {} is malformed; refit with clearsight calibrate --field",
                i + 1
            ));
        }
    }
    let total: f64 = f.posterior.points.iter().map(|p| p.weight).sum();
    if (total - 1.0).abs() > 1e-6 {
        return Err(format!(
            "posterior weights sum to {total}, not 1; refit with clearsight calibrate --field"
        ));
    }
    Ok(())
}

fn toml_str(s: &str) -> String {
    toml::Value::String(s.to_string()).to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_curve_numbers() {
        let r = RecallCurve::PAPER;
        // Eq. 5 at F = 0 by hand: 1 / (1 + exp(-0.132379 * 35.80863)) = 1 / (1 + exp(-4.740299))
        // = 0.991340. (The often-quoted 0.99125 does not follow from these k and X0.)
        let by_hand = 1.0 / (1.0 + (-4.740299f64).exp());
        assert!((r.recall(0.0) - by_hand).abs() < 1e-6, "{}", r.recall(0.0));
        assert!((r.recall(0.0) - 0.99134).abs() < 1e-5, "{}", r.recall(0.0));
        assert!((r.recall(PAPER_X0) - 0.5).abs() < 1e-12);
        assert!(r.recall(60.0) < 0.1);
        assert!((r.recall(20.0) - 0.89).abs() < 0.01);
        // Direct form of Eq. 5.
        for f in [0.0, 10.0, 35.0, 50.0, 100.0] {
            let direct = 1.0 - 1.0 / (1.0 + (PAPER_K * (f - PAPER_X0)).exp());
            assert!((r.recall(f) - direct).abs() < 1e-12);
        }
        assert!((r.uncertainty(0.0)).abs() < 1e-15);
    }

    #[test]
    fn extreme_cover_stays_finite() {
        let steep = RecallCurve { k: -50.0, x0: 10.0 };
        assert_eq!(steep.recall(1e6), 0.0);
        assert_eq!(steep.recall(-1e6), 1.0);
    }

    #[test]
    fn model_file_round_trips() {
        let text = r#"
detector = "my YOLO"
[[class]]
name = "PFM-1"
height = "2cm"
k = -0.13
x0 = 36.0
[[class]]
name = "PMN-2"
height = 0.054
k = -0.2
x0 = 50.0
"#;
        let m = RecallModel::from_toml_str(text, "m.toml").unwrap();
        assert_eq!(m.classes.len(), 2);
        assert_eq!(m.classes[0].height_m, 0.02);
        assert_eq!(m.classes[1].height_m, 0.054);
        assert_eq!(m.default_class, "PFM-1");
        let again = RecallModel::from_toml_str(&m.to_toml(None), "again").unwrap();
        assert_eq!(again, m);
    }

    #[test]
    fn malformed_model_names_the_key() {
        let cases = [
            ("[[class]]\nname='a'\nheight='2cm'\nk=-0.1\n", "x0"),
            (
                "[[class]]\nname='a'\nheight='2cm'\nk=-0.1\nx0=3\ncolour=1\n",
                "colour",
            ),
            (
                "[[class]]\nname='a'\nheight='-2cm'\nk=-0.1\nx0=3\n",
                "class[1].height",
            ),
            (
                "[[class]]\nname='a'\nheight='2in'\nk=-0.1\nx0=3\n",
                "class[1].height",
            ),
            (
                "[[class]]\nname='a'\nheight='2cm'\nk=0\nx0=3\n",
                "class[1].k",
            ),
            (
                "default_class='b'\n[[class]]\nname='a'\nheight='2cm'\nk=-1\nx0=3\n",
                "default_class",
            ),
            ("detector='x'\n", "class"),
            ("[[class]\n", "class"),
        ];
        for (text, key) in cases {
            let e = RecallModel::from_toml_str(text, "bad.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("bad.toml") && e.contains(key), "{key}: {e}");
        }
    }
}
