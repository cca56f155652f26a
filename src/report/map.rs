//! The report's map: the detectability raster as an embedded PNG with zones, detections
//! and truth items drawn over it in SVG, optionally over an orthomosaic, in a frame of
//! coordinate ticks with a scale bar and north arrow ([`super::frame`]). Hover details
//! are SVG `<title>` elements, so the map needs no script.
//!
//! Layers, bottom to top: orthomosaic (`image.ortho`), detectability (`image.detlayer`,
//! semi-transparent over an orthomosaic, class `over`), zones, markers, scale bar and
//! north arrow. The page's CSS hides or fades `.detlayer` from a control next to the map.

use std::fmt::Write;

use super::frame::{furniture_svg, ticks_svg, Frame, MARGIN_PX};
use super::svg::{esc, n2};
use crate::geometry::items::Footprint;

/// A zone outline to draw.
pub struct MapZone<'a> {
    /// Polygons (exterior and holes), world coordinates.
    pub polygons: &'a [Vec<Vec<(f64, f64)>>],
    /// Short label drawn at the zone (its rank).
    pub label: String,
    /// Hover text.
    pub tooltip: String,
}

/// A detection or truth marker to draw.
pub struct MapItem {
    /// Where.
    pub footprint: Footprint,
    /// Style: `det`, `det-low` (below the score threshold), `truth-found`, `truth-missed`.
    pub class: &'static str,
    /// Hover text.
    pub tooltip: String,
}

/// An image under the detectability layer.
pub struct Underlay<'a> {
    /// The image as a data URI.
    pub uri: &'a str,
    /// World extent `(xmin, ymin, xmax, ymax)` it covers.
    pub extent: (f64, f64, f64, f64),
}

/// Width of the map's drawing area in px (the page scales it down to fit).
pub const MAP_WIDTH_PX: f64 = 1000.0;

/// The most pixels an orthomosaic is read at on its long side (a tall site's map is
/// taller than [`MAP_WIDTH_PX`]); it is read at map size below that.
pub const ORTHO_MAX_PX: usize = 1600;

/// What the map shows.
pub struct MapSpec<'a> {
    /// World extent `(xmin, ymin, xmax, ymax)` of the raster.
    pub extent: (f64, f64, f64, f64),
    /// Ground metres per world unit (for the scale bar).
    pub metres_per_unit: f64,
    /// The raster as a data URI.
    pub image_uri: &'a str,
    /// An orthomosaic to draw under it; the raster is then drawn semi-transparent.
    pub underlay: Option<Underlay<'a>>,
    /// Zones.
    pub zones: Vec<MapZone<'a>>,
    /// Markers.
    pub items: Vec<MapItem>,
    /// Width of the drawing area in px (the SVG adds [`MARGIN_PX`] for the ticks).
    pub width_px: f64,
}

/// The most markers drawn; beyond it, an evenly spaced subset is drawn and the map says so
/// (every item is still in the report's tables and GeoJSON).
pub const MAX_MARKERS: usize = 20_000;

/// Renders the map as an inline SVG element. Ring vertices less than half a screen pixel
/// from the last one drawn are skipped, so a zone of a million vertices draws as a few
/// thousand; at most [`MAX_MARKERS`] markers are drawn.
pub fn map_svg(spec: &MapSpec) -> String {
    let (xmin, ymin, xmax, ymax) = spec.extent;
    let w = spec.width_px;
    let scale = w / (xmax - xmin).max(f64::MIN_POSITIVE);
    let h = (ymax - ymin) * scale;
    let sx = |x: f64| (x - xmin) * scale;
    let sy = |y: f64| (ymax - y) * scale;
    let frame = Frame {
        extent: spec.extent,
        scale,
        metres_per_unit: spec.metres_per_unit,
    };
    let (ml, mt, mr, mb) = MARGIN_PX;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg class="map" viewBox="0 0 {w} {h}" width="{w}" height="{h}" xmlns="http://www.w3.org/2000/svg" role="img" aria-label="Detectability map">"#,
        w = n2(w + ml + mr),
        h = n2(h + mt + mb)
    );
    let _ = write!(
        s,
        r#"<defs><clipPath id="mapclip"><rect x="0" y="0" width="{}" height="{}"/></clipPath></defs>"#,
        n2(w),
        n2(h)
    );
    let _ = write!(
        s,
        r#"<g transform="translate({} {})" clip-path="url(#mapclip)">"#,
        n2(ml),
        n2(mt)
    );
    if let Some(u) = &spec.underlay {
        let (a, b, c, d) = u.extent;
        let _ = write!(
            s,
            r#"<image class="ortho" href="{}" x="{}" y="{}" width="{}" height="{}" preserveAspectRatio="none"/>"#,
            u.uri,
            n2(sx(a)),
            n2(sy(d)),
            n2((c - a) * scale),
            n2((d - b) * scale)
        );
    }
    let _ = write!(
        s,
        r#"<image class="{}" href="{}" x="0" y="0" width="{}" height="{}" preserveAspectRatio="none" style="image-rendering:pixelated"/>"#,
        if spec.underlay.is_some() {
            "detlayer over"
        } else {
            "detlayer"
        },
        spec.image_uri,
        n2(w),
        n2(h)
    );
    for z in &spec.zones {
        let mut d = String::new();
        for ring in z.polygons.iter().flatten() {
            let mut last: Option<(f64, f64)> = None;
            for p in ring {
                let q = (sx(p.0), sy(p.1));
                if last.is_some_and(|l| (l.0 - q.0).abs() < 0.5 && (l.1 - q.1).abs() < 0.5) {
                    continue;
                }
                let m = if last.is_none() { "M" } else { "L" };
                let _ = write!(d, "{m}{},{} ", n2(q.0), n2(q.1));
                last = Some(q);
            }
            d.push_str("Z ");
        }
        let (cx, cy) = label_point(z.polygons);
        let _ = write!(
            s,
            r#"<g class="zone"><path d="{}" fill-rule="evenodd"><title>{}</title></path><text x="{}" y="{}">{}</text></g>"#,
            d.trim_end(),
            esc(&z.tooltip),
            n2(sx(cx)),
            n2(sy(cy)),
            esc(&z.label)
        );
    }
    let step = spec.items.len().div_ceil(MAX_MARKERS).max(1);
    for it in spec.items.iter().step_by(step) {
        let t = esc(&it.tooltip);
        match it.footprint {
            Footprint::Box {
                xmin: a,
                ymin: b,
                xmax: c,
                ymax: d,
            } if it.class.starts_with("det") => {
                let (bw, bh) = (((c - a) * scale).max(5.0), ((d - b) * scale).max(5.0));
                let (cx, cy) = (sx(0.5 * (a + c)), sy(0.5 * (b + d)));
                let _ = write!(
                    s,
                    r#"<rect class="{}" x="{}" y="{}" width="{}" height="{}"><title>{t}</title></rect>"#,
                    it.class,
                    n2(cx - bw / 2.0),
                    n2(cy - bh / 2.0),
                    n2(bw),
                    n2(bh)
                );
            }
            fp => {
                let (x, y) = fp.centre();
                let _ = write!(
                    s,
                    r#"<circle class="{}" cx="{}" cy="{}" r="6"><title>{t}</title></circle>"#,
                    it.class,
                    n2(sx(x)),
                    n2(sy(y))
                );
            }
        }
    }
    if step > 1 {
        let _ = write!(
            s,
            r#"<text class="note" x="8" y="18">every {step}th of {} markers drawn</text>"#,
            spec.items.len()
        );
    }
    s.push_str(&furniture_svg(&frame));
    s.push_str("</g>");
    // The frame and ticks last, so the frame line is drawn over the imagery's edge.
    s.push_str(&ticks_svg(&frame));
    s.push_str("</svg>");
    s
}

/// A point to place a zone's label: the centre of its largest exterior ring's bounding box.
fn label_point(polygons: &[Vec<Vec<(f64, f64)>>]) -> (f64, f64) {
    let mut best = (0.0, (0.0, 0.0));
    for p in polygons {
        if let Some(ring) = p.first() {
            let (mut a, mut b, mut c, mut d) = (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            );
            for q in ring {
                a = a.min(q.0);
                b = b.min(q.1);
                c = c.max(q.0);
                d = d.max(q.1);
            }
            let area = (c - a) * (d - b);
            if area > best.0 {
                best = (area, (0.5 * (a + c), 0.5 * (b + d)));
            }
        }
    }
    best.1
}

/// A horizontal colour-bar legend for detectability 0–100 %.
pub fn legend_svg(colour: impl Fn(f64) -> String) -> String {
    let mut s = String::from(
        r#"<svg class="legend" viewBox="0 0 320 42" width="320" height="42" xmlns="http://www.w3.org/2000/svg"><defs><linearGradient id="dg">"#,
    );
    for i in 0..=10 {
        let v = i as f64 / 10.0;
        let _ = write!(
            s,
            r#"<stop offset="{}%" stop-color="{}"/>"#,
            i * 10,
            colour(v)
        );
    }
    s.push_str(r##"</linearGradient></defs><rect x="10" y="4" width="300" height="14" fill="url(#dg)" stroke="#444"/>"##);
    for i in 0..=4 {
        let x = 10.0 + 75.0 * i as f64;
        let _ = write!(
            s,
            r#"<text x="{x}" y="34" text-anchor="middle">{}%</text>"#,
            i * 25
        );
    }
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn map_places_items_and_escapes_text() {
        let ring = vec![vec![vec![
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 5.0),
            (0.0, 5.0),
            (0.0, 0.0),
        ]]];
        let spec = MapSpec {
            extent: (0.0, 0.0, 10.0, 5.0),
            metres_per_unit: 1.0,
            image_uri: "data:image/png;base64,AA",
            underlay: None,
            zones: vec![MapZone {
                polygons: &ring,
                label: "1".into(),
                tooltip: "<script>alert(1)</script>".into(),
            }],
            items: vec![MapItem {
                footprint: Footprint::Point { x: 5.0, y: 5.0 },
                class: "truth-found",
                tooltip: "M1".into(),
            }],
            width_px: 200.0,
        };
        let svg = map_svg(&spec);
        // 200 × 100 px drawing area, plus the tick margins.
        assert!(svg.contains(r#"viewBox="0 0 238.00 134.00""#), "{svg}");
        assert!(svg.contains(r#"<g transform="translate(26.00 8.00)""#));
        assert!(svg.contains(r#"class="detlayer""#) && !svg.contains("ortho"));
        assert!(
            svg.contains(">2 m</text>"),
            "scale bar: a quarter of 10 m → 2 m"
        );
        assert!(svg.contains(r#"class="north""#));
        assert!(svg.contains("&lt;script&gt;") && !svg.contains("<script>"));
        assert!(
            svg.contains(r#"cx="100.00" cy="0.00""#),
            "north edge maps to y = 0: {svg}"
        );
        assert!(svg.contains("M0.00,100.00 L200.00,100.00"));
    }
}
