//! QA plots as inline SVG (plotters' SVG backend): observed versus predicted rolling
//! recall (paper Fig. 12) and recall versus foliar cover with the sigmoid (Fig. 8/9).

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::model::RecallCurve;

/// The paper's pooled field fit, observed = 0.83 · predicted + 7.14 (percent; §3.2).
pub const PAPER_FIELD_FIT: (f64, f64) = (0.83, 7.14);

fn fail(e: impl std::fmt::Display) -> String {
    format!(
        "<p class=\"warn\">plot could not be drawn: {}</p>",
        super::svg::esc(&e.to_string())
    )
}

/// Size of the QA plots: drawn at about the size the page shows them (half of a 1100 px
/// page, or the full width of a phone), so that their text reads at 11 px or more.
const QA_SIZE: (u32, u32) = (560, 470);

/// Height of the QA plots' legend strip under the chart, in px, for `rows` entries.
fn legend_height(rows: usize) -> u32 {
    12 + 24 * rows as u32
}

/// Font of the QA plots' tick labels and axis titles.
/// (plotters writes a font of size s as 0.8 s px).
const TICK_FONT: (&str, u32) = ("sans-serif", 16);
const DESC_FONT: (&str, u32) = ("sans-serif", 17);

/// How a legend entry is drawn.
#[derive(Debug, Clone, Copy)]
enum Mark {
    /// A line of that colour and width.
    Line(RGBAColor, u32),
    /// A dot of that colour and radius.
    Dot(RGBAColor, i32),
    /// A dashed line of that colour and width.
    Dashed(RGBAColor, u32),
}

/// Draws one QA plot on a white SVG canvas of [`QA_SIZE`]: the chart on top, its legend
/// in a strip below it, off the data; a drawing error becomes a visible note.
fn qa_plot(
    legend: &[(String, Mark)],
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), Box<dyn std::error::Error>>,
) -> String {
    let chart = (QA_SIZE.0, QA_SIZE.1 - legend_height(legend.len()));
    strip_plot(chart, 1, legend, draw)
}

/// Draws a chart of `chart` px on a white SVG canvas with its legend in a strip below
/// it, `columns` entries a row, off the data; a drawing error becomes a visible note.
fn strip_plot(
    chart: (u32, u32),
    columns: usize,
    legend: &[(String, Mark)],
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), Box<dyn std::error::Error>>,
) -> String {
    let columns = columns.max(1);
    let rows = legend.len().div_ceil(columns);
    let size = (chart.0, chart.1 + legend_height(rows));
    let column_px = (chart.0 as i32 - 60) / columns as i32;
    let mut s = String::new();
    let r = (|| -> Result<(), Box<dyn std::error::Error>> {
        let root = SVGBackend::with_string(&mut s, size).into_drawing_area();
        root.fill(&WHITE)?;
        let (area, strip) = root.split_vertically(chart.1);
        draw(&area)?;
        for (i, (label, mark)) in legend.iter().enumerate() {
            let x = 60 + column_px * (i % columns) as i32;
            let y = 14 + 24 * (i / columns) as i32;
            match *mark {
                Mark::Line(c, w) => strip.draw(&PathElement::new(
                    vec![(x, y), (x + 24, y)],
                    c.stroke_width(w),
                ))?,
                Mark::Dashed(c, w) => {
                    for dash in [x, x + 10, x + 20] {
                        strip.draw(&PathElement::new(
                            vec![(dash, y), (dash + 5, y)],
                            c.stroke_width(w),
                        ))?
                    }
                }
                Mark::Dot(c, r) => strip.draw(&Circle::new((x + 12, y), r, c.filled()))?,
            }
            strip.draw(&Text::new(
                label.clone(),
                (x + 34, y - 8),
                ("sans-serif", 16).into_font(),
            ))?;
        }
        root.present()?;
        Ok(())
    })();
    match r {
        Ok(()) => s,
        Err(e) => fail(e),
    }
}

/// The part of the line `y = a·x + b` inside the square `[lo, hi]²`, as its two ends
/// (none when it misses the square): drawn so, a line leaves the plot at its edge instead
/// of running along it.
pub fn line_in_box(a: f64, b: f64, lo: f64, hi: f64) -> Vec<(f64, f64)> {
    let (mut x0, mut x1) = (lo, hi);
    if a.abs() > 1e-12 {
        let (xa, xb) = ((lo - b) / a, (hi - b) / a);
        x0 = x0.max(xa.min(xb));
        x1 = x1.min(xa.max(xb));
    } else if !(lo..=hi).contains(&b) {
        return vec![];
    }
    if x0 > x1 {
        return vec![];
    }
    vec![(x0, a * x0 + b), (x1, a * x1 + b)]
}

/// An axis range in percent fitted to `values`: from a multiple of 10 below the least to
/// one above the greatest, at least 20 wide and within 0–100 (0–100 when there are none).
pub fn fitted_pct_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if lo > hi {
        return (0.0, 100.0);
    }
    let mut lo = ((lo.clamp(0.0, 100.0) - 2.0) / 10.0).floor().max(0.0) * 10.0;
    let mut hi = ((hi.clamp(0.0, 100.0) + 2.0) / 10.0).ceil().min(10.0) * 10.0;
    if hi - lo < 20.0 {
        if hi >= 100.0 {
            lo = hi - 20.0;
        } else {
            hi = (lo + 20.0).min(100.0);
            lo = hi - 20.0;
        }
    }
    (lo, hi)
}

/// Observed versus predicted rolling recall, both in percent, with the 1:1 line, the
/// paper's field fit and the data's fit `(slope, intercept)`; `who` names the data
/// ("this site", "pooled") and `x_desc` the probability on the x axis.
pub fn rolling_recall_svg(
    points: &[(f64, f64)],
    fit: Option<(f64, f64)>,
    who: &str,
    x_desc: &str,
) -> String {
    // One range for both axes, fitted to the data, so the 1:1 line stays the diagonal.
    let (lo, hi) = fitted_pct_range(points.iter().flat_map(|p| [p.0, p.1]));
    let (pa, pb) = PAPER_FIELD_FIT;
    let mut legend = vec![
        (
            "1:1 (found as predicted)".to_string(),
            Mark::Line(BLACK.mix(0.5), 1),
        ),
        (
            "paper, nine minefields: y = 0.83x + 7.14".to_string(),
            Mark::Line(BLUE.to_rgba(), 2),
        ),
        (format!("{who} (rolling means)"), Mark::Dot(RED.mix(0.6), 4)),
    ];
    if let Some((a, b)) = fit {
        legend.push((
            format!("{who}: {}", line_equation(a, b, 2)),
            Mark::Line(RED.to_rgba(), 2),
        ));
    }
    qa_plot(&legend, |root| {
        let mut c = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(lo..hi, lo..hi)?;
        c.configure_mesh()
            .x_desc(x_desc)
            .y_desc("observed recall (rolling mean, %)")
            .label_style(TICK_FONT)
            .axis_desc_style(DESC_FONT)
            .light_line_style(WHITE)
            .draw()?;
        c.draw_series(LineSeries::new(
            line_in_box(1.0, 0.0, lo, hi),
            BLACK.mix(0.5),
        ))?;
        c.draw_series(LineSeries::new(
            line_in_box(pa, pb, lo, hi),
            BLUE.stroke_width(2),
        ))?;
        c.draw_series(
            points
                .iter()
                .map(|&(x, y)| Circle::new((x, y), 3, RED.mix(0.6).filled())),
        )?;
        if let Some((a, b)) = fit {
            // The fit is drawn over the data's range only: outside it, it says nothing.
            let lo = points.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
            let hi = points.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max);
            let span = (0..=20).map(move |i| {
                let x = lo + (hi - lo) * i as f64 / 20.0;
                (x, a * x + b)
            });
            c.draw_series(LineSeries::new(span, RED.stroke_width(2)))?;
        }
        Ok(())
    })
}

/// One line of the forecast plot: mean detectability (0–1) against day.
#[derive(Debug, Clone)]
pub struct ForecastLine {
    /// Legend label (empty: not in the legend).
    pub label: String,
    /// `(day, detectability 0–1)`.
    pub points: Vec<(f64, f64)>,
    /// Drawn thick and black (the site).
    pub emphasis: bool,
    /// Drawn dashed (after the cut).
    pub dashed: bool,
}

/// Size of the forecast chart above its legend strip.
const FORECAST_CHART: (u32, u32) = (640, 380);

/// The colour and width each forecast line is drawn with: the site thick and black,
/// named zones from a palette, unnamed ones thin and grey.
fn forecast_styles(lines: &[ForecastLine]) -> Vec<ShapeStyle> {
    let palette = [
        BLUE,
        RED,
        GREEN,
        MAGENTA,
        CYAN,
        RGBColor(230, 140, 0),
        RGBColor(120, 70, 160),
        RGBColor(90, 90, 90),
    ];
    let mut coloured = 0;
    lines
        .iter()
        .map(|line| {
            let colour = match (line.emphasis, line.label.is_empty()) {
                (true, _) => BLACK,
                (false, false) => {
                    coloured += 1;
                    palette[(coloured - 1) % palette.len()]
                }
                (false, true) => RGBColor(150, 150, 150),
            };
            let width = if line.emphasis {
                3
            } else {
                1 + (!line.label.is_empty()) as u32
            };
            let alpha = if line.label.is_empty() && !line.emphasis {
                0.5
            } else {
                1.0
            };
            colour.mix(alpha).stroke_width(width)
        })
        .collect()
}

/// Mean detectability (percent) against day from today, one line per zone, with the
/// flying threshold and today marked; the legend is a strip under the chart, each
/// entry drawn as its line is (the after-cut line dashed).
pub fn forecast_svg(lines: &[ForecastLine], threshold: f64, horizon_days: u32) -> String {
    let styles = forecast_styles(lines);
    let t = threshold * 100.0;
    let threshold_style = RED.mix(0.7).stroke_width(1);
    let mut legend = vec![(
        format!("fly above {t:.0} %"),
        Mark::Line(threshold_style.color, 1),
    )];
    for (line, style) in lines.iter().zip(&styles) {
        if !line.label.is_empty() {
            let (c, w) = (style.color, style.stroke_width);
            let mark = if line.dashed {
                Mark::Dashed(c, w)
            } else {
                Mark::Line(c, w)
            };
            legend.push((line.label.clone(), mark));
        }
    }
    strip_plot(FORECAST_CHART, 2, &legend, |root| {
        let hi = (horizon_days.max(1)) as f64;
        let lo = -0.04 * hi;
        let mut c = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(56)
            .build_cartesian_2d(lo..hi * 1.02, 0f64..100f64)?;
        c.configure_mesh()
            .x_desc("days from today")
            .y_desc("mean detectability (%)")
            .label_style(TICK_FONT)
            .axis_desc_style(TICK_FONT)
            .light_line_style(WHITE)
            .draw()?;
        c.draw_series(LineSeries::new(
            vec![(lo, t), (hi * 1.02, t)],
            threshold_style,
        ))?;
        c.draw_series(LineSeries::new(
            vec![(0.0, 0.0), (0.0, 100.0)],
            BLACK.mix(0.35),
        ))?;
        c.draw_series(std::iter::once(Text::new(
            "today",
            (hi * 0.01, 4.0),
            TICK_FONT.into_font(),
        )))?;
        for (line, &style) in lines.iter().zip(&styles) {
            let pts: Vec<(f64, f64)> = line.points.iter().map(|&(d, v)| (d, v * 100.0)).collect();
            if line.dashed {
                c.draw_series(DashedLineSeries::new(pts, 8, 5, style))?;
            } else {
                c.draw_series(LineSeries::new(pts, style))?;
            }
        }
        Ok(())
    })
}

/// A reliability diagram: observed recall against mean predicted probability per bin,
/// for the map as it is and for the calibrated probabilities, each with the bins'
/// Wilson 95 % intervals, and the 1:1 line (perfect calibration).
pub fn reliability_svg(
    before: &crate::survey::calibration::Calibration,
    after: &crate::survey::calibration::Calibration,
) -> String {
    let points = |c: &crate::survey::calibration::Calibration| -> Vec<(f64, f64, f64, f64, usize)> {
        c.bins
            .iter()
            .filter_map(|b| {
                let (x, y, w) = (b.mean_predicted?, b.observed_rate?, b.wilson_95?);
                Some((
                    100.0 * x,
                    100.0 * y,
                    100.0 * w.lower,
                    100.0 * w.upper,
                    b.count,
                ))
            })
            .collect()
    };
    let (pb, pa) = (points(before), points(after));
    let (lo, hi) = fitted_pct_range(
        pb.iter()
            .chain(&pa)
            .flat_map(|&(x, y, l, h, _)| [x, y, l, h]),
    );
    let series = [
        (&pb, RGBColor(150, 80, 40), "the map as it is", -0.6),
        (&pa, RGBColor(30, 120, 70), "field-calibrated", 0.6),
    ];
    let mut legend = vec![(
        "1:1 (calibrated: found as predicted)".to_string(),
        Mark::Line(BLACK.mix(0.5), 1),
    )];
    for (_, colour, name, _) in &series {
        legend.push((
            format!("{name}, with Wilson 95 % intervals"),
            Mark::Dot(colour.to_rgba(), 5),
        ));
    }
    qa_plot(&legend, |root| {
        let mut c = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(lo..hi, lo..hi)?;
        c.configure_mesh()
            .x_desc("probability of detection, mean per bin (%)")
            .y_desc("observed recall in the bin (%)")
            .label_style(TICK_FONT)
            .axis_desc_style(DESC_FONT)
            .light_line_style(WHITE)
            .draw()?;
        c.draw_series(LineSeries::new([(lo, lo), (hi, hi)], BLACK.mix(0.5)))?;
        for (pts, colour, _, dx) in series {
            c.draw_series(pts.iter().map(|&(x, _, lo, hi, _)| {
                PathElement::new(vec![(x + dx, lo), (x + dx, hi)], colour.mix(0.6))
            }))?;
            c.draw_series(pts.iter().map(|&(x, y, _, _, n)| {
                let r = (2.0 + (n as f64).sqrt() * 0.8).min(10.0) as i32;
                Circle::new((x + dx, y), r, colour.mix(0.8).filled())
            }))?;
        }
        Ok(())
    })
}

/// `y = a·x ± |b|` with the sign written once: "y = 1.41x − 58.40", not "+ -58.40".
pub fn line_equation(a: f64, b: f64, decimals: usize) -> String {
    let sign = if b < 0.0 { '−' } else { '+' };
    format!("y = {a:.decimals$}x {sign} {:.decimals$}", b.abs())
}

/// Recall versus foliar cover: each truth item at its cover (found at 100 %, missed at
/// 0 %), observed recall per cover bin `(bin centre %, recall %, count)`, and the
/// model's sigmoid.
pub fn recall_vs_cover_svg(
    items: &[(f64, bool)],
    bins: &[(f64, f64, usize)],
    curve: &RecallCurve,
) -> String {
    // Cover from 0 to a round value past the items' and the curve's fall (X0).
    let (_, top) = fitted_pct_range(
        items
            .iter()
            .map(|i| i.0)
            .chain(bins.iter().map(|b| b.0))
            .chain([curve.x0 + 25.0]),
    );
    let legend = [
        (
            format!("model: k = {:.4}, X0 = {:.2}", curve.k, curve.x0),
            Mark::Line(BLUE.to_rgba(), 2),
        ),
        (
            "reference items (found at the top, missed at the bottom)".to_string(),
            Mark::Dot(BLACK.mix(0.5), 3),
        ),
        (
            "observed recall per cover bin (area ∝ items)".to_string(),
            Mark::Dot(RED.mix(0.7), 5),
        ),
    ];
    qa_plot(&legend, |root| {
        let mut c = ChartBuilder::on(root)
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..top, -5f64..105f64)?;
        c.configure_mesh()
            .x_desc("foliar cover above the object's height (%)")
            .y_desc("recall (%)")
            .label_style(TICK_FONT)
            .axis_desc_style(DESC_FONT)
            .light_line_style(WHITE)
            .draw()?;
        c.draw_series(LineSeries::new(
            (0..=200).map(|i| {
                let x = top * i as f64 / 200.0;
                (x, 100.0 * curve.recall(x))
            }),
            BLUE.stroke_width(2),
        ))?;
        c.draw_series(items.iter().map(|&(f, found)| {
            let y = if found { 102.0 } else { -2.0 };
            Circle::new((f.clamp(0.0, top), y), 2, BLACK.mix(0.35).filled())
        }))?;
        c.draw_series(bins.iter().map(|&(x, y, n)| {
            let r = (2.0 + (n as f64).sqrt() * 1.5).min(12.0) as i32;
            Circle::new((x, y), r, RED.mix(0.7).filled())
        }))?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_are_svg_with_their_series() {
        let svg = rolling_recall_svg(
            &[(50.0, 40.0), (90.0, 85.0)],
            Some((0.9, 2.0)),
            "this site",
            "predicted",
        );
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{svg}"
        );
        assert!(svg.contains("0.83x + 7.14") && svg.contains("this site: y = 0.90x + 2.00"));
        assert_eq!(line_equation(1.41, -58.4, 2), "y = 1.41x − 58.40");
        assert_eq!(line_equation(0.5, 0.0, 2), "y = 0.50x + 0.00");
        let svg = recall_vs_cover_svg(
            &[(10.0, true), (70.0, false)],
            &[(10.0, 100.0, 1)],
            &RecallCurve::PAPER,
        );
        assert!(svg.contains("X0 = 35.81"));
        assert!(svg.matches("<circle").count() >= 3);
    }

    #[test]
    fn axes_fit_the_data_and_lines_stop_at_the_frame() {
        assert_eq!(fitted_pct_range([83.0, 99.5, 76.7]), (70.0, 100.0));
        assert_eq!(fitted_pct_range([40.0, 45.0]), (30.0, 50.0));
        assert_eq!(fitted_pct_range([1.0]), (0.0, 20.0));
        assert_eq!(fitted_pct_range(std::iter::empty()), (0.0, 100.0));
        assert_eq!(fitted_pct_range([f64::NAN, 150.0]), (80.0, 100.0));
        // The paper's fit leaves the 70–100 square at its bottom edge, x = 75.73.
        let l = line_in_box(0.83, 7.14, 70.0, 100.0);
        assert!(
            (l[0].0 - 75.734).abs() < 1e-3 && (l[0].1 - 70.0).abs() < 1e-9,
            "{l:?}"
        );
        assert_eq!(l[1], (100.0, 90.14));
        assert_eq!(
            line_in_box(1.0, 0.0, 70.0, 100.0),
            [(70.0, 70.0), (100.0, 100.0)]
        );
        assert_eq!(
            line_in_box(1.0, 10.0, 70.0, 100.0),
            [(70.0, 80.0), (90.0, 100.0)]
        );
        assert!(line_in_box(1.0, 50.0, 70.0, 100.0).is_empty());
        assert!(line_in_box(1.0, 80.0, 0.0, 10.0).is_empty());
        // Text big enough to read: 12.8 px or more on a 560 px plot, which the page shows
        // at 520 px or more at 1280 px (11.9 px).
        let svg = rolling_recall_svg(&[(80.0, 70.0), (95.0, 90.0)], None, "site", "x");
        let sizes: Vec<f64> = svg
            .split(r#"font-size=""#)
            .skip(1)
            .map(|r| r[..r.find('"').unwrap()].parse().unwrap())
            .collect();
        assert!(sizes.len() > 10, "{svg}");
        assert!(sizes.iter().all(|&f| f >= 12.8), "{sizes:?}");
    }
}
