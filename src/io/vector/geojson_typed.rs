//! GeoJSON FeatureCollections of the usual shape, parsed straight into `geojson`'s types.
//!
//! `geojson::GeoJson::from_str` builds a `serde_json::Value` tree of the whole file and
//! then takes it apart: every coordinate becomes a `Value::Number` in a `Vec<Value>`
//! before it is an `f64`. For the 10⁵ detections of a large survey that is most of the
//! reading. [`parse`] reads a FeatureCollection whose features hold only `type`, `id`,
//! `geometry`, `properties` (Point, MultiPoint, LineString, MultiLineString, Polygon or
//! MultiPolygon geometries of `type` and `coordinates`) with typed serde structs, and
//! gives the same `geojson::Feature`s `geojson` would. Anything else (a bounding box,
//! foreign members, a GeometryCollection, a null id, invalid JSON) gives `None`, and the
//! caller reads the text with `geojson` itself, whose result and errors are then exactly
//! what they always were.

use std::fmt;

use geojson::feature::Id;
use geojson::{Feature, Geometry, Value as Geo};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::Deserialize;
use serde_json::{Map, Value};

/// The features of a FeatureCollection and its `crs` member, when `text` has the usual
/// shape (see the module docs); `None` otherwise.
pub fn parse(text: &str) -> Option<(Vec<Feature>, Option<Value>)> {
    let raw: RawCollection = serde_json::from_str(text).ok()?;
    if raw.kind != "FeatureCollection" || is_given(&raw.bbox) {
        return None;
    }
    Some((raw.features, raw.crs.filter(|c| !c.is_null())))
}

/// A member that was present and not null.
fn is_given(v: &Option<Value>) -> bool {
    v.as_ref().is_some_and(|v| !v.is_null())
}

/// The collection's members that matter; others are ignored, as `geojson` keeps them
/// aside as foreign members.
#[derive(Deserialize)]
struct RawCollection {
    #[serde(rename = "type")]
    kind: String,
    #[serde(deserialize_with = "features")]
    features: Vec<Feature>,
    #[serde(default, deserialize_with = "present")]
    crs: Option<Value>,
    #[serde(default, deserialize_with = "present")]
    bbox: Option<Value>,
}

/// A feature with no member beyond these (a foreign one is refused, so that `geojson`
/// reads it).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFeature {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default, deserialize_with = "present")]
    id: Option<Value>,
    /// Required, as `geojson` requires it; `null` for none.
    #[serde(deserialize_with = "Option::deserialize")]
    geometry: Option<RawGeometry>,
    /// Absent or `null` for none.
    #[serde(default)]
    properties: Option<Map<String, Value>>,
    #[serde(default, deserialize_with = "present")]
    bbox: Option<Value>,
}

/// The features, each made as it is read (no array of raw features in between); one
/// that `geojson` would read otherwise ends the parse.
fn features<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Feature>, D::Error> {
    struct Features;
    impl<'de> Visitor<'de> for Features {
        type Value = Vec<Feature>;

        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an array of features")
        }

        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<Feature>, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0));
            while let Some(raw) = seq.next_element::<RawFeature>()? {
                let f = raw
                    .into_feature()
                    .ok_or_else(|| de::Error::custom("a feature geojson reads otherwise"))?;
                out.push(f);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(Features)
}

/// `Some(value)` for a member that is present, `null` included.
fn present<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Value>, D::Error> {
    Value::deserialize(d).map(Some)
}

impl RawFeature {
    /// The feature `geojson` reads from the same member values, or `None` where it would
    /// read them otherwise (or refuse them).
    fn into_feature(self) -> Option<Feature> {
        if self.kind != "Feature" || is_given(&self.bbox) {
            return None;
        }
        let id = match self.id {
            None => None,
            Some(Value::Number(n)) => Some(Id::Number(n)),
            Some(Value::String(s)) => Some(Id::String(s)),
            Some(_) => return None,
        };
        let geometry = match self.geometry {
            None => None,
            Some(g) => Some(Geometry::new(g.into_value()?)),
        };
        Some(Feature {
            bbox: None,
            geometry,
            id,
            properties: self.properties,
            foreign_members: None,
        })
    }
}

/// A geometry of `type` and `coordinates` only.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGeometry {
    #[serde(rename = "type")]
    kind: String,
    coordinates: Coords,
}

impl RawGeometry {
    fn into_value(self) -> Option<Geo> {
        let c = self.coordinates;
        Some(match self.kind.as_str() {
            "Point" => Geo::Point(c.position()?),
            "MultiPoint" => Geo::MultiPoint(c.list(Coords::position)?),
            "LineString" => Geo::LineString(c.list(Coords::position)?),
            "MultiLineString" => Geo::MultiLineString(c.list(|l| l.list(Coords::position))?),
            "Polygon" => Geo::Polygon(c.list(|l| l.list(Coords::position))?),
            "MultiPolygon" => Geo::MultiPolygon(c.list(|p| p.list(|l| l.list(Coords::position)))?),
            _ => return None,
        })
    }
}

/// Nested arrays of numbers, as they come.
enum Coords {
    Number(f64),
    List(Vec<Coords>),
}

impl Coords {
    /// A position: two or more numbers, as `geojson` requires.
    fn position(self) -> Option<Vec<f64>> {
        match self {
            Coords::List(items) if items.len() >= 2 => items
                .into_iter()
                .map(|c| match c {
                    Coords::Number(v) => Some(v),
                    Coords::List(_) => None,
                })
                .collect(),
            _ => None,
        }
    }

    /// A list whose every item `item` reads.
    fn list<T>(self, item: impl Fn(Coords) -> Option<T>) -> Option<Vec<T>> {
        match self {
            Coords::List(items) => items.into_iter().map(item).collect(),
            Coords::Number(_) => None,
        }
    }
}

impl<'de> Deserialize<'de> for Coords {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(CoordsVisitor)
    }
}

/// Reads numbers and arrays of them; anything else is an error (and `geojson` reads
/// the file instead).
struct CoordsVisitor;

impl<'de> Visitor<'de> for CoordsVisitor {
    type Value = Coords;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a number or an array of coordinates")
    }

    // As `serde_json::Number::as_f64` turns each kind of number into an `f64`.
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Coords, E> {
        Ok(Coords::Number(v))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Coords, E> {
        Ok(Coords::Number(v as f64))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Coords, E> {
        Ok(Coords::Number(v as f64))
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Coords, A::Error> {
        let mut items = Vec::with_capacity(seq.size_hint().unwrap_or(4));
        while let Some(c) = seq.next_element()? {
            items.push(c);
        }
        Ok(Coords::List(items))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use geojson::GeoJson;
    use proptest::prelude::*;
    use serde_json::json;

    /// Numbers as files hold them: integers of both signs, fractions, large values.
    fn number() -> impl Strategy<Value = Value> {
        prop_oneof![
            any::<i32>().prop_map(|v| json!(v)),
            (-1e7..1e7f64).prop_map(|v| json!(v)),
            any::<u64>().prop_map(|v| json!(v)),
        ]
    }

    /// Coordinates nested 0 to 3 deep, now and then with something that is not a number.
    fn coords() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![9 => number(), 1 => Just(json!("x")), 1 => Just(Value::Null)];
        leaf.prop_recursive(3, 40, 5, |inner| {
            proptest::collection::vec(inner, 0..5).prop_map(Value::Array)
        })
    }

    /// Coordinates of the right depth for a geometry type (1 for a Point, 4 for a
    /// MultiPolygon), positions of two or three numbers.
    fn shaped(depth: u32) -> BoxedStrategy<Value> {
        if depth <= 1 {
            return proptest::collection::vec(number(), 2..4)
                .prop_map(Value::Array)
                .boxed();
        }
        proptest::collection::vec(shaped(depth - 1), 0..3)
            .prop_map(Value::Array)
            .boxed()
    }

    /// Sometimes a member, sometimes not.
    fn maybe(v: impl Strategy<Value = Value>) -> impl Strategy<Value = Option<Value>> {
        proptest::option::weighted(0.3, v)
    }

    fn geometry() -> impl Strategy<Value = Value> {
        let kinds = [
            "Point",
            "MultiPoint",
            "LineString",
            "MultiLineString",
            "Polygon",
            "MultiPolygon",
            "GeometryCollection",
            "Circle",
        ];
        (
            proptest::sample::select(kinds.to_vec()),
            proptest::bool::weighted(0.7),
            maybe(Just(json!([0, 0, 1, 1]))),
            maybe(Just(json!("foreign"))),
        )
            .prop_flat_map(|(kind, right, bbox, extra)| {
                let depth = match kind {
                    "Point" => 1,
                    "MultiPoint" | "LineString" => 2,
                    "MultiLineString" | "Polygon" => 3,
                    _ => 4,
                };
                let c = if right {
                    shaped(depth)
                } else {
                    coords().boxed()
                };
                (Just(kind), c, Just(bbox), Just(extra))
            })
            .prop_map(|(kind, coordinates, bbox, extra)| {
                let mut g = json!({"type": kind, "coordinates": coordinates});
                if kind == "GeometryCollection" {
                    g["geometries"] = json!([]);
                }
                if let Some(b) = bbox {
                    g["bbox"] = b;
                }
                if let Some(e) = extra {
                    g["title"] = e;
                }
                g
            })
    }

    fn feature() -> impl Strategy<Value = Value> {
        let id = prop_oneof![
            Just(json!("D1")),
            number(),
            Just(Value::Null),
            Just(json!(true))
        ];
        let props = prop_oneof![
            (number(), "[a-z é]{0,6}").prop_map(|(s, c)| json!({"score": s, "class": c})),
            Just(Value::Null),
            Just(json!(3)),
        ];
        let geom = prop_oneof![8 => geometry(), 1 => Just(Value::Null)];
        (
            proptest::sample::select(vec!["Feature", "Feature", "Feature", "Nope"]),
            maybe(id),
            maybe(geom),
            maybe(props),
            maybe(prop_oneof![Just(Value::Null), Just(json!([0, 0, 1, 1]))]),
            maybe(Just(json!(1))),
        )
            .prop_map(|(kind, id, geometry, properties, bbox, extra)| {
                let mut f = json!({ "type": kind });
                for (k, v) in [
                    ("id", id),
                    ("geometry", geometry),
                    ("properties", properties),
                    ("bbox", bbox),
                    ("extra", extra),
                ] {
                    if let Some(v) = v {
                        f[k] = v;
                    }
                }
                f
            })
    }

    /// A feature of the usual shape: one the typed path reads.
    fn usual_feature() -> impl Strategy<Value = Value> {
        let kinds = vec![
            ("Point", 1),
            ("MultiPoint", 2),
            ("LineString", 2),
            ("MultiLineString", 3),
            ("Polygon", 3),
            ("MultiPolygon", 4),
        ];
        let geom = proptest::sample::select(kinds).prop_flat_map(|(kind, depth)| {
            shaped(depth).prop_map(move |c| json!({"type": kind, "coordinates": c}))
        });
        (
            maybe(prop_oneof![Just(json!("D1")), number()]),
            prop_oneof![9 => geom, 1 => Just(Value::Null)],
            maybe(prop_oneof![
                (number(), "[a-z é]{0,6}").prop_map(|(s, c)| json!({"score": s, "class": c})),
                Just(Value::Null),
            ]),
        )
            .prop_map(|(id, geometry, properties)| {
                let mut f = json!({"type": "Feature", "geometry": geometry});
                if let Some(id) = id {
                    f["id"] = id;
                }
                if let Some(p) = properties {
                    f["properties"] = p;
                }
                f
            })
    }

    #[test]
    fn any_collection_is_read_as_geojson_reads_it_or_left_to_it() {
        let collections = (
            proptest::collection::vec(prop_oneof![3 => usual_feature(), 1 => feature()], 0..6),
            maybe(Just(
                json!({"type": "name", "properties": {"name": "EPSG:32636"}}),
            )),
        );
        let mut runner = proptest::test_runner::TestRunner::new(ProptestConfig {
            cases: 2000,
            ..ProptestConfig::default()
        });
        let read = std::cell::Cell::new(0);
        runner
            .run(&collections, |(features, crs)| {
                let n = features.len();
                let mut c = json!({"type": "FeatureCollection", "features": features});
                if let Some(crs) = crs {
                    c["crs"] = crs;
                }
                let text = c.to_string();
                if let Some(got) = parse(&text) {
                    let want = match text.parse::<GeoJson>() {
                        Ok(GeoJson::FeatureCollection(fc)) => Some((
                            fc.features,
                            fc.foreign_members.and_then(|m| m.get("crs").cloned()),
                        )),
                        _ => None,
                    };
                    prop_assert_eq!(Some(got), want);
                    read.set(read.get() + usize::from(n > 0));
                }
                Ok(())
            })
            .unwrap();
        // The typed path read a good share of the non-empty collections itself (about a
        // third of them have only usual features).
        assert!(read.get() >= 300, "{} read", read.get());
    }

    /// What `geojson` itself makes of `text`: the features and the `crs` member.
    fn reference(text: &str) -> (Vec<Feature>, Option<Value>) {
        match text.parse::<GeoJson>().unwrap() {
            GeoJson::FeatureCollection(fc) => (
                fc.features,
                fc.foreign_members.and_then(|m| m.get("crs").cloned()),
            ),
            other => panic!("not a collection: {other:?}"),
        }
    }

    fn collection(features: &[&str], extra: &str) -> String {
        format!(
            r#"{{"type": "FeatureCollection"{extra}, "features": [{}]}}"#,
            features.join(", ")
        )
    }

    #[test]
    fn the_usual_shapes_give_what_geojson_gives() {
        let features = [
            r#"{"type": "Feature", "properties": {"id": "D0", "class": "PFM-1", "score": 0.56}, "geometry": {"type": "Point", "coordinates": [412188.611, 5597857.034]}}"#,
            // Members in another order, integers, exponents, a third coordinate, unicode.
            r#"{"geometry": {"coordinates": [412000, -5.5e3, 1E2], "type": "Point"}, "properties": {"name": "Zone é ☃", "n": 18446744073709551615}, "type": "Feature", "id": 7}"#,
            r#"{"type": "Feature", "id": "b1", "properties": null, "geometry": {"type": "Polygon", "coordinates": [[[0.1, 0.2], [1, 0.2], [1, 1.0000000000000002], [0.1, 0.2]]]}}"#,
            r#"{"type": "Feature", "geometry": null}"#,
            r#"{"type": "Feature", "id": -3.25, "bbox": null, "properties": {}, "geometry": {"type": "MultiPolygon", "coordinates": [[[[0, 0], [1, 0], [1, 1], [0, 0]]], [[[5, 5], [6, 5], [6, 6], [5, 5]], [[5.2, 5.2], [5.4, 5.2], [5.4, 5.4], [5.2, 5.2]]]]}}"#,
            r#"{"type": "Feature", "properties": {"a": [1, {"b": null}]}, "geometry": {"type": "LineString", "coordinates": [[0, 0], [2, 3]]}}"#,
            r#"{"type": "Feature", "properties": {}, "geometry": {"type": "MultiPoint", "coordinates": [[0, 0], [2, 3]]}}"#,
            r#"{"type": "Feature", "properties": {}, "geometry": {"type": "MultiLineString", "coordinates": [[[0, 0], [2, 3]], []]}}"#,
        ];
        for extra in [
            "",
            r#", "crs": {"type": "name", "properties": {"name": "EPSG:32636"}}"#,
            r#", "name": "detections", "crs": null"#,
        ] {
            let text = collection(&features, extra);
            let (got, crs) = parse(&text).expect("the usual shape");
            let (want, want_crs) = reference(&text);
            assert_eq!(got, want);
            assert_eq!(crs, want_crs.filter(|c| !c.is_null()));
        }
        assert_eq!(parse(&collection(&[], "")), Some((vec![], None)));
    }

    #[test]
    fn other_shapes_are_left_to_geojson() {
        let point = r#""geometry": {"type": "Point", "coordinates": [1, 2]}"#;
        for feature in [
            format!(r#"{{"type": "Feature", "bbox": [1, 2, 1, 2], {point}}}"#),
            format!(r#"{{"type": "Feature", "title": "foreign", {point}}}"#),
            format!(r#"{{"type": "Feature", "id": null, {point}}}"#),
            format!(r#"{{"type": "Feature", "id": true, {point}}}"#),
            r#"{"type": "Feature", "properties": {}}"#.to_string(),
            r#"{"type": "Feature", "geometry": {"type": "Point", "coordinates": [1]}}"#.into(),
            r#"{"type": "Feature", "geometry": {"type": "Point", "coordinates": [[1, 2]]}}"#
                .into(),
            r#"{"type": "Feature", "geometry": {"type": "Polygon", "coordinates": [1, 2]}}"#
                .into(),
            r#"{"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, "2"]}}"#
                .into(),
            r#"{"type": "Feature", "geometry": {"type": "Point", "coordinates": [1, 2], "bbox": null}}"#.into(),
            r#"{"type": "Feature", "geometry": {"type": "GeometryCollection", "geometries": []}}"#
                .into(),
            r#"{"type": "Feature", "geometry": {"type": "Circle", "coordinates": [1, 2]}}"#.into(),
            format!(r#"{{"type": "Feature", "properties": 3, {point}}}"#),
            format!(r#"{{"type": "Feature", "properties": {{}}, "properties": {{}}, {point}}}"#),
            format!(r#"{{"type": "Nope", {point}}}"#),
        ] {
            assert_eq!(parse(&collection(&[&feature], "")), None, "{feature}");
        }
        for text in [
            r#"{"type": "Feature", "geometry": null}"#,
            r#"{"type": "Point", "coordinates": [1, 2]}"#,
            r#"{"type": "FeatureCollection", "bbox": [0, 0, 1, 1], "features": []}"#,
            r#"{"type": "FeatureCollection"}"#,
            r#"{"type": "FeatureCollection", "features": [}"#,
            "",
        ] {
            assert_eq!(parse(text), None, "{text}");
        }
    }
}
