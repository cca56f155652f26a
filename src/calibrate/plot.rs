//! A self-contained HTML page with an inline SVG of a calibration: bin means (circle
//! area proportional to the bin's count, as in the paper's Fig. 6), both fitted curves
//! and the paper's curve (Eq. 5, k = −0.132379, X0 = 35.80863) for reference. No script,
//! no font or style from the network.

use std::fmt::Write as _;

use crate::calibrate::fit::Calibration;
use crate::model::RecallCurve;

const W: f64 = 720.0;
const H: f64 = 440.0;
const LEFT: f64 = 60.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 20.0;
const BOTTOM: f64 = 50.0;
/// Radius of the circle of the fullest bin, px.
const R_MAX: f64 = 12.0;

/// Escapes text for HTML and SVG content and attribute values (the report's escaper).
///
/// ```
/// assert_eq!(clearsight::calibrate::plot::escape("<a href=\"x\">&'"),
///            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
/// ```
pub use crate::report::svg::esc as escape;

fn px(cover_pct: f64, recall: f64) -> (f64, f64) {
    (
        LEFT + cover_pct / 100.0 * (W - LEFT - RIGHT),
        TOP + (1.0 - recall) * (H - TOP - BOTTOM),
    )
}

fn curve_path(c: &RecallCurve) -> String {
    let mut d = String::new();
    for i in 0..=200 {
        let f = i as f64 * 0.5;
        let (x, y) = px(f, c.recall(f));
        let _ = write!(d, "{}{x:.1},{y:.1} ", if i == 0 { "M" } else { "L" });
    }
    d
}

/// The SVG of the calibration (axes, bin means, the three curves, a legend).
pub fn svg(c: &Calibration) -> String {
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {W} {H}\" width=\"{W}\" height=\"{H}\" role=\"img\" aria-label=\"recall versus occlusion\">\n"
    );
    let (x0, y0) = px(0.0, 0.0);
    let (x1, y1) = px(100.0, 1.0);
    let _ = writeln!(
        s,
        "<rect x=\"{x0}\" y=\"{y1}\" width=\"{}\" height=\"{}\" fill=\"#fafafa\" stroke=\"#999\"/>",
        x1 - x0,
        y0 - y1
    );
    for i in 0..=10 {
        let f = i as f64 * 10.0;
        let (x, _) = px(f, 0.0);
        let (_, y) = px(0.0, f / 100.0);
        let _ = writeln!(s, "<line x1=\"{x}\" y1=\"{y0}\" x2=\"{x}\" y2=\"{}\" stroke=\"#999\"/><text x=\"{x}\" y=\"{}\" font-size=\"11\" text-anchor=\"middle\">{f}</text>", y0 + 4.0, y0 + 17.0);
        let _ = writeln!(s, "<line x1=\"{}\" y1=\"{y}\" x2=\"{x0}\" y2=\"{y}\" stroke=\"#999\"/><text x=\"{}\" y=\"{}\" font-size=\"11\" text-anchor=\"end\">{:.1}</text>", x0 - 4.0, x0 - 7.0, y + 4.0, f / 100.0);
    }
    let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" font-size=\"13\" text-anchor=\"middle\">occlusion (foliar cover), %</text>", 0.5 * (x0 + x1), H - 10.0);
    let _ = writeln!(s, "<text transform=\"translate(16 {}) rotate(-90)\" font-size=\"13\" text-anchor=\"middle\">recall</text>", 0.5 * (y0 + y1));
    let n_max = c.bins.iter().map(|b| b.n).max().unwrap_or(1).max(1) as f64;
    for b in &c.bins {
        let (x, y) = px(b.occlusion_pct, b.recall);
        let r = R_MAX * (b.n as f64 / n_max).sqrt();
        let _ = writeln!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r:.2}\" fill=\"#3b7dd8\" fill-opacity=\"0.45\" stroke=\"#1d4f91\" stroke-width=\"0.6\"><title>{:.0}–{:.0} %: {} images, recall {:.3}</title></circle>", b.lo_pct, b.lo_pct + 1.0, b.n, b.recall);
    }
    let curves = [
        (
            &RecallCurve::PAPER,
            "#888",
            "2 4",
            "paper (Baur et al. 2024, Eq. 5)",
        ),
        (&c.binned.curve, "#d8833b", "7 4", "binned least squares"),
        (&c.mle.curve, "#b2182b", "none", "maximum likelihood"),
    ];
    for (i, (curve, colour, dash, label)) in curves.iter().enumerate() {
        let _ = writeln!(s, "<path d=\"{}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"{dash}\"/>", curve_path(curve));
        let ly = y1 + 18.0 + 18.0 * i as f64;
        let lx = x1 - 345.0;
        let _ = writeln!(s, "<line x1=\"{lx}\" y1=\"{ly}\" x2=\"{}\" y2=\"{ly}\" stroke=\"{colour}\" stroke-width=\"2\" stroke-dasharray=\"{dash}\"/><text x=\"{}\" y=\"{}\" font-size=\"11\">{} (k = {:.4}, X0 = {:.2} %)</text>", lx + 28.0, lx + 34.0, ly + 4.0, escape(label), curve.k, curve.x0);
    }
    s.push_str("</svg>\n");
    s
}

/// The full HTML page: `title` and `subtitle` (user text, escaped here), the SVG, and a
/// table of both fits.
pub fn html(c: &Calibration, title: &str, subtitle: &str) -> String {
    let m = &c.mle;
    let b = &c.binned;
    let ci = |i: &crate::calibrate::mle::Interval| format!("{:.4} … {:.4}", i.lo, i.hi);
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n<style>body{{font-family:sans-serif;margin:2em;color:#222}}table{{border-collapse:collapse}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}th{{background:#eee}}</style>\n</head>\n<body>\n<h1>{t}</h1>\n<p>{st}</p>\n{svg}<table>\n<tr><th>fit</th><th>k</th><th>X0 (%)</th><th>95 % interval k</th><th>95 % interval X0</th><th>LSE (Σ residual²)</th><th>R²</th></tr>\n<tr><td>maximum likelihood (raw 0/1, n = {n})</td><td>{mk:.6}</td><td>{mx:.4}</td><td>{kci}</td><td>{xci}</td><td></td><td></td></tr>\n<tr><td>binned least squares ({nb} bins of 1 %)</td><td>{bk:.6}</td><td>{bx:.4}</td><td></td><td></td><td>{lse:.4}</td><td>{r2:.4}</td></tr>\n<tr><td>paper (YOLOv8, PFM-1)</td><td>-0.132379</td><td>35.80863</td><td></td><td></td><td>0.063</td><td>0.996</td></tr>\n</table>\n<p>Circles: mean detection per 1 % occlusion bin, area proportional to the number of images in the bin. Intervals: profile likelihood, χ²₁ at 0.95.</p>\n</body>\n</html>\n",
        t = escape(title),
        st = escape(subtitle),
        svg = svg(c),
        n = c.n,
        mk = m.curve.k,
        mx = m.curve.x0,
        kci = ci(&m.k_ci),
        xci = ci(&m.x0_ci),
        nb = b.points,
        bk = b.curve.k,
        bx = b.curve.x0,
        lse = b.sse,
        r2 = b.r2,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibrate::fit::{calibrate, Outcome};

    #[test]
    fn page_is_self_contained_and_escaped() {
        let outcomes: Vec<Outcome> = (0..400)
            .map(|i| Outcome {
                occlusion_pct: (i % 100) as f64,
                detected: (i * 37 % 100) as f64 > (i % 100) as f64,
            })
            .collect();
        let c = calibrate(&outcomes).unwrap();
        let page = html(&c, "class <script>alert(1)</script>", "from a&b.csv");
        assert!(!page.contains("<script"));
        assert!(page.contains("&lt;script&gt;") && page.contains("a&amp;b.csv"));
        assert!(!page.contains("http://") || page.matches("http://").count() == 1);
        assert!(page.contains("xmlns=\"http://www.w3.org/2000/svg\""));
        assert_eq!(page.matches("<circle").count(), c.bins.len());
        assert_eq!(page.matches("<path").count(), 3);
    }
}
