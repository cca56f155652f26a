//! How the outputs look in a GIS: QGIS styles (QML) and OGC Styled Layer Descriptors
//! (SLD) for every layer the tool writes, and the QGIS project (`report.qgz`) that shows
//! a site's layers together.
//!
//! Everything here is text made from figures; nothing touches a file. The writers in
//! [`crate::io`] and the commands put the texts where QGIS and QField look for them: the
//! GeoPackage's `layer_styles` table, a `.qml` beside each GeoTIFF, the project zip.
//!
//! One colour ramp ([`ramp`]) draws detectability wherever it is drawn: the report's and
//! the forecast's maps, the rasters' styles, their legends.

pub mod project;
pub mod ramp;
pub mod raster;
pub mod vector;

/// The QGIS version the styles and the project are written as: the oldest the project
/// supports (Debian 12's); later versions read them as they are.
pub const QGIS_VERSION: &str = "3.22.16-Białowieża";

/// A style of one layer, in the two forms a GeoPackage's `layer_styles` table holds.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    /// A short name (`styleName`).
    pub name: String,
    /// What it shows, in a sentence (`description`).
    pub description: String,
    /// The QML elements inside `<qgis>` (or a project's `<maplayer>`): renderer,
    /// labels, opacity. [`Style::qml`] wraps them as a document.
    pub qml_body: String,
    /// The same style as an SLD 1.1 document, for GIS other than QGIS.
    pub sld: String,
}

impl Style {
    /// The style as a QML document: what a `.qml` file and `styleQML` hold.
    pub fn qml(&self) -> String {
        format!(
            "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>\n\
             <qgis version=\"{QGIS_VERSION}\" styleCategories=\"AllStyleCategories\">\n{}</qgis>\n",
            self.qml_body
        )
    }
}

/// The styles of a report's layers.
#[derive(Debug, Clone, PartialEq)]
pub struct SiteStyles {
    /// Zones, graduated by [`vector::ZONE_PER_HA_FIELD`].
    pub zones: Style,
    /// Detections by class and status.
    pub detections: Style,
    /// Their shape.
    pub detections_shape: vector::Shape,
    /// Reference items by class and status, with truth.
    pub truth: Option<Style>,
    /// Their shape.
    pub truth_shape: vector::Shape,
    /// The reference class's detectability, band 1 of the GeoPackage's raster.
    pub detectability: Style,
}

/// The styles of a report's layers, from its GeoJSON features (the figures and classes
/// they hold pick the classes of each style); `reference` names the detectability band.
pub fn site_styles(
    zones: &[serde_json::Value],
    detections: &[serde_json::Value],
    truth: Option<&[serde_json::Value]>,
    reference: &str,
) -> SiteStyles {
    let values: Vec<Option<f64>> = zones
        .iter()
        .map(|f| f["properties"][vector::ZONE_PER_HA_FIELD].as_f64())
        .collect();
    let zone_style = vector::zone_style(&vector::ZoneStyle {
        field: vector::ZONE_PER_HA_FIELD,
        rank_field: "rank",
        name_fields: &["name"],
        values: &values,
    });
    let detections_shape = vector::Shape::of_features(detections);
    let truth_shape = truth.map_or(vector::Shape::Point, vector::Shape::of_features);
    // One colour per class across both layers: the detections' classes first.
    let mut classes = vector::classes_of(detections);
    for c in truth.map(vector::classes_of).unwrap_or_default() {
        if !classes.contains(&c) {
            classes.push(c);
        }
    }
    SiteStyles {
        zones: zone_style,
        detections: vector::items_style(vector::Items::Detections, detections_shape, &classes),
        detections_shape,
        truth: truth.map(|_| vector::items_style(vector::Items::Truth, truth_shape, &classes)),
        truth_shape,
        detectability: raster::band_style(&raster::BandRamp::detectability(
            1,
            &format!("detectability of {reference}"),
        )),
    }
}

/// Text escaped for an XML attribute or element.
pub fn xml(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // XML 1.0 cannot hold other control characters, even escaped.
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

/// A field name quoted for a QGIS expression (`"name"`).
pub fn expr_field(name: &str) -> String {
    format!("\"{}\"", name.replace('"', "\"\""))
}

/// A text quoted for a QGIS expression (`'text'`).
pub fn expr_text(s: &str) -> String {
    format!("'{}'", s.replace('\'', "''"))
}

/// A colour as QGIS writes it in a QML (`r,g,b,a`).
pub fn qgis_rgba([r, g, b]: [u8; 3], alpha: u8) -> String {
    format!("{r},{g},{b},{alpha}")
}

/// A colour as `#rrggbb`.
pub fn hex([r, g, b]: [u8; 3]) -> String {
    format!("#{r:02x}{g:02x}{b:02x}")
}

/// Parses a style or project for a test: XML with the DOCTYPE QGIS writes.
#[cfg(test)]
pub(crate) fn parse_xml(text: &str) -> roxmltree::Document<'_> {
    let opts = roxmltree::ParsingOptions {
        allow_dtd: true,
        ..Default::default()
    };
    roxmltree::Document::parse_with_options(text, opts).expect("well-formed XML")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xml_escapes_markup_and_drops_controls() {
        assert_eq!(
            xml("a<b & \"c\" 'd'>"),
            "a&lt;b &amp; &quot;c&quot; &apos;d&apos;&gt;"
        );
        assert_eq!(xml("x\u{1}y\nz"), "x\u{FFFD}y\nz");
        assert_eq!(expr_field("ra\"nk"), "\"ra\"\"nk\"");
        assert_eq!(expr_text("it's"), "'it''s'");
        assert_eq!(hex([1, 170, 255]), "#01aaff");
    }

    #[test]
    fn a_qml_document_wraps_its_body() {
        let s = Style {
            name: "n".into(),
            description: "d".into(),
            qml_body: "<x/>\n".into(),
            sld: String::new(),
        };
        let q = s.qml();
        assert!(q.starts_with("<!DOCTYPE qgis"), "{q}");
        assert!(q.contains("<qgis version=\"3.22"), "{q}");
        assert!(q.ends_with("<x/>\n</qgis>\n"), "{q}");
        assert_eq!(parse_xml(&q).root_element().tag_name().name(), "qgis");
    }
}
