//! A QGIS project (`.qgs` XML): the layers of a site, styled, in its CRS, with paths
//! relative to the project, so that the folder opens as it is wherever it is copied
//! (QGIS, QField).

use super::vector::Shape;
use super::{xml, Style, QGIS_VERSION};

/// Where a layer's data are.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// A raster GDAL reads: its data source as QGIS writes it (`./detectability.tif`,
    /// `GPKG:./report.gpkg:detectability`).
    Raster(String),
    /// A vector layer OGR reads (`./report.gpkg|layername=zones`), with the geometry
    /// its features have.
    Vector(String, Shape),
}

/// One layer of the project.
#[derive(Debug, Clone, PartialEq)]
pub struct Layer<'a> {
    /// Its name in the layer list (also its id, made unique by its position).
    pub name: &'a str,
    /// Its data.
    pub source: Source,
    /// Its style: for a raster, the QML body holds the opacity.
    pub style: Option<&'a Style>,
}

/// The project of `layers`, listed from the bottom of the drawing up (the first is drawn
/// first, under the others), in the CRS given by its WKT, showing `extent`
/// (`[xmin, ymin, xmax, ymax]` in that CRS).
pub fn qgs(title: &str, crs_wkt: &str, extent: [f64; 4], layers: &[Layer]) -> String {
    let srs = spatialrefsys(crs_wkt);
    let ids: Vec<String> = layers
        .iter()
        .enumerate()
        // QGIS keeps an id only when it is longer than 10 characters.
        .map(|(i, l)| format!("clearsight_{}_{i}", id_text(l.name)))
        .collect();
    // The layer tree lists the top layer first.
    let tree: String = layers
        .iter()
        .zip(&ids)
        .rev()
        .map(|(l, id)| {
            let (src, provider) = source_and_provider(&l.source);
            format!(
                "    <layer-tree-layer expanded=\"1\" checked=\"Qt::Checked\" id=\"{}\" name=\"{}\" source=\"{}\" providerKey=\"{provider}\">\n\
                 \x20     <customproperties/>\n\
                 \x20   </layer-tree-layer>\n",
                xml(id),
                xml(l.name),
                xml(src)
            )
        })
        .collect();
    let order: String = ids
        .iter()
        .rev()
        .map(|id| format!("    <layer id=\"{}\"/>\n", xml(id)))
        .collect();
    let ext = extent_xml(extent, "    ");
    let maplayers: String = layers
        .iter()
        .zip(&ids)
        .map(|(l, id)| maplayer(l, id, &srs, extent))
        .collect();
    format!(
        "<!DOCTYPE qgis PUBLIC 'http://mrcc.com/qgis.dtd' 'SYSTEM'>\n\
         <qgis projectname=\"{title}\" version=\"{QGIS_VERSION}\">\n\
         \x20 <homePath path=\"\"/>\n\
         \x20 <title>{title}</title>\n\
         \x20 <autotransaction active=\"0\"/>\n\
         \x20 <evaluateDefaultValues active=\"0\"/>\n\
         \x20 <trust active=\"0\"/>\n\
         \x20 <projectCrs>\n{srs}\
         \x20 </projectCrs>\n\
         \x20 <layer-tree-group>\n\
         \x20   <customproperties/>\n{tree}\
         \x20   <custom-order enabled=\"0\"/>\n\
         \x20 </layer-tree-group>\n\
         \x20 <mapcanvas annotationsVisible=\"1\" name=\"theMapCanvas\">\n\
         \x20   <units>meters</units>\n\
         \x20   <extent>\n{ext}\
         \x20   </extent>\n\
         \x20   <rotation>0</rotation>\n\
         \x20   <destinationsrs>\n{srs}\
         \x20   </destinationsrs>\n\
         \x20   <rendermaptile>0</rendermaptile>\n\
         \x20 </mapcanvas>\n\
         \x20 <projectlayers>\n{maplayers}\
         \x20 </projectlayers>\n\
         \x20 <layerorder>\n{order}\
         \x20 </layerorder>\n\
         \x20 <properties>\n\
         \x20   <SpatialRefSys>\n\
         \x20     <ProjectionsEnabled type=\"int\">1</ProjectionsEnabled>\n\
         \x20   </SpatialRefSys>\n\
         \x20   <Paths>\n\
         \x20     <Absolute type=\"bool\">false</Absolute>\n\
         \x20   </Paths>\n\
         \x20 </properties>\n\
         </qgis>\n",
        title = xml(title),
    )
}

/// A name as an id: letters, digits and `_` only.
fn id_text(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}

/// The data source and QGIS's provider of a source.
fn source_and_provider(s: &Source) -> (&str, &'static str) {
    match s {
        Source::Raster(p) => (p, "gdal"),
        Source::Vector(p, _) => (p, "ogr"),
    }
}

/// A CRS as QGIS records it, by its WKT (the id 0 tells QGIS to read the WKT).
fn spatialrefsys(wkt: &str) -> String {
    format!(
        "    <spatialrefsys nativeFormat=\"Wkt\">\n\
         \x20     <wkt>{}</wkt>\n\
         \x20     <proj4></proj4>\n\
         \x20     <srsid>0</srsid>\n\
         \x20     <srid>0</srid>\n\
         \x20     <authid></authid>\n\
         \x20     <description></description>\n\
         \x20     <projectionacronym></projectionacronym>\n\
         \x20     <ellipsoidacronym></ellipsoidacronym>\n\
         \x20     <geographicflag>false</geographicflag>\n\
         \x20   </spatialrefsys>\n",
        xml(wkt)
    )
}

/// An extent's four elements.
fn extent_xml([xmin, ymin, xmax, ymax]: [f64; 4], indent: &str) -> String {
    format!(
        "{indent}<xmin>{xmin}</xmin>\n{indent}<ymin>{ymin}</ymin>\n{indent}<xmax>{xmax}</xmax>\n{indent}<ymax>{ymax}</ymax>\n"
    )
}

/// A `<maplayer>`: its data, CRS and style.
fn maplayer(l: &Layer, id: &str, srs: &str, extent: [f64; 4]) -> String {
    let (src, provider) = source_and_provider(&l.source);
    let style = l.style.map_or("", |s| s.qml_body.as_str());
    let head = match &l.source {
        Source::Raster(_) => "<maplayer type=\"raster\" autoRefreshEnabled=\"0\" refreshOnNotifyEnabled=\"0\" styleCategories=\"AllStyleCategories\" hasScaleBasedVisibilityFlag=\"0\" minScale=\"1e+08\" maxScale=\"0\">".to_string(),
        Source::Vector(_, shape) => {
            let (geometry, wkb) = match shape {
                Shape::Point => ("Point", "Point"),
                Shape::Polygon => ("Polygon", "MultiPolygon"),
            };
            format!("<maplayer type=\"vector\" geometry=\"{geometry}\" wkbType=\"{wkb}\" autoRefreshEnabled=\"0\" refreshOnNotifyEnabled=\"0\" styleCategories=\"AllStyleCategories\" hasScaleBasedVisibilityFlag=\"0\" minScale=\"1e+08\" maxScale=\"0\" labelsEnabled=\"1\" readOnly=\"0\" simplifyDrawingHints=\"0\" simplifyLocal=\"1\" simplifyAlgorithm=\"0\" simplifyDrawingTol=\"1\" simplifyMaxScale=\"1\">")
        }
    };
    let encoding = match provider {
        "ogr" => " encoding=\"UTF-8\"",
        _ => "",
    };
    format!(
        "    {head}\n\
         \x20     <extent>\n{}\
         \x20     </extent>\n\
         \x20     <id>{}</id>\n\
         \x20     <datasource>{}</datasource>\n\
         \x20     <layername>{}</layername>\n\
         \x20     <srs>\n{srs}\
         \x20     </srs>\n\
         \x20     <provider{encoding}>{provider}</provider>\n\
         {style}\
         \x20   </maplayer>\n",
        extent_xml(extent, "        "),
        xml(id),
        xml(src),
        xml(l.name),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::style::raster::{band_style, BandRamp};

    #[test]
    fn layers_are_listed_top_first_and_drawn_bottom_first() {
        let raster = band_style(&BandRamp::detectability(1, "detectability"));
        let layers = [
            Layer {
                name: "orthomosaic",
                source: Source::Raster("../site/ortho.tif".into()),
                style: None,
            },
            Layer {
                name: "detectability",
                source: Source::Raster("GPKG:./report.gpkg:detectability".into()),
                style: Some(&raster),
            },
            Layer {
                name: "zones",
                source: Source::Vector("./report.gpkg|layername=zones".into(), Shape::Polygon),
                style: None,
            },
        ];
        let q = qgs("Site <1>", "PROJCS[\"x\"]", [0.0, 1.0, 2.0, 3.0], &layers);
        let doc = crate::style::parse_xml(&q);
        let tree: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("layer-tree-layer"))
            .filter_map(|n| n.attribute("name"))
            .collect();
        assert_eq!(tree, ["zones", "detectability", "orthomosaic"]);
        let sources: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("datasource"))
            .filter_map(|n| n.text())
            .collect();
        assert_eq!(sources[0], "../site/ortho.tif");
        assert!(q.contains("<title>Site &lt;1&gt;</title>"), "{q}");
        assert!(q.contains("<Absolute type=\"bool\">false</Absolute>"));
        assert!(q.contains("singlebandpseudocolor"));
        assert!(q.contains("<wkt>PROJCS[&quot;x&quot;]</wkt>"));
    }
}
