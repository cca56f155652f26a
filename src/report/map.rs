//! The report's map: the detectability raster as an embedded PNG with zones, detections
//! and truth items drawn over it in SVG, optionally over an orthomosaic, in a frame of
//! coordinate ticks with a scale bar and north arrow ([`super::frame`]). A zone's hover
//! text is an SVG `<title>`; for a touch screen, which shows no hover, each zone links to
//! its row of the page (or to its card, [`MapZone::anchor`]) and each marker to its row
//! in [`marker_details`], shown by the page's `:target` style, so the map needs no
//! script. A marker's link holds an invisible circle (class `hit`) that the page's CSS
//! sizes so that a finger finds it on a phone.
//!
//! Layers, bottom to top: orthomosaic (`image.ortho`), detectability (`image.detlayer`,
//! semi-transparent over an orthomosaic, class `over`), zone outlines, markers (`g.marks`),
//! zone badges with their names, scale bar and north arrow: a badge stays tappable over
//! the markers' hit circles. The page's CSS hides or fades `.detlayer` from a control
//! next to the map.

use std::fmt::Write;

use super::frame::{furniture_svg, ticks_svg, Frame, MARGIN_PX};
use super::svg::{esc, link, n2};
use crate::geometry::items::Footprint;

/// A zone outline to draw.
pub struct MapZone<'a> {
    /// Polygons (exterior and holes), world coordinates.
    pub polygons: &'a [Vec<Vec<(f64, f64)>>],
    /// Short label drawn at the zone (its rank).
    pub label: String,
    /// Hover text.
    pub tooltip: String,
    /// Without a badge: the id of the zone's card on the page, which the zone links to
    /// (see [`zone_details`]); empty for none.
    pub anchor: String,
}

/// A detection or truth marker to draw.
pub struct MapItem {
    /// Where.
    pub footprint: Footprint,
    /// Style: `det`, `det-low` (below the score threshold), `truth-found`, `truth-missed`.
    pub class: &'static str,
    /// Its row in the table of its kind under the map ([`marker_details`]): one cell per
    /// column of that table.
    pub details: Vec<String>,
    /// The id of that row on the page (`d3`), which the marker links to; empty for none
    /// (the marker is then drawn unlinked, with no row).
    pub anchor: String,
}

/// A table of markers' details under the map ([`marker_details`]): a header and one row
/// per marker of its kind, each row hidden but the one a tapped marker targets.
pub struct MarkTable<'a> {
    /// The markers it lists: those whose class starts with this (`det`, `truth`).
    pub class_prefix: &'a str,
    /// Its column heads.
    pub columns: &'a [&'a str],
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

/// What the report's map adds to its zones: a numbered badge (the zone's rank) that links
/// to the zone's row of the page, with the name beside it where it has room.
#[derive(Debug, Clone, Default)]
pub struct ZoneBadge {
    /// The badge's text (the rank).
    pub badge: String,
    /// The fragment it links to, e.g. `#zone-1`.
    pub href: String,
}

/// Renders the map as an inline SVG element. Ring vertices less than half a screen pixel
/// from the last one drawn are skipped, so a zone of a million vertices draws as a few
/// thousand; at most [`MAX_MARKERS`] markers are drawn. Each zone's label is drawn at it.
pub fn map_svg(spec: &MapSpec) -> String {
    map_svg_with_badges(spec, &[])
}

/// [`map_svg`] with a badge per zone (in the order of `spec.zones`; none beyond
/// `badges`): each zone then shows its badge, linked to its row, and its label (the
/// name) beside it only where the name overlaps no other label ([`place_names`]); a
/// numbered key on the page names the rest.
pub fn map_svg_with_badges(spec: &MapSpec, badges: &[ZoneBadge]) -> String {
    let (xmin, ymin, xmax, ymax) = spec.extent;
    let w = spec.width_px;
    let scale = w / (xmax - xmin).max(f64::MIN_POSITIVE);
    let h = (ymax - ymin) * scale;
    let to_px = Px { xmin, ymax, scale };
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
        r#"<defs><clipPath id="mapclip"><rect x="0" y="0" width="{}" height="{}"/></clipPath>{}</defs>"#,
        n2(w),
        n2(h),
        if spec.items.iter().any(|it| !it.anchor.is_empty()) {
            MARK_DEFS
        } else {
            ""
        }
    );
    let _ = write!(
        s,
        r#"<g transform="translate({} {})" clip-path="url(#mapclip)">"#,
        n2(ml),
        n2(mt)
    );
    s.push_str(&images_svg(spec, &to_px, (w, h)));
    let (outlines, badges) = zones_svg(&spec.zones, badges, &to_px, (w, h));
    s.push_str(&outlines);
    s.push_str(&markers_svg(&spec.items, &to_px));
    s.push_str(&badges);
    s.push_str(&furniture_svg(&frame));
    s.push_str("</g>");
    // The frame and ticks last, so the frame line is drawn over the imagery's edge.
    s.push_str(&ticks_svg(&frame));
    s.push_str("</svg>");
    s
}

/// World to screen: x from the west edge, y down from the north edge.
struct Px {
    xmin: f64,
    ymax: f64,
    scale: f64,
}

impl Px {
    fn at(&self, (x, y): (f64, f64)) -> (f64, f64) {
        ((x - self.xmin) * self.scale, (self.ymax - y) * self.scale)
    }
}

/// The orthomosaic (if any) and the detectability raster over the drawing area.
fn images_svg(spec: &MapSpec, px: &Px, (w, h): (f64, f64)) -> String {
    let mut s = String::new();
    if let Some(u) = &spec.underlay {
        let (a, b, c, d) = u.extent;
        let (x, y) = px.at((a, d));
        let _ = write!(
            s,
            r#"<image class="ortho" href="{}" x="{}" y="{}" width="{}" height="{}" preserveAspectRatio="none"/>"#,
            u.uri,
            n2(x),
            n2(y),
            n2((c - a) * px.scale),
            n2((d - b) * px.scale)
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
    s
}

/// A zone's outline as path data in screen coordinates, thinned to half a pixel.
fn path_data(polygons: &[Vec<Vec<(f64, f64)>>], px: &Px) -> String {
    let mut d = String::new();
    for ring in polygons.iter().flatten() {
        let mut last: Option<(f64, f64)> = None;
        for &p in ring {
            let q = px.at(p);
            if last.is_some_and(|l| (l.0 - q.0).abs() < 0.5 && (l.1 - q.1).abs() < 0.5) {
                continue;
            }
            let m = if last.is_none() { "M" } else { "L" };
            let _ = write!(d, "{m}{},{} ", n2(q.0), n2(q.1));
            last = Some(q);
        }
        d.push_str("Z ");
    }
    d.trim_end().to_string()
}

/// Radius of a zone's badge, in map px.
pub const BADGE_R_PX: f64 = 13.0;

/// The largest size a zone's name is drawn at, in map px (the page's CSS draws it
/// smaller on a wide screen): names are placed so that none overlaps at this size.
pub const NAME_FONT_PX: f64 = 20.0;

/// Zone outlines with their labels, and the badges to draw over the markers: without
/// badges, each label centred at its zone (the zone linked to its card where it has an
/// [`MapZone::anchor`]); with them, an outline linked to the zone's row, and, in the
/// second string, the badge (same link) with the name beside it where it has room.
fn zones_svg(
    zones: &[MapZone],
    badges: &[ZoneBadge],
    px: &Px,
    size: (f64, f64),
) -> (String, String) {
    let at: Vec<(f64, f64)> = zones
        .iter()
        .map(|z| px.at(label_point(z.polygons)))
        .collect();
    let names: Vec<&str> = zones.iter().map(|z| z.label.as_str()).collect();
    let beside = place_names(&at[..badges.len().min(at.len())], &names, size);
    let (mut s, mut over) = (String::new(), String::new());
    for (i, z) in zones.iter().enumerate() {
        let d = path_data(z.polygons, px);
        let (cx, cy) = at[i];
        let Some(b) = badges.get(i) else {
            let (open, close) = link(&z.anchor, "zone");
            let _ = write!(
                s,
                r#"{open}<path d="{d}" fill-rule="evenodd"><title>{}</title></path><text x="{}" y="{}">{}</text>{close}"#,
                esc(&z.tooltip),
                n2(cx),
                n2(cy),
                esc(&z.label)
            );
            continue;
        };
        let _ = write!(
            s,
            r#"<a class="zone" href="{}"><path d="{d}" fill-rule="evenodd"><title>{}</title></path></a>"#,
            esc(&b.href),
            esc(&z.tooltip),
        );
        let _ = write!(
            over,
            r#"<a class="zone" href="{}"><g class="badge"><circle cx="{x}" cy="{y}" r="{r}"/><text x="{x}" y="{y}">{}</text></g>"#,
            esc(&b.href),
            esc(&b.badge),
            x = n2(cx),
            y = n2(cy),
            r = n2(BADGE_R_PX),
        );
        if let Some(side) = beside.get(i).copied().flatten() {
            let (x, class) = match side {
                Side::Right => (cx + BADGE_R_PX + 4.0, "zname"),
                Side::Left => (cx - BADGE_R_PX - 4.0, "zname left"),
            };
            let _ = write!(
                over,
                r#"<text class="{class}" x="{}" y="{}">{}</text>"#,
                n2(x),
                n2(cy),
                esc(&z.label)
            );
        }
        over.push_str("</a>");
    }
    (s, over)
}

/// The cards of the zones [`map_svg`] draws without badges but with an anchor, as an
/// HTML list: one `<li id="ANCHOR">` each, with the zone's hover text. The page hides
/// them but the one a tapped zone targets (`:target`).
pub fn zone_details(zones: &[MapZone]) -> String {
    let mut s = String::from(r#"<ol class="marks">"#);
    for z in zones.iter().filter(|z| !z.anchor.is_empty()) {
        let _ = write!(s, r#"<li id="{}">{}</li>"#, esc(&z.anchor), esc(&z.tooltip));
    }
    s.push_str("</ol>");
    s
}

/// Which side of its badge a zone's name is drawn on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Starting just right of the badge.
    Right,
    /// Ending just left of it.
    Left,
}

/// A rectangle `(x0, y0, x1, y1)`.
type Rect = (f64, f64, f64, f64);

fn overlaps(a: Rect, b: Rect) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

/// The width of `text` at `font` px, about (0.6 em a character: generous for sans-serif).
pub fn text_width_px(text: &str, font: f64) -> f64 {
    text.chars().count() as f64 * 0.6 * font
}

/// Where each zone's name goes beside its badge centred at `at[i]` (the drawing area is
/// `size` px): right of it, else left, so that it stays on the map and overlaps no badge
/// and no name placed before it (names are placed in order: the first zone's first);
/// `None` where neither side has room (the page's numbered key names that zone).
pub fn place_names(at: &[(f64, f64)], names: &[&str], size: (f64, f64)) -> Vec<Option<Side>> {
    let r = BADGE_R_PX;
    let mut taken: Vec<Rect> = at
        .iter()
        .map(|&(x, y)| (x - r, y - r, x + r, y + r))
        .collect();
    let half = 0.6 * NAME_FONT_PX;
    let mut out = Vec::with_capacity(at.len());
    for (i, &(x, y)) in at.iter().enumerate() {
        let w = text_width_px(names.get(i).copied().unwrap_or(""), NAME_FONT_PX);
        let right = (x + r + 4.0, y - half, x + r + 4.0 + w, y + half);
        let left = (x - r - 4.0 - w, y - half, x - r - 4.0, y + half);
        let fits = |b: Rect, taken: &[Rect]| {
            b.0 >= 0.0
                && b.1 >= 0.0
                && b.2 <= size.0
                && b.3 <= size.1
                && taken
                    .iter()
                    .enumerate()
                    .all(|(j, t)| j == i || !overlaps(b, *t))
        };
        let side = if w <= 0.0 {
            None
        } else if fits(right, &taken) {
            taken.push(right);
            Some(Side::Right)
        } else if fits(left, &taken) {
            taken.push(left);
            Some(Side::Left)
        } else {
            None
        };
        out.push(side);
    }
    out
}

/// The markers drawn: every one up to [`MAX_MARKERS`], an evenly spaced subset beyond,
/// and the step between them.
fn drawn(items: &[MapItem]) -> (impl Iterator<Item = &MapItem>, usize) {
    let step = items.len().div_ceil(MAX_MARKERS).max(1);
    (items.iter().step_by(step), step)
}

/// A marker's coordinate: a tenth of a map pixel is finer than any screen shows it, and
/// 20 000 markers are written with it.
fn n1(v: f64) -> String {
    format!("{v:.1}")
}

/// What the linked markers of [`markers_svg`] reuse (`<use>`): a truth or point marker
/// (`#mk`: the circle drawn and its hit circle) and a box's hit circle (`#mh`). The hit
/// circles are sized by the page's CSS, with a selector that names only their class:
/// the copies in a `<use>` match no selector that names an element around them.
const MARK_DEFS: &str =
    r#"<g id="mk"><circle r="6"/><circle class="hit"/></g><circle id="mh" class="hit"/>"#;

/// Detection boxes and truth circles, at most [`MAX_MARKERS`] (an even subset beyond),
/// in a `g.marks` layer, styled by their class. Where it has a row to link to, a marker
/// is a link around the box or circle drawn and an invisible hit circle at its centre
/// (both by `<use>` of [`MARK_DEFS`] for a circle: 20 000 markers are written).
fn markers_svg(items: &[MapItem], px: &Px) -> String {
    let mut s = String::from(r#"<g class="marks">"#);
    let (shown, step) = drawn(items);
    for it in shown {
        let (x, y) = px.at(it.footprint.centre());
        let shape = match it.footprint {
            Footprint::Box {
                xmin: a,
                ymin: b,
                xmax: c,
                ymax: d,
            } if it.class.starts_with("det") => {
                let (bw, bh) = (((c - a) * px.scale).max(5.0), ((d - b) * px.scale).max(5.0));
                Some(format!(
                    r#"x="{}" y="{}" width="{}" height="{}""#,
                    n1(x - bw / 2.0),
                    n1(y - bh / 2.0),
                    n1(bw),
                    n1(bh)
                ))
            }
            _ => None,
        };
        let (c, x, y) = (it.class, n1(x), n1(y));
        match (it.anchor.is_empty(), shape) {
            (true, Some(r)) => {
                let _ = write!(s, r#"<rect class="{c}" {r}/>"#);
            }
            (true, None) => {
                let _ = write!(s, r#"<circle class="{c}" cx="{x}" cy="{y}" r="6"/>"#);
            }
            (false, Some(r)) => {
                let _ = write!(
                    s,
                    r##"<a class="{c}" href="#{}"><rect {r}/><use href="#mh" x="{x}" y="{y}"/></a>"##,
                    esc(&it.anchor)
                );
            }
            (false, None) => {
                let _ = write!(
                    s,
                    r##"<a class="{c}" href="#{}"><use href="#mk" x="{x}" y="{y}"/></a>"##,
                    esc(&it.anchor)
                );
            }
        }
    }
    s.push_str("</g>");
    if step > 1 {
        let _ = write!(
            s,
            r#"<text class="note" x="8" y="18">every {step}th of {} markers drawn</text>"#,
            items.len()
        );
    }
    s
}

/// The details of the markers [`map_svg`] draws with an anchor, as one HTML table per
/// entry of `tables` that has any: a header, then one `<tr id="ANCHOR">` per marker with
/// its [`MapItem::details`] (end tags left out, as HTML allows: 20 000 rows are written
/// with it). The page shows a table only while one of its rows is targeted, and of its
/// rows only that one, just below the map.
pub fn marker_details(items: &[MapItem], tables: &[MarkTable]) -> String {
    let mut s = String::new();
    for t in tables {
        let mut rows = drawn(items)
            .0
            .filter(|it| !it.anchor.is_empty() && it.class.starts_with(t.class_prefix))
            .peekable();
        if rows.peek().is_none() {
            continue;
        }
        s.push_str(r#"<table class="marks"><thead><tr>"#);
        for c in t.columns {
            let _ = write!(s, "<th>{}</th>", esc(c));
        }
        s.push_str("</tr></thead><tbody>");
        for it in rows {
            let _ = write!(s, r#"<tr id="{}">"#, esc(&it.anchor));
            // Trailing empty cells are left out.
            let n = it
                .details
                .iter()
                .rposition(|c| !c.is_empty())
                .map_or(0, |i| i + 1);
            for c in &it.details[..n] {
                let _ = write!(s, "<td>{}", esc(c));
            }
        }
        s.push_str("</tbody></table>");
    }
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
        r#"<svg class="legend" viewBox="0 0 330 42" width="330" height="42" xmlns="http://www.w3.org/2000/svg"><defs><linearGradient id="dg">"#,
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

    /// One 10 × 5 m rectangle from the origin, as a zone's polygons.
    fn ten_by_five() -> Vec<Vec<Vec<(f64, f64)>>> {
        vec![vec![vec![
            (0.0, 0.0),
            (10.0, 0.0),
            (10.0, 5.0),
            (0.0, 5.0),
            (0.0, 0.0),
        ]]]
    }

    #[test]
    fn map_places_items_and_escapes_text() {
        let ring = ten_by_five();
        let spec = MapSpec {
            extent: (0.0, 0.0, 10.0, 5.0),
            metres_per_unit: 1.0,
            image_uri: "data:image/png;base64,AA",
            underlay: None,
            zones: vec![MapZone {
                polygons: &ring,
                label: "1".into(),
                tooltip: "<script>alert(1)</script>".into(),
                anchor: String::new(),
            }],
            items: vec![MapItem {
                footprint: Footprint::Point { x: 5.0, y: 5.0 },
                class: "truth-found",
                details: vec!["M1".into()],
                anchor: String::new(),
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
            svg.contains(r#"<circle class="truth-found" cx="100.0" cy="0.0" r="6"/>"#)
                && !svg.contains(r#"id="mk""#),
            "north edge maps to y = 0, and a marker without a row is not linked: {svg}"
        );
        assert!(svg.contains("M0.00,100.00 L200.00,100.00"));
    }

    #[test]
    fn names_go_beside_badges_where_they_have_room_and_nowhere_else() {
        // Three badges on a 400 × 200 map: the second 30 px right of the first, whose
        // name would run over it; the third at the right edge.
        let at = [(100.0, 100.0), (130.0, 100.0), (390.0, 50.0)];
        let sides = place_names(&at, &["Flower patch", "East", "Far"], (400.0, 200.0));
        // The first name does not fit right (the second badge) but fits left only if
        // 12 characters (144 px) fit in the 83 px before the badge: they do not.
        assert_eq!(sides[0], None);
        assert_eq!(sides[1], Some(Side::Right));
        assert_eq!(sides[2], Some(Side::Left), "no room right of the edge");
        // Nothing overlaps: the same two names far apart both go right.
        let apart = place_names(&[(20.0, 20.0), (20.0, 150.0)], &["A", "B"], (400.0, 200.0));
        assert_eq!(apart, [Some(Side::Right), Some(Side::Right)]);
        assert!((text_width_px("abcd", 10.0) - 24.0).abs() < 1e-12);
    }

    #[test]
    fn badges_link_zones_to_their_rows() {
        let ring = ten_by_five();
        let spec = MapSpec {
            extent: (0.0, 0.0, 10.0, 5.0),
            metres_per_unit: 1.0,
            image_uri: "data:image/png;base64,AA",
            underlay: None,
            zones: vec![MapZone {
                polygons: &ring,
                label: "Meadow <1>".into(),
                tooltip: "t".into(),
                anchor: String::new(),
            }],
            items: vec![MapItem {
                footprint: Footprint::Point { x: 5.0, y: 2.5 },
                class: "det",
                details: vec!["7".into()],
                anchor: "d1".into(),
            }],
            width_px: 400.0,
        };
        let badge = ZoneBadge {
            badge: "1".into(),
            href: "#zone-1".into(),
        };
        let svg = map_svg_with_badges(&spec, &[badge]);
        assert!(
            svg.contains(r##"<a class="zone" href="#zone-1"><path "##),
            "{svg}"
        );
        // The badge is drawn over the markers, so that their hit circles do not cover it.
        let (marker, badge) = (
            svg.find(r##"href="#d1""##).unwrap(),
            svg.find(r#"<g class="badge">"#).unwrap(),
        );
        assert!(
            svg.find("<path ").unwrap() < marker && marker < badge,
            "{svg}"
        );
        assert!(
            svg.contains(
                r#"<circle cx="200.00" cy="100.00" r="13.00"/><text x="200.00" y="100.00">1</text>"#
            ),
            "{svg}"
        );
        assert!(
            svg.contains(r#"<text class="zname" x="217.00" y="100.00">Meadow &lt;1&gt;</text>"#),
            "{svg}"
        );
        // Without badges or markers, as the forecast draws it: the name centred, no link
        // without an anchor, and a link to the zone's card with one.
        let mut spec = MapSpec {
            items: vec![],
            ..spec
        };
        let plain = map_svg(&spec);
        assert!(
            !plain.contains("<a ")
                && plain.contains(r#"<text x="200.00" y="100.00">Meadow &lt;1&gt;</text>"#)
        );
        spec.zones[0].anchor = "d7-zone-1".into();
        let linked = map_svg(&spec);
        assert!(
            linked.contains(r##"<a class="zone" href="#d7-zone-1"><path "##),
            "{linked}"
        );
        assert_eq!(
            zone_details(&spec.zones),
            r#"<ol class="marks"><li id="d7-zone-1">t</li></ol>"#
        );
    }

    /// The tables [`marker_details`] is asked for in these tests.
    const TABLES: [MarkTable; 2] = [
        MarkTable {
            class_prefix: "det",
            columns: &["detection", "score"],
        },
        MarkTable {
            class_prefix: "truth",
            columns: &["reference item", "found"],
        },
    ];

    #[test]
    fn markers_link_to_rows_of_the_markers_drawn() {
        let item = |i: usize| MapItem {
            footprint: Footprint::Point {
                x: (i % 10) as f64,
                y: 1.0,
            },
            class: "truth-missed",
            details: vec![format!("<{i}>"), "missed".into(), String::new()],
            anchor: format!("r{}", i + 1),
        };
        let spec = MapSpec {
            extent: (0.0, 0.0, 10.0, 5.0),
            metres_per_unit: 1.0,
            image_uri: "data:image/png;base64,AA",
            underlay: None,
            zones: vec![],
            items: vec![item(0), item(1)],
            width_px: 200.0,
        };
        let svg = map_svg(&spec);
        assert!(
            svg.contains(
                r##"<a class="truth-missed" href="#r2"><use href="#mk" x="20.0" y="80.0"/></a>"##
            ) && svg.contains(MARK_DEFS),
            "{svg}"
        );
        let rows = marker_details(&spec.items, &TABLES);
        assert_eq!(
            rows,
            r#"<table class="marks"><thead><tr><th>reference item</th><th>found</th></tr></thead><tbody><tr id="r1"><td>&lt;0&gt;<td>missed<tr id="r2"><td>&lt;1&gt;<td>missed</tbody></table>"#,
            "only the tables with markers, trailing empty cells left out"
        );
        // Beyond the markers drawn, only the drawn ones get a row.
        let many: Vec<MapItem> = (0..MAX_MARKERS + 1).map(item).collect();
        let rows = marker_details(&many, &TABLES);
        assert_eq!(rows.matches("<tr id=").count(), MAX_MARKERS.div_ceil(2) + 1);
        assert!(rows.contains(r#"id="r3""#) && !rows.contains(r#"id="r2""#));
        // An item without an anchor is drawn unlinked and gets no row.
        let plain = MapItem {
            anchor: String::new(),
            ..item(0)
        };
        assert_eq!(marker_details(std::slice::from_ref(&plain), &TABLES), "");
        // A box is drawn about its centre.
        let boxed = MapItem {
            footprint: Footprint::Box {
                xmin: 1.0,
                ymin: 1.0,
                xmax: 2.0,
                ymax: 3.0,
            },
            class: "det",
            details: vec!["3".into()],
            anchor: "d1".into(),
        };
        let svg = map_svg(&MapSpec {
            items: vec![boxed],
            ..spec
        });
        assert!(
            svg.contains(r##"<a class="det" href="#d1"><rect x="20.0" y="40.0" width="20.0" height="40.0"/><use href="#mh" x="30.0" y="60.0"/></a>"##),
            "{svg}"
        );
    }
}
