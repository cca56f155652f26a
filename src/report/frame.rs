//! The map's frame: coordinate ticks along two edges, a scale bar and a north arrow.
//!
//! Lengths are chosen from the 1–2–5 series (1, 2, 5 × 10^k), as on printed maps, so a
//! reader can measure by eye. Rasters clearsight reads are north-up (it refuses rotated
//! geotransforms), so up on the map is grid north of the CRS.

use std::fmt::Write;

use super::svg::n2;
use crate::text::number;

/// The largest 1, 2 or 5 × 10^k not above `max` (`None` unless `max` is finite and > 0).
pub fn nice_at_most(max: f64) -> Option<f64> {
    if !(max.is_finite() && max > 0.0) {
        return None;
    }
    let decade = 10f64.powf(max.log10().floor());
    // Rounding of log10 can put `decade` a hair above `max` (or a decade too low).
    [10.0, 5.0, 2.0, 1.0, 0.5]
        .into_iter()
        .map(|m| m * decade)
        .find(|&v| v <= max * (1.0 + 1e-12))
}

/// The smallest 1, 2 or 5 × 10^k not below `min` (`None` unless `min` is finite and > 0).
pub fn nice_at_least(min: f64) -> Option<f64> {
    if !(min.is_finite() && min > 0.0) {
        return None;
    }
    let decade = 10f64.powf(min.log10().floor());
    [0.5, 1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * decade)
        .find(|&v| v >= min * (1.0 - 1e-12))
}

/// Round tick values in `[lo, hi]`, about `target` of them (never fewer than one step
/// apart of `(hi − lo) / target`), with the step; empty when the span is not positive.
pub fn ticks(lo: f64, hi: f64, target: usize) -> (Vec<f64>, f64) {
    let Some(step) = nice_at_least((hi - lo) / target.max(1) as f64) else {
        return (Vec::new(), 0.0);
    };
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    // Multiplying the integer index keeps values exact multiples of the step.
    let values = (first..=last).map(|k| k as f64 * step).collect();
    (values, step)
}

/// A tick value as text with just the decimals its step needs (`step` 0.5 → one).
pub fn tick_label(value: f64, step: f64) -> String {
    let decimals = if step > 0.0 && step < 1.0 {
        (-step.log10().floor()) as usize
    } else {
        0
    };
    let text = format!("{value:.decimals$}");
    // "-0" reads as a mistake.
    if text
        .trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        text.trim_start_matches('-').to_string()
    } else {
        text
    }
}

/// A ground length as text: `50 m`, `0.5 m`, `2 km`.
pub fn length_label(metres: f64) -> String {
    if metres >= 1000.0 {
        format!("{} km", number(metres / 1000.0, 3))
    } else if metres >= 0.01 {
        format!("{} m", number(metres, 3))
    } else {
        format!("{} mm", number(metres * 1000.0, 3))
    }
}

/// How world coordinates map onto the map's drawing area.
#[derive(Debug, Clone, Copy)]
pub struct Frame {
    /// World extent `(xmin, ymin, xmax, ymax)`.
    pub extent: (f64, f64, f64, f64),
    /// Screen pixels per world unit.
    pub scale: f64,
    /// Ground metres per world unit.
    pub metres_per_unit: f64,
}

impl Frame {
    /// Width and height of the drawing area in pixels.
    pub fn size_px(&self) -> (f64, f64) {
        let (xmin, ymin, xmax, ymax) = self.extent;
        ((xmax - xmin) * self.scale, (ymax - ymin) * self.scale)
    }

    /// The scale bar's ground length: the longest round length at most a quarter of the
    /// map's width.
    pub fn scale_bar_m(&self) -> Option<f64> {
        let (xmin, _, xmax, _) = self.extent;
        nice_at_most(0.25 * (xmax - xmin) * self.metres_per_unit)
    }
}

/// Margins around the drawing area for the tick labels: (left, top, right, bottom) px.
pub const MARGIN_PX: (f64, f64, f64, f64) = (26.0, 8.0, 12.0, 26.0);

/// Half the length of a tick label, about, in px: labels closer than this to a corner
/// would run off the map or into the other edge's labels, so only their tick is drawn.
const LABEL_HALF_PX: f64 = 40.0;

fn labelled(at_px: f64, edge_px: f64) -> bool {
    at_px >= LABEL_HALF_PX && at_px <= edge_px - LABEL_HALF_PX
}

/// Ticks and labels along the bottom (x: eastings) and left (y: northings) edges, drawn
/// outside a drawing area placed at ([`MARGIN_PX`].0, [`MARGIN_PX`].1).
pub fn ticks_svg(f: &Frame) -> String {
    let (xmin, ymin, xmax, ymax) = f.extent;
    let (w, h) = f.size_px();
    let (ml, mt, _, _) = MARGIN_PX;
    let mut s = String::from(r#"<g class="ticks">"#);
    let _ = write!(
        s,
        r#"<rect class="frame" x="{}" y="{}" width="{}" height="{}"/>"#,
        n2(ml),
        n2(mt),
        n2(w),
        n2(h)
    );
    let (xs, xstep) = ticks(xmin, xmax, ((w / 160.0).round() as usize).clamp(2, 8));
    for x in xs {
        let px = ml + (x - xmin) * f.scale;
        let _ = write!(
            s,
            r#"<line x1="{p}" y1="{y0}" x2="{p}" y2="{y1}"/>"#,
            p = n2(px),
            y0 = n2(mt + h),
            y1 = n2(mt + h + 5.0),
        );
        if labelled(px - ml, w) {
            let _ = write!(
                s,
                r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
                n2(px),
                n2(mt + h + 19.0),
                tick_label(x, xstep)
            );
        }
    }
    let (ys, ystep) = ticks(ymin, ymax, ((h / 160.0).round() as usize).clamp(2, 8));
    for y in ys {
        let py = mt + (ymax - y) * f.scale;
        let _ = write!(
            s,
            r#"<line x1="{}" y1="{p}" x2="{}" y2="{p}"/>"#,
            n2(ml - 5.0),
            n2(ml),
            p = n2(py),
        );
        if labelled(py - mt, h) {
            let _ = write!(
                s,
                r#"<text x="{xt}" y="{p}" text-anchor="middle" transform="rotate(-90 {xt} {p})">{}</text>"#,
                tick_label(y, ystep),
                p = n2(py),
                xt = n2(ml - 9.0),
            );
        }
    }
    s.push_str("</g>");
    s
}

/// A scale bar (four alternating segments) at the bottom left of the drawing area and a
/// north arrow at its top right, each on a light box so they read over any imagery.
pub fn furniture_svg(f: &Frame) -> String {
    let (w, h) = f.size_px();
    let mut s = String::new();
    if let Some(len_m) = f.scale_bar_m() {
        let len_px = len_m / f.metres_per_unit * f.scale;
        let (x0, y0) = (12.0, h - 30.0);
        let _ = write!(
            s,
            r#"<g class="scalebar"><rect class="plate" x="{}" y="{}" width="{}" height="26" rx="3"/>"#,
            n2(x0 - 6.0),
            n2(y0 - 16.0),
            n2(len_px + 12.0)
        );
        for i in 0..4 {
            let _ = write!(
                s,
                r#"<rect class="{}" x="{}" y="{}" width="{}" height="5"/>"#,
                if i % 2 == 0 { "dark" } else { "light" },
                n2(x0 + len_px * i as f64 / 4.0),
                n2(y0),
                n2(len_px / 4.0)
            );
        }
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle">{}</text></g>"#,
            n2(x0 + len_px / 2.0),
            n2(y0 - 4.0),
            length_label(len_m)
        );
    }
    let (cx, top) = (w - 24.0, 8.0);
    let _ = write!(
        s,
        r#"<g class="north"><title>North is up: the raster is north-up (grid north of its CRS)</title><rect class="plate" x="{}" y="{}" width="28" height="44" rx="3"/><path d="M{},{} L{},{} L{},{} L{},{} Z"/><text x="{}" y="{}" text-anchor="middle">N</text></g>"#,
        n2(cx - 14.0),
        n2(top),
        n2(cx),
        n2(top + 18.0),
        n2(cx + 7.0),
        n2(top + 40.0),
        n2(cx),
        n2(top + 34.0),
        n2(cx - 7.0),
        n2(top + 40.0),
        n2(cx),
        n2(top + 15.0),
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_lengths_follow_the_1_2_5_series() {
        let at_most = |v| nice_at_most(v).unwrap();
        assert_eq!(at_most(237.0), 200.0);
        assert_eq!(at_most(10.0), 10.0);
        assert_eq!(at_most(9.99), 5.0);
        assert_eq!(at_most(4.99), 2.0);
        assert_eq!(at_most(1.0), 1.0);
        assert_eq!(at_most(0.7), 0.5);
        assert!((at_most(0.03) - 0.02).abs() < 1e-15);
        assert_eq!(at_most(1e3), 1000.0);
        assert_eq!(nice_at_most(0.0), None);
        assert_eq!(nice_at_most(f64::NAN), None);
        let at_least = |v| nice_at_least(v).unwrap();
        assert_eq!(at_least(22.8), 50.0);
        assert_eq!(at_least(20.0), 20.0);
        assert_eq!(at_least(1.01), 2.0);
        assert_eq!(at_least(0.3), 0.5);
        assert_eq!(at_least(100.0), 100.0);
        assert_eq!(at_least(6.0), 10.0);
    }

    #[test]
    fn ticks_are_round_and_inside_the_span() {
        // Span 114 over 5 ticks: 22.8 → step 50.
        assert_eq!(
            ticks(512_003.0, 512_117.0, 5),
            (vec![512_050.0, 512_100.0], 50.0)
        );
        // Ends that are round are kept.
        assert_eq!(
            ticks(0.0, 40.0, 4),
            (vec![0.0, 10.0, 20.0, 30.0, 40.0], 10.0)
        );
        // Span 3 over 6: 0.5.
        let (v, step) = ticks(3_512_299.25, 3_512_302.25, 6);
        assert_eq!(step, 0.5);
        assert_eq!(
            v,
            vec![
                3_512_299.5,
                3_512_300.0,
                3_512_300.5,
                3_512_301.0,
                3_512_301.5,
                3_512_302.0
            ]
        );
        assert_eq!(ticks(5.0, 5.0, 4).0, Vec::<f64>::new());
    }

    #[test]
    fn labels_carry_only_needed_decimals() {
        assert_eq!(tick_label(512_050.0, 50.0), "512050");
        assert_eq!(tick_label(3_512_299.5, 0.5), "3512299.5");
        assert_eq!(tick_label(0.25, 0.05), "0.25");
        assert_eq!(tick_label(-0.0, 1.0), "0");
        assert_eq!(tick_label(-20.0, 10.0), "-20");
        assert_eq!(length_label(50.0), "50 m");
        assert_eq!(length_label(0.5), "0.5 m");
        assert_eq!(length_label(2000.0), "2 km");
        assert_eq!(length_label(0.005), "5 mm");
    }

    #[test]
    fn scale_bar_is_a_quarter_of_the_width_at_most_in_ground_metres() {
        // 40 m wide at 25 px/m: a quarter is 10 m, drawn 250 px long.
        let f = Frame {
            extent: (500_000.0, 3_500_000.0, 500_040.0, 3_500_030.0),
            scale: 25.0,
            metres_per_unit: 1.0,
        };
        assert_eq!(f.size_px(), (1000.0, 750.0));
        assert_eq!(f.scale_bar_m(), Some(10.0));
        let svg = furniture_svg(&f);
        assert!(svg.contains(">10 m</text>"), "{svg}");
        // Four segments of 62.5 px from x = 12.
        assert!(
            svg.contains(r#"x="199.50" y="720.00" width="62.50""#),
            "{svg}"
        );
        // A CRS in feet: 40 ft = 12.19 m wide, a quarter is 3.05 m → 2 m, 6.56 ft.
        let feet = Frame {
            metres_per_unit: 0.3048,
            ..f
        };
        assert_eq!(feet.scale_bar_m(), Some(2.0));
    }

    #[test]
    fn ticks_sit_where_their_values_are() {
        let f = Frame {
            extent: (500_000.0, 3_500_000.0, 500_040.0, 3_500_030.0),
            scale: 25.0,
            metres_per_unit: 1.0,
        };
        let svg = ticks_svg(&f);
        // 1000 px → 6 ticks wanted, step 10: 500010 at 26 + 250 px.
        assert!(svg.contains(r#"<line x1="276.00" y1="758.00""#), "{svg}");
        assert!(svg.contains(">500010</text>"));
        // The corner ticks are drawn, without labels that would run off the map.
        assert!(svg.contains(r#"<line x1="26.00" y1="758.00""#));
        assert!(!svg.contains(">500000</text>") && !svg.contains(">500040</text>"));
        // Northing 3500020 is 10 m below the top edge: 8 + 250 px.
        assert!(
            svg.contains(r#"y1="258.00" x2="26.00" y2="258.00""#),
            "{svg}"
        );
        assert!(svg.contains(">3500020</text>"));
    }
}
