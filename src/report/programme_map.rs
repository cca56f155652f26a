//! The programme's overview map: every site's zones in WGS84, drawn in an
//! equirectangular projection scaled at the sites' mean latitude (true to a few per cent
//! over a programme's extent), coloured by expected remaining items per hectare, with a
//! marker per site so that sites too small to see at this scale can still be found.
//! Hover text is an SVG `<title>`; for a touch screen, each zone and site with an anchor
//! links to its card on the page (shown by `:target`), a site's marker through an
//! invisible hit circle (class `hit`) that the page's CSS sizes for a finger.

use std::fmt::Write as _;

use super::svg::{esc, link, n2};

/// Drawing width in px.
const WIDTH: f64 = 960.0;
/// Drawing height in px.
const HEIGHT: f64 = 540.0;
/// Margin around the drawing, px.
const MARGIN: f64 = 24.0;
/// Site labels are drawn up to this many sites (beyond, markers only, names on hover).
const MAX_LABELS: usize = 40;

/// One zone on the map.
#[derive(Debug, Clone)]
pub struct MapZone {
    /// Polygons of rings of (lon, lat).
    pub polygons: Vec<Vec<Vec<(f64, f64)>>>,
    /// CSS fill colour.
    pub colour: String,
    /// Hover text.
    pub tooltip: String,
    /// The id of its card on the page, which it links to; empty for none.
    pub anchor: String,
}

/// One site on the map.
#[derive(Debug, Clone)]
pub struct MapSite {
    /// Label (its rank in the site table, or its name).
    pub label: String,
    /// Hover text.
    pub tooltip: String,
    /// Marker colour (its most urgent zone's).
    pub colour: String,
    /// The id of its card on the page, which its marker links to; empty for none.
    pub anchor: String,
    /// Its zones.
    pub zones: Vec<MapZone>,
}

/// (lon, lat) bounds of every zone.
fn bounds(sites: &[MapSite]) -> Option<(f64, f64, f64, f64)> {
    let mut b: Option<(f64, f64, f64, f64)> = None;
    for p in sites
        .iter()
        .flat_map(|s| &s.zones)
        .flat_map(|z| &z.polygons)
        .flatten()
        .flatten()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
    {
        b = Some(match b {
            None => (p.0, p.1, p.0, p.1),
            Some((a, c, d, e)) => (a.min(p.0), c.min(p.1), d.max(p.0), e.max(p.1)),
        });
    }
    b
}

fn site_centre(s: &MapSite) -> Option<(f64, f64)> {
    bounds(std::slice::from_ref(s)).map(|(a, b, c, d)| (0.5 * (a + c), 0.5 * (b + d)))
}

/// A round length for the scale bar: 1, 2 or 5 × 10ⁿ metres, at most `max_m`.
fn nice_length(max_m: f64) -> f64 {
    let p = 10f64.powf(max_m.log10().floor());
    [5.0, 2.0, 1.0]
        .into_iter()
        .map(|m| m * p)
        .find(|&l| l <= max_m)
        .unwrap_or(p)
}

/// The map as an SVG element; every text escaped.
pub fn programme_map_svg(sites: &[MapSite]) -> String {
    let Some(bounds) = bounds(sites) else {
        return String::from(r#"<p class="sub">No zone has a geometry to draw.</p>"#);
    };
    let frame = Frame::around(bounds);
    let mut s = format!(
        r#"<svg class="pmap" viewBox="0 0 {w} {h}" width="{w}" height="{h}" xmlns="http://www.w3.org/2000/svg" role="img" aria-label="Map of the programme's sites"><rect class="frame" x="0.5" y="0.5" width="{w1}" height="{h1}"/>"#,
        w = WIDTH,
        h = HEIGHT,
        w1 = WIDTH - 1.0,
        h1 = HEIGHT - 1.0
    );
    for site in sites {
        draw_zones(&mut s, site, &frame);
    }
    let labels = sites.len() <= MAX_LABELS;
    for site in sites {
        draw_marker(&mut s, site, &frame, labels);
    }
    draw_scale_bar(&mut s, frame.scale);
    s
}

/// Where (lon, lat) lands in the drawing: the bounds padded, scaled to fit, centred.
struct Frame {
    /// cos of the mean latitude: metres east per metre north in a degree.
    k: f64,
    /// West and north edges of the padded extent (x in degrees × k, y in degrees).
    ex0: f64,
    ey1: f64,
    /// px per degree of latitude.
    scale: f64,
    /// Offsets that centre the extent.
    ox: f64,
    oy: f64,
}

impl Frame {
    fn around((x0, y0, x1, y1): (f64, f64, f64, f64)) -> Frame {
        let lat_mid = 0.5 * (y0 + y1);
        let k = lat_mid.to_radians().cos().max(0.01);
        // At least ~50 m of extent, so that a single small site does not fill the frame.
        let pad = 0.0005f64.max(0.05 * ((x1 - x0) * k).max(y1 - y0));
        let (ex0, ex1) = (x0 * k - pad, x1 * k + pad);
        let (ey0, ey1) = (y0 - pad, y1 + pad);
        let scale =
            ((WIDTH - 2.0 * MARGIN) / (ex1 - ex0)).min((HEIGHT - 2.0 * MARGIN) / (ey1 - ey0));
        Frame {
            k,
            ex0,
            ey1,
            scale,
            ox: MARGIN + 0.5 * ((WIDTH - 2.0 * MARGIN) - (ex1 - ex0) * scale),
            oy: MARGIN + 0.5 * ((HEIGHT - 2.0 * MARGIN) - (ey1 - ey0) * scale),
        }
    }

    /// The drawing's (x, y) of a point.
    fn px(&self, lon: f64, lat: f64) -> (f64, f64) {
        (
            self.ox + (lon * self.k - self.ex0) * self.scale,
            self.oy + (self.ey1 - lat) * self.scale,
        )
    }
}

/// A site's zones, filled with their colours.
fn draw_zones(s: &mut String, site: &MapSite, frame: &Frame) {
    s.push_str(r#"<g class="zones">"#);
    for z in &site.zones {
        let mut d = String::new();
        for ring in z.polygons.iter().flatten() {
            for (i, &(lon, lat)) in ring.iter().enumerate() {
                let (x, y) = frame.px(lon, lat);
                let _ = write!(d, "{}{},{} ", if i == 0 { "M" } else { "L" }, n2(x), n2(y));
            }
            d.push('Z');
        }
        let (open, close) = link(&z.anchor, "");
        let _ = write!(
            s,
            r#"{open}<path d="{d}" fill="{}"><title>{}</title></path>{close}"#,
            esc(&z.colour),
            esc(&z.tooltip)
        );
    }
    s.push_str("</g>");
}

/// A site's marker at its centre, with its label when `labels`.
fn draw_marker(s: &mut String, site: &MapSite, frame: &Frame, labels: bool) {
    let Some((lon, lat)) = site_centre(site) else {
        return;
    };
    let (x, y) = frame.px(lon, lat);
    let (open, close) = link(&site.anchor, "site");
    let _ = write!(
        s,
        r#"{open}<circle cx="{}" cy="{}" r="6" fill="{}"><title>{}</title></circle>"#,
        n2(x),
        n2(y),
        esc(&site.colour),
        esc(&site.tooltip)
    );
    if !site.anchor.is_empty() {
        let _ = write!(s, r#"<circle class="hit" cx="{}" cy="{}"/>"#, n2(x), n2(y));
    }
    if labels {
        let _ = write!(
            s,
            r#"<text x="{}" y="{}">{}</text>"#,
            n2(x + 9.0),
            n2(y + 4.0),
            esc(&site.label)
        );
    }
    s.push_str(close);
}

/// The scale bar, closing the drawing: a round length of at most a quarter of the
/// width, in metres on the ground at the mean latitude (1° of latitude ≈ 111.32 km),
/// for a drawing of `scale` px per degree of latitude.
fn draw_scale_bar(s: &mut String, scale: f64) {
    let m_per_px = 111_320.0 / scale;
    let len_m = nice_length(0.25 * (WIDTH - 2.0 * MARGIN) * m_per_px);
    let len_px = len_m / m_per_px;
    let text = if len_m >= 1000.0 {
        format!("{} km", len_m / 1000.0)
    } else {
        format!("{len_m} m")
    };
    let _ = write!(
        s,
        r#"<g class="scalebar"><rect x="{x}" y="{y}" width="{w}" height="6"/><text x="{x}" y="{ty}">{text}</text></g></svg>"#,
        x = n2(MARGIN),
        y = n2(HEIGHT - MARGIN + 4.0),
        w = n2(len_px),
        ty = n2(HEIGHT - MARGIN),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square(lon: f64, lat: f64, d: f64) -> Vec<Vec<Vec<(f64, f64)>>> {
        vec![vec![vec![
            (lon, lat),
            (lon + d, lat),
            (lon + d, lat + d),
            (lon, lat + d),
            (lon, lat),
        ]]]
    }

    #[test]
    fn sites_land_where_their_zones_are_and_text_is_escaped() {
        let site = |label: &str, lon: f64| MapSite {
            label: label.into(),
            tooltip: "<b>x</b>".into(),
            colour: "#ff0000".into(),
            anchor: format!("site-{label}"),
            zones: vec![MapZone {
                polygons: square(lon, 0.0, 0.01),
                colour: "#00ff00".into(),
                tooltip: "z".into(),
                anchor: String::new(),
            }],
        };
        let svg = programme_map_svg(&[site("west", 30.0), site("east", 31.0)]);
        // A site links to its card through its marker and a hit circle at it; a zone
        // without an anchor is not linked.
        assert!(
            svg.contains(r##"<a class="site" href="#site-west"><circle cx="##)
                && svg.matches(r#"<circle class="hit" cx="#).count() == 2
                && svg.contains(r##"<g class="zones"><path d="##),
            "{svg}"
        );
        let cx = |label: &str| -> f64 {
            let at = svg.find(&format!(">{label}</text>")).unwrap();
            let c = svg[..at].rfind("cx=\"").unwrap();
            svg[c + 4..].split('"').next().unwrap().parse().unwrap()
        };
        assert!(cx("west") < cx("east"), "west of east: {svg}");
        assert!(svg.contains("&lt;b&gt;x&lt;/b&gt;") && !svg.contains("<b>"));
        assert!(
            svg.contains(" km</text>"),
            "a 1° programme has a km scale bar"
        );
    }

    #[test]
    fn nice_lengths() {
        assert_eq!(nice_length(73.0), 50.0);
        assert_eq!(nice_length(1999.0), 1000.0);
        assert_eq!(nice_length(2.0), 2.0);
    }

    #[test]
    fn no_geometry_is_said_not_drawn() {
        assert!(programme_map_svg(&[]).starts_with("<p"));
    }
}
