//! Vector styles: zones graduated by what probably remains per hectare and labelled with
//! their rank and name; detections and reference items by class and status.

use super::{expr_field, expr_text, hex, qgis_rgba, xml, Style};
use crate::text::number;

/// The zones' field that their colour grades: the expected number of items that
/// remain per hectare, the report's headline figure per zone and the one that ranks
/// the zones by default (one name for it, here).
pub const ZONE_PER_HA_FIELD: &str = "remaining_expected_per_ha";

/// Colour-blind-safe colours for classes (Okabe & Ito 2008), in order of first use.
/// Their yellow comes last: it is the detectability ramp's well-seen end.
pub const CLASS_COLOURS: [[u8; 3]; 7] = [
    [230, 159, 0],
    [86, 180, 233],
    [0, 158, 115],
    [0, 114, 178],
    [213, 94, 0],
    [204, 121, 167],
    [240, 228, 66],
];

/// Grey: what lies outside the raster.
const OUTSIDE: [u8; 3] = [150, 150, 150];

/// The geometry a layer's features have.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    /// Points.
    Point,
    /// Polygons (boxes, zones).
    Polygon,
}

impl Shape {
    /// The shape most of the features of a GeoJSON feature list have (polygons when
    /// there are none).
    pub fn of_features(features: &[serde_json::Value]) -> Shape {
        let points = features
            .iter()
            .filter(|f| f["geometry"]["type"] == "Point")
            .count();
        if points * 2 > features.len() {
            Shape::Point
        } else {
            Shape::Polygon
        }
    }

    /// QGIS's geometry type number (`layerGeometryType`): 0 point, 2 polygon.
    pub fn qgis_type(self) -> u8 {
        match self {
            Shape::Point => 0,
            Shape::Polygon => 2,
        }
    }
}

/// The zones' graduated style.
#[derive(Debug, Clone, PartialEq)]
pub struct ZoneStyle<'a> {
    /// The figure the colour grades (per hectare).
    pub field: &'a str,
    /// The rank field, first in the label.
    pub rank_field: &'a str,
    /// The name fields, after it (`site` and `zone` in a programme).
    pub name_fields: &'a [&'a str],
    /// The figure's values across the zones (`None`: no figure, as in a zone with
    /// nothing imaged; drawn in the top class, since nothing rules out any number).
    pub values: &'a [Option<f64>],
}

/// Number of classes of the zones' grading.
const ZONE_CLASSES: usize = 5;

/// The smallest of 1, 2, 2.5, 5 × 10ᵏ that is at least `v` (1 for nothing above 0).
fn nice_ceiling(v: f64) -> f64 {
    if !v.is_finite() || v <= 0.0 {
        return 1.0;
    }
    let p = 10f64.powf(v.log10().floor());
    [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&c| c >= v * (1.0 - 1e-12))
        .unwrap_or(10.0 * p)
}

/// The classes' bounds: five equal steps from 0 to a round figure at or
/// above the largest value.
pub fn zone_breaks(values: &[Option<f64>]) -> Vec<(f64, f64)> {
    let top = nice_ceiling(values.iter().flatten().copied().fold(0.0, f64::max));
    let step = top / ZONE_CLASSES as f64;
    (0..ZONE_CLASSES)
        .map(|i| (step * i as f64, step * (i + 1) as f64))
        .collect()
}

/// A class colour from light yellow (little remains) to dark red (much), on ColorBrewer's
/// YlOrRd, distinct in every common colour-vision deficiency.
fn zone_colour(i: usize) -> [u8; 3] {
    let t = (i as f64 + 1.0) / ZONE_CLASSES as f64;
    let c = colorous::YELLOW_ORANGE_RED.eval_continuous(0.15 + 0.85 * t);
    [c.r, c.g, c.b]
}

/// One `<Option>` of a symbol layer's properties.
fn opt(name: &str, value: &str) -> String {
    format!(
        "              <Option name=\"{}\" type=\"QString\" value=\"{}\"/>\n",
        xml(name),
        xml(value)
    )
}

/// A symbol layer of `class` with `props`.
fn symbol_layer(class: &str, props: &[(&str, String)]) -> String {
    let options: String = props.iter().map(|(k, v)| opt(k, v)).collect();
    format!(
        "          <layer class=\"{class}\" enabled=\"1\" pass=\"0\" locked=\"0\">\n\
         \x20           <Option type=\"Map\">\n{options}\
         \x20           </Option>\n\
         \x20         </layer>\n"
    )
}

/// A symbol named `name` of `kind` (`fill`, `marker`) made of `layers`.
fn symbol(kind: &str, name: &str, layers: &[String]) -> String {
    format!(
        "        <symbol type=\"{kind}\" name=\"{}\" alpha=\"1\" clip_to_extent=\"1\" force_rhr=\"0\">\n{}\
         \x20       </symbol>\n",
        xml(name),
        layers.concat()
    )
}

/// A zone's outline: a dark casing under the class colour, no fill, so that the map
/// below shows through and the outline stands out on every colour of it.
fn zone_symbol(name: &str, colour: [u8; 3]) -> String {
    let line = |c: String, w: &str| {
        symbol_layer(
            "SimpleFill",
            &[
                ("color", "0,0,0,0".into()),
                ("style", "no".into()),
                ("outline_color", c),
                ("outline_style", "solid".into()),
                ("outline_width", w.into()),
                ("outline_width_unit", "MM".into()),
                ("joinstyle", "miter".into()),
            ],
        )
    };
    symbol(
        "fill",
        name,
        &[
            line("35,35,35,255".into(), "1.3"),
            line(qgis_rgba(colour, 255), "0.8"),
        ],
    )
}

/// The label of the zones: rank, then names, over a white halo.
fn labels(expression: &str, geometry: Shape) -> String {
    let placement = match geometry {
        Shape::Polygon => "placement=\"1\" centroidInside=\"1\" centroidWhole=\"0\"",
        Shape::Point => "placement=\"6\" dist=\"1\" distUnits=\"MM\"",
    };
    format!(
        "  <labeling type=\"simple\">\n\
         \x20   <settings calloutType=\"simple\">\n\
         \x20     <text-style fieldName=\"{}\" isExpression=\"1\" fontSize=\"9\" fontSizeUnit=\"Point\" fontWeight=\"75\" textColor=\"20,20,20,255\" textOpacity=\"1\" multilineHeight=\"1\" capitalization=\"0\" allowHtml=\"0\">\n\
         \x20       <text-buffer bufferDraw=\"1\" bufferSize=\"1\" bufferSizeUnits=\"MM\" bufferColor=\"255,255,255,255\" bufferOpacity=\"0.85\" bufferNoFill=\"1\" bufferJoinStyle=\"128\" bufferBlendMode=\"0\"/>\n\
         \x20     </text-style>\n\
         \x20     <text-format wrapChar=\"\" autoWrapLength=\"0\" multilineAlign=\"3\" addDirectionSymbol=\"0\" formatNumbers=\"0\" plussign=\"0\"/>\n\
         \x20     <placement {placement} priority=\"5\" offsetType=\"0\" quadOffset=\"4\" overrunDistance=\"0\"/>\n\
         \x20     <rendering obstacle=\"1\" displayAll=\"1\" upsidedownLabels=\"0\" scaleVisibility=\"0\" fontLimitPixelSize=\"0\" drawLabels=\"1\" labelPerPart=\"0\" mergeLines=\"0\"/>\n\
         \x20   </settings>\n\
         \x20 </labeling>\n",
        xml(expression)
    )
}

/// The zones' label expression: `rank · name …` (a missing part left out).
fn zone_label_expression(z: &ZoneStyle) -> String {
    let mut parts = vec![expr_field(z.rank_field)];
    for n in z.name_fields {
        parts.push(expr_text(" · "));
        parts.push(expr_field(n));
    }
    format!("concat({})", parts.join(", "))
}

/// The zones' style: outlines graduated by [`ZoneStyle::field`], labelled `rank · name`.
pub fn zone_style(z: &ZoneStyle) -> Style {
    let breaks = zone_breaks(z.values);
    let top = breaks.last().map_or(1.0, |b| b.1);
    // A zone with no figure is graded with the most: nothing rules out any number.
    let attr = format!("coalesce({}, {top})", expr_field(z.field));
    let label_of = |i: usize, (lo, hi): (f64, f64)| {
        let mut l = format!("{} – {} per ha", number(lo, 2), number(hi, 2));
        if i + 1 == breaks.len() {
            l.push_str(" (or not imaged)");
        }
        l
    };
    let ranges: String = breaks
        .iter()
        .enumerate()
        .map(|(i, &(lo, hi))| {
            format!(
                "      <range lower=\"{lo:.6}\" upper=\"{hi:.6}\" symbol=\"{i}\" label=\"{}\" render=\"true\"/>\n",
                xml(&label_of(i, (lo, hi)))
            )
        })
        .collect();
    let symbols: String = (0..breaks.len())
        .map(|i| zone_symbol(&i.to_string(), zone_colour(i)))
        .collect();
    let label = zone_label_expression(z);
    let qml_body = format!(
        "  <renderer-v2 type=\"graduatedSymbol\" attr=\"{}\" graduatedMethod=\"GraduatedColor\" symbollevels=\"0\" forceraster=\"0\" enableorderby=\"0\">\n\
         \x20   <ranges>\n{ranges}\
         \x20   </ranges>\n\
         \x20   <symbols>\n{symbols}\
         \x20   </symbols>\n\
         \x20   <source-symbol>\n{}\
         \x20   </source-symbol>\n\
         \x20   <mode name=\"equal\"/>\n\
         \x20   <rotation/>\n\
         \x20   <sizescale/>\n\
         \x20 </renderer-v2>\n\
         {}\
         \x20 <layerGeometryType>2</layerGeometryType>\n",
        xml(&attr),
        zone_symbol("0", zone_colour(0)),
        labels(&label, Shape::Polygon),
    );
    let rules: String = breaks
        .iter()
        .enumerate()
        .map(|(i, &b)| zone_sld_rule(z.field, (i, breaks.len()), b, &label_of(i, b)))
        .collect();
    let text = zone_sld_labels(z);
    Style {
        name: "zones by what remains per ha".into(),
        description: format!(
            "zones outlined by {} ({} classes from 0 to {}; a zone with no figure in the top class) and labelled rank · name",
            z.field,
            breaks.len(),
            number(top, 2)
        ),
        qml_body,
        sld: sld_document("zones", &(rules + &text)),
    }
}

/// The SLD rule of the zones' class `i` of `n`, from `lo` to `hi`, labelled `label`.
fn zone_sld_rule(field: &str, (i, n): (usize, usize), (lo, hi): (f64, f64), label: &str) -> String {
    let field = xml(field);
    let upper = format!(
        "<ogc:PropertyIsLessThanOrEqualTo><ogc:PropertyName>{field}</ogc:PropertyName><ogc:Literal>{hi}</ogc:Literal></ogc:PropertyIsLessThanOrEqualTo>"
    );
    let lower = match i {
        0 => format!("<ogc:PropertyIsGreaterThanOrEqualTo><ogc:PropertyName>{field}</ogc:PropertyName><ogc:Literal>{lo}</ogc:Literal></ogc:PropertyIsGreaterThanOrEqualTo>"),
        _ => format!("<ogc:PropertyIsGreaterThan><ogc:PropertyName>{field}</ogc:PropertyName><ogc:Literal>{lo}</ogc:Literal></ogc:PropertyIsGreaterThan>"),
    };
    let mut filter = format!("<ogc:And>{lower}{upper}</ogc:And>");
    if i + 1 == n {
        filter = format!("<ogc:Or>{filter}<ogc:PropertyIsNull><ogc:PropertyName>{field}</ogc:PropertyName></ogc:PropertyIsNull></ogc:Or>");
    }
    let c = hex(zone_colour(i));
    format!(
        "        <se:Rule>\n\
         \x20         <se:Name>{}</se:Name>\n\
         \x20         <ogc:Filter xmlns:ogc=\"http://www.opengis.net/ogc\">{filter}</ogc:Filter>\n\
         \x20         <se:PolygonSymbolizer><se:Stroke><se:SvgParameter name=\"stroke\">#232323</se:SvgParameter><se:SvgParameter name=\"stroke-width\">5</se:SvgParameter></se:Stroke></se:PolygonSymbolizer>\n\
         \x20         <se:PolygonSymbolizer><se:Stroke><se:SvgParameter name=\"stroke\">{c}</se:SvgParameter><se:SvgParameter name=\"stroke-width\">3</se:SvgParameter></se:Stroke></se:PolygonSymbolizer>\n\
         \x20       </se:Rule>\n",
        xml(label)
    )
}

/// The SLD rule that labels the zones `rank · name`.
fn zone_sld_labels(z: &ZoneStyle) -> String {
    let label_parts: String = std::iter::once(z.rank_field)
        .chain(z.name_fields.iter().copied())
        .map(|f| format!("<ogc:PropertyName>{}</ogc:PropertyName>", xml(f)))
        .collect::<Vec<_>>()
        .join(" · ");
    format!(
        "        <se:Rule>\n\
         \x20         <se:TextSymbolizer><se:Label>{label_parts}</se:Label><se:Font><se:SvgParameter name=\"font-size\">12</se:SvgParameter><se:SvgParameter name=\"font-weight\">bold</se:SvgParameter></se:Font><se:Halo><se:Radius>2</se:Radius><se:Fill><se:SvgParameter name=\"fill\">#ffffff</se:SvgParameter></se:Fill></se:Halo><se:Fill><se:SvgParameter name=\"fill\">#141414</se:SvgParameter></se:Fill></se:TextSymbolizer>\n\
         \x20       </se:Rule>\n"
    )
}

/// An SLD 1.1 document of one named layer with `rules`.
fn sld_document(layer: &str, rules: &str) -> String {
    let layer = xml(layer);
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <StyledLayerDescriptor version=\"1.1.0\" xmlns=\"http://www.opengis.net/sld\" xmlns:se=\"http://www.opengis.net/se\" xmlns:ogc=\"http://www.opengis.net/ogc\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" xsi:schemaLocation=\"http://www.opengis.net/sld http://schemas.opengis.net/sld/1.1.0/StyledLayerDescriptor.xsd\">\n\
         \x20 <NamedLayer>\n\
         \x20   <se:Name>{layer}</se:Name>\n\
         \x20   <UserStyle>\n\
         \x20     <se:Name>{layer}</se:Name>\n\
         \x20     <se:FeatureTypeStyle>\n{rules}\
         \x20     </se:FeatureTypeStyle>\n\
         \x20   </UserStyle>\n\
         \x20 </NamedLayer>\n\
         </StyledLayerDescriptor>\n"
    )
}

/// Which layer of items a categorised style is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Items {
    /// Detections (`status`: `used`, `below_min_score`, `outside_raster`).
    Detections,
    /// Reference items (`status` and `found`: found, missed, outside the raster).
    Truth,
}

/// How an item is drawn: its class colour, and its status as the mark's form.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mark {
    /// A used detection, a found reference item: filled.
    Solid,
    /// A detection below the minimum score: hollow, dashed.
    Faint,
    /// A missed reference item: a cross.
    Missed,
    /// Outside the raster: grey.
    Outside,
}

/// A status of a layer's items: the key its style's expression gives, how the legend
/// writes it, its mark, and its SLD filter (field and value pairs, all to hold).
struct Status {
    key: &'static str,
    words: &'static str,
    mark: Mark,
    filters: &'static [(&'static str, &'static str)],
}

/// The statuses of a layer.
fn statuses(items: Items) -> [Status; 3] {
    let status = |key, words, mark, filters| Status {
        key,
        words,
        mark,
        filters,
    };
    match items {
        Items::Detections => [
            status("used", "used", Mark::Solid, &[("status", "used")]),
            status(
                "below_min_score",
                "below the minimum score",
                Mark::Faint,
                &[("status", "below_min_score")],
            ),
            status(
                "outside_raster",
                "outside the raster",
                Mark::Outside,
                &[("status", "outside_raster")],
            ),
        ],
        Items::Truth => [
            status(
                "found",
                "found",
                Mark::Solid,
                &[("status", "used"), ("found", "1")],
            ),
            status(
                "missed",
                "missed",
                Mark::Missed,
                &[("status", "used"), ("found", "0")],
            ),
            status(
                "outside_raster",
                "outside the raster",
                Mark::Outside,
                &[("status", "outside_raster")],
            ),
        ],
    }
}

/// The expression whose value picks an item's category: `class · status`.
fn items_expression(items: Items) -> String {
    let status = match items {
        Items::Detections => expr_field("status"),
        Items::Truth => format!(
            "CASE WHEN {s} = 'outside_raster' THEN 'outside_raster' WHEN {f} THEN 'found' ELSE 'missed' END",
            s = expr_field("status"),
            f = expr_field("found")
        ),
    };
    format!(
        "concat(coalesce({}, ''), ' · ', {status})",
        expr_field("class")
    )
}

/// The symbol of an item of `colour` drawn as `mark`.
fn item_symbol(name: &str, shape: Shape, items: Items, colour: [u8; 3], mark: Mark) -> String {
    let colour = match mark {
        Mark::Outside => OUTSIDE,
        _ => colour,
    };
    match shape {
        Shape::Polygon => {
            let (style, width) = match mark {
                Mark::Faint => ("dash", "0.5"),
                Mark::Missed => ("dot", "0.7"),
                _ => ("solid", "0.6"),
            };
            let casing = symbol_layer(
                "SimpleFill",
                &[
                    ("color", "0,0,0,0".into()),
                    ("style", "no".into()),
                    ("outline_color", "255,255,255,200".into()),
                    ("outline_style", "solid".into()),
                    ("outline_width", "1".into()),
                    ("outline_width_unit", "MM".into()),
                ],
            );
            let line = symbol_layer(
                "SimpleFill",
                &[
                    ("color", "0,0,0,0".into()),
                    ("style", "no".into()),
                    ("outline_color", qgis_rgba(colour, 255)),
                    ("outline_style", style.into()),
                    ("outline_width", width.into()),
                    ("outline_width_unit", "MM".into()),
                ],
            );
            symbol("fill", name, &[casing, line])
        }
        Shape::Point => {
            let form = match (items, mark) {
                (_, Mark::Missed) => "cross2",
                (Items::Truth, _) => "diamond",
                (Items::Detections, _) => "circle",
            };
            let (fill, outline, width, style) = match mark {
                Mark::Solid | Mark::Outside => (
                    qgis_rgba(colour, 255),
                    "255,255,255,255".to_string(),
                    "0.4",
                    "solid",
                ),
                Mark::Faint => ("0,0,0,0".into(), qgis_rgba(colour, 255), "0.5", "dash"),
                Mark::Missed => ("0,0,0,0".into(), qgis_rgba(colour, 255), "0.8", "solid"),
            };
            let size = match items {
                Items::Detections => "2.6",
                Items::Truth => "3.2",
            };
            symbol(
                "marker",
                name,
                &[symbol_layer(
                    "SimpleMarker",
                    &[
                        ("name", form.into()),
                        ("color", fill),
                        ("outline_color", outline),
                        ("outline_style", style.into()),
                        ("outline_width", width.into()),
                        ("outline_width_unit", "MM".into()),
                        ("size", size.into()),
                        ("size_unit", "MM".into()),
                        ("angle", "0".into()),
                    ],
                )],
            )
        }
    }
}

/// The style of detections or reference items: colour by class (`classes`, the
/// layer's classes in the order their colours are given; `None` for items without
/// one), form by status.
pub fn items_style(items: Items, shape: Shape, classes: &[Option<String>]) -> Style {
    let mut categories = String::new();
    let mut symbols = String::new();
    let mut rules = String::new();
    let mut n = 0;
    for (ci, class) in classes.iter().enumerate() {
        let colour = CLASS_COLOURS[ci % CLASS_COLOURS.len()];
        let class_text = class.as_deref().unwrap_or("");
        let class_label = class.as_deref().unwrap_or("no class");
        for Status {
            key,
            words,
            mark,
            filters,
        } in statuses(items)
        {
            let value = format!("{class_text} · {key}");
            let label = format!("{class_label}, {words}");
            categories.push_str(&format!(
                "      <category value=\"{}\" symbol=\"{n}\" label=\"{}\" render=\"true\"/>\n",
                xml(&value),
                xml(&label)
            ));
            symbols.push_str(&item_symbol(&n.to_string(), shape, items, colour, mark));
            let class_filter = match class {
                Some(c) => format!(
                    "<ogc:PropertyIsEqualTo><ogc:PropertyName>class</ogc:PropertyName><ogc:Literal>{}</ogc:Literal></ogc:PropertyIsEqualTo>",
                    xml(c)
                ),
                None => "<ogc:PropertyIsNull><ogc:PropertyName>class</ogc:PropertyName></ogc:PropertyIsNull>".into(),
            };
            let status_filter: String = filters
                .iter()
                .map(|(f, v)| {
                    format!(
                        "<ogc:PropertyIsEqualTo><ogc:PropertyName>{f}</ogc:PropertyName><ogc:Literal>{v}</ogc:Literal></ogc:PropertyIsEqualTo>"
                    )
                })
                .collect();
            rules.push_str(&sld_item_rule(
                &label,
                &format!("<ogc:And>{class_filter}{status_filter}</ogc:And>"),
                shape,
                items,
                match mark {
                    Mark::Outside => OUTSIDE,
                    _ => colour,
                },
                mark,
            ));
            n += 1;
        }
    }
    let source = item_symbol("0", shape, items, CLASS_COLOURS[0], Mark::Solid);
    let qml_body = format!(
        "  <renderer-v2 type=\"categorizedSymbol\" attr=\"{}\" symbollevels=\"0\" forceraster=\"0\" enableorderby=\"0\">\n\
         \x20   <categories>\n{categories}\
         \x20   </categories>\n\
         \x20   <symbols>\n{symbols}\
         \x20   </symbols>\n\
         \x20   <source-symbol>\n{source}\
         \x20   </source-symbol>\n\
         \x20   <rotation/>\n\
         \x20   <sizescale/>\n\
         \x20 </renderer-v2>\n\
         \x20 <layerGeometryType>{}</layerGeometryType>\n",
        xml(&items_expression(items)),
        shape.qgis_type()
    );
    let (name, what) = match items {
        Items::Detections => ("detections", "detections by class (colour) and status: used solid, below the minimum score hollow and dashed, outside the raster grey"),
        Items::Truth => ("truth", "reference items by class (colour) and status: found solid, missed a cross, outside the raster grey"),
    };
    Style {
        name: format!("{name} by class and status"),
        description: what.into(),
        qml_body,
        sld: sld_document(name, &rules),
    }
}

/// An SLD rule drawing one category.
fn sld_item_rule(
    label: &str,
    filter: &str,
    shape: Shape,
    items: Items,
    colour: [u8; 3],
    mark: Mark,
) -> String {
    let c = hex(colour);
    let dash = match mark {
        Mark::Faint => "<se:SvgParameter name=\"stroke-dasharray\">4 2</se:SvgParameter>",
        _ => "",
    };
    let symbolizer = match shape {
        Shape::Polygon => format!(
            "<se:PolygonSymbolizer><se:Stroke><se:SvgParameter name=\"stroke\">{c}</se:SvgParameter><se:SvgParameter name=\"stroke-width\">2</se:SvgParameter>{dash}</se:Stroke></se:PolygonSymbolizer>"
        ),
        Shape::Point => {
            let name = match (items, mark) {
                (_, Mark::Missed) => "x",
                (Items::Truth, _) => "diamond",
                (Items::Detections, _) => "circle",
            };
            let fill = match mark {
                Mark::Solid | Mark::Outside => {
                    format!("<se:Fill><se:SvgParameter name=\"fill\">{c}</se:SvgParameter></se:Fill>")
                }
                _ => String::new(),
            };
            let stroke = match mark {
                Mark::Solid | Mark::Outside => "#ffffff".to_string(),
                _ => c.clone(),
            };
            format!(
                "<se:PointSymbolizer><se:Graphic><se:Mark><se:WellKnownName>{name}</se:WellKnownName>{fill}<se:Stroke><se:SvgParameter name=\"stroke\">{stroke}</se:SvgParameter><se:SvgParameter name=\"stroke-width\">1.5</se:SvgParameter>{dash}</se:Stroke></se:Mark><se:Size>10</se:Size></se:Graphic></se:PointSymbolizer>"
            )
        }
    };
    format!(
        "        <se:Rule>\n\
         \x20         <se:Name>{}</se:Name>\n\
         \x20         <ogc:Filter xmlns:ogc=\"http://www.opengis.net/ogc\">{filter}</ogc:Filter>\n\
         \x20         {symbolizer}\n\
         \x20       </se:Rule>\n",
        xml(label)
    )
}

/// The classes of a layer's features (their `class` property), in first-seen order.
pub fn classes_of(features: &[serde_json::Value]) -> Vec<Option<String>> {
    let mut out: Vec<Option<String>> = Vec::new();
    for f in features {
        let c = f["properties"]["class"].as_str();
        if !out.iter().any(|o| o.as_deref() == c) {
            out.push(c.map(str::to_string));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn breaks_run_from_zero_to_a_round_figure() {
        assert_eq!(nice_ceiling(0.0), 1.0);
        assert_eq!(nice_ceiling(7.3), 10.0);
        assert_eq!(nice_ceiling(2.0), 2.0);
        assert_eq!(nice_ceiling(2.1), 2.5);
        assert_eq!(nice_ceiling(430.0), 500.0);
        let b = zone_breaks(&[Some(3.0), None, Some(41.0)]);
        assert_eq!(b.len(), 5);
        assert_eq!(b[0], (0.0, 10.0));
        assert_eq!(b[4], (40.0, 50.0));
        assert_eq!(zone_breaks(&[None]).last(), Some(&(0.8, 1.0)));
    }

    #[test]
    fn the_zone_style_grades_the_field_and_labels_rank_and_name() {
        let s = zone_style(&ZoneStyle {
            field: ZONE_PER_HA_FIELD,
            rank_field: "rank",
            name_fields: &["name"],
            values: &[Some(12.0), Some(0.5), None],
        });
        let q = s.qml();
        assert!(
            q.contains(
                "type=\"graduatedSymbol\" attr=\"coalesce(&quot;remaining_expected_per_ha&quot;, 20)\""
            ),
            "{q}"
        );
        assert_eq!(q.matches("<range ").count(), 5);
        assert!(
            q.contains("label=\"16 – 20 per ha (or not imaged)\""),
            "{q}"
        );
        assert!(
            q.contains("fieldName=\"concat(&quot;rank&quot;, &apos; · &apos;, &quot;name&quot;)\""),
            "{q}"
        );
        crate::style::parse_xml(&q);
        let sld = crate::style::parse_xml(&s.sld);
        let rules = sld.descendants().filter(|n| n.has_tag_name("Rule")).count();
        assert_eq!(rules, 6);
        assert!(s
            .sld
            .contains("<ogc:PropertyIsNull><ogc:PropertyName>remaining_expected_per_ha"));
    }

    #[test]
    fn items_are_categorised_by_class_and_status() {
        let features = vec![
            json!({"properties": {"class": "PFM-1"}, "geometry": {"type": "Point"}}),
            json!({"properties": {"class": null}, "geometry": {"type": "Point"}}),
            json!({"properties": {"class": "PFM-1"}, "geometry": {"type": "Polygon"}}),
        ];
        let classes = classes_of(&features);
        assert_eq!(classes, vec![Some("PFM-1".to_string()), None]);
        assert_eq!(Shape::of_features(&features), Shape::Point);
        let s = items_style(Items::Truth, Shape::Point, &classes);
        let q = s.qml();
        assert_eq!(q.matches("<category ").count(), 6);
        assert!(
            q.contains("value=\"PFM-1 · missed\" symbol=\"1\" label=\"PFM-1, missed\""),
            "{q}"
        );
        assert!(q.contains("value=\" · found\""), "{q}");
        assert!(q.contains("value=\"cross2\""), "{q}");
        assert!(
            q.contains("<layerGeometryType>0</layerGeometryType>"),
            "{q}"
        );
        crate::style::parse_xml(&q);
        crate::style::parse_xml(&s.sld);
        let d = items_style(Items::Detections, Shape::Polygon, &classes);
        assert!(d.qml().contains("value=\"PFM-1 · below_min_score\""));
        assert!(d.qml().contains("<layerGeometryType>2</layerGeometryType>"));
        assert!(d.sld.contains("stroke-dasharray"));
    }
}
