//! Raster styles: one band drawn on a colour ramp (QGIS's single-band pseudocolour
//! renderer), nodata clear.

use super::{hex, ramp, xml, Style};

/// A band drawn on a ramp of stops between two values.
#[derive(Debug, Clone, PartialEq)]
pub struct BandRamp<'a> {
    /// The band, from 1.
    pub band: usize,
    /// What the band is (the style's name and the legend's title).
    pub title: &'a str,
    /// Stops: value and colour, ascending.
    pub stops: &'a [(f64, [u8; 3])],
    /// Opacity, 0–1.
    pub opacity: f64,
}

impl BandRamp<'_> {
    /// Detectability (0–1) of `band` on the detectability ramp ([`ramp::STOPS`]).
    pub fn detectability(band: usize, title: &str) -> BandRamp<'_> {
        BandRamp {
            band,
            title,
            stops: &ramp::STOPS,
            opacity: 1.0,
        }
    }
}

/// A number as a style writes it: the shortest text that reads back as `v`.
fn num(v: f64) -> String {
    format!("{v}")
}

/// The style of a band on a ramp.
pub fn band_style(b: &BandRamp) -> Style {
    let (lo, hi) = (
        b.stops.first().map_or(0.0, |s| s.0),
        b.stops.last().map_or(1.0, |s| s.0),
    );
    let qml_body = qml_body(b, lo, hi);
    let sld = sld(b);
    Style {
        name: b.title.to_string(),
        description: format!(
            "band {} ({}) from {} to {} on a colour-blind-safe ramp; no value is clear",
            b.band,
            b.title,
            num(lo),
            num(hi)
        ),
        qml_body,
        sld,
    }
}

/// The QML renderer of a band on a ramp from `lo` to `hi`.
fn qml_body(b: &BandRamp, lo: f64, hi: f64) -> String {
    let items: String = b
        .stops
        .iter()
        .map(|(v, c)| {
            format!(
                "            <item alpha=\"255\" value=\"{}\" label=\"{}\" color=\"{}\"/>\n",
                num(*v),
                num(*v),
                hex(*c)
            )
        })
        .collect();
    format!(
        "  <pipe>\n\
         \x20   <rasterrenderer type=\"singlebandpseudocolor\" band=\"{band}\" opacity=\"{opacity}\" alphaBand=\"-1\" classificationMin=\"{lo}\" classificationMax=\"{hi}\" nodataColor=\"\">\n\
         \x20     <rasterTransparency/>\n\
         \x20     <minMaxOrigin>\n\
         \x20       <limits>None</limits>\n\
         \x20       <extent>WholeRaster</extent>\n\
         \x20       <statAccuracy>Estimated</statAccuracy>\n\
         \x20       <cumulativeCutLower>0.02</cumulativeCutLower>\n\
         \x20       <cumulativeCutUpper>0.98</cumulativeCutUpper>\n\
         \x20       <stdDevFactor>2</stdDevFactor>\n\
         \x20     </minMaxOrigin>\n\
         \x20     <rastershader>\n\
         \x20       <colorrampshader colorRampType=\"INTERPOLATED\" classificationMode=\"1\" clip=\"0\" minimumValue=\"{lo}\" maximumValue=\"{hi}\" labelPrecision=\"2\">\n\
         {items}\
         \x20       </colorrampshader>\n\
         \x20     </rastershader>\n\
         \x20   </rasterrenderer>\n\
         \x20   <brightnesscontrast brightness=\"0\" contrast=\"0\" gamma=\"1\"/>\n\
         \x20   <huesaturation saturation=\"0\" colorizeOn=\"0\" grayscaleMode=\"0\" colorizeStrength=\"100\" colorizeRed=\"255\" colorizeGreen=\"128\" colorizeBlue=\"128\"/>\n\
         \x20   <rasterresampler maxOversampling=\"2\"/>\n\
         \x20 </pipe>\n\
         \x20 <blendMode>0</blendMode>\n",
        band = b.band,
        opacity = num(b.opacity),
        lo = num(lo),
        hi = num(hi),
    )
}

/// The SLD of a band on a ramp.
fn sld(b: &BandRamp) -> String {
    let points: String = b
        .stops
        .iter()
        .map(|(v, c)| {
            format!(
                "              <se:InterpolationPoint><se:Data>{}</se:Data><se:Value>{}</se:Value></se:InterpolationPoint>\n",
                num(*v),
                hex(*c)
            )
        })
        .collect();
    let title = xml(b.title);
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <StyledLayerDescriptor version=\"1.1.0\" xmlns=\"http://www.opengis.net/sld\" xmlns:se=\"http://www.opengis.net/se\" xmlns:ogc=\"http://www.opengis.net/ogc\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" xsi:schemaLocation=\"http://www.opengis.net/sld http://schemas.opengis.net/sld/1.1.0/StyledLayerDescriptor.xsd\">\n\
         \x20 <NamedLayer>\n\
         \x20   <se:Name>{title}</se:Name>\n\
         \x20   <UserStyle>\n\
         \x20     <se:Name>{title}</se:Name>\n\
         \x20     <se:FeatureTypeStyle>\n\
         \x20       <se:Rule>\n\
         \x20         <se:RasterSymbolizer>\n\
         \x20           <se:ChannelSelection><se:GrayChannel><se:SourceChannelName>{band}</se:SourceChannelName></se:GrayChannel></se:ChannelSelection>\n\
         \x20           <se:ColorMap>\n\
         \x20             <se:Interpolate fallbackValue=\"#00000000\">\n\
         \x20             <se:LookupValue>Rasterdata</se:LookupValue>\n\
         {points}\
         \x20             </se:Interpolate>\n\
         \x20           </se:ColorMap>\n\
         \x20         </se:RasterSymbolizer>\n\
         \x20       </se:Rule>\n\
         \x20     </se:FeatureTypeStyle>\n\
         \x20   </UserStyle>\n\
         \x20 </NamedLayer>\n\
         </StyledLayerDescriptor>\n",
        band = b.band,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_detectability_style_names_its_band_and_every_stop() {
        let s = band_style(&BandRamp::detectability(3, "detectability_5cm"));
        let q = s.qml();
        assert!(
            q.contains("type=\"singlebandpseudocolor\" band=\"3\""),
            "{q}"
        );
        assert!(
            q.contains("classificationMin=\"0\" classificationMax=\"1\""),
            "{q}"
        );
        assert_eq!(q.matches("<item ").count(), ramp::STOPS.len());
        assert!(
            q.contains("value=\"0.5\" label=\"0.5\" color=\"#21918c\""),
            "{q}"
        );
        assert!(s
            .sld
            .contains("<se:SourceChannelName>3</se:SourceChannelName>"));
        assert_eq!(s.sld.matches("<se:InterpolationPoint>").count(), 11);
        crate::style::parse_xml(&q);
        crate::style::parse_xml(&s.sld);
    }
}
