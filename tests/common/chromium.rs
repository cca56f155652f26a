//! Headless Chromium for the report tests: screenshots, and the requests a page makes.

use std::path::Path;
use std::process::Command;

use serde_json::Value;

/// The Chromium binary on PATH, if any.
pub fn find() -> Option<&'static str> {
    ["chromium", "chromium-browser", "google-chrome"]
        .into_iter()
        .find(|c| {
            Command::new(c)
                .arg("--version")
                .output()
                .is_ok_and(|o| o.status.success())
        })
}

/// Flags for a quiet, offline, throwaway browser (the ones `--pdf` prints with).
pub const FLAGS: [&str; 8] = clearsight::io::evidence::pdf::HEADLESS_FLAGS;

/// Renders `page` in headless Chromium at `window` ("W,H"): a screenshot, and the URLs
/// that the page itself asked for (from Chromium's net log: requests whose site is the
/// file:// page, so the browser's own background traffic does not count).
pub fn render(
    chromium: &str,
    page: &Path,
    dir: &Path,
    tag: &str,
    window: &str,
) -> (Vec<u8>, Vec<String>) {
    let (shot, netlog, profile) = (
        dir.join(format!("{tag}.png")),
        dir.join(format!("{tag}-net.json")),
        dir.join(format!("{tag}-profile")),
    );
    let out = Command::new(chromium)
        .args(FLAGS)
        .arg(format!("--window-size={window}"))
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--log-net-log={}", netlog.display()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(format!("file://{}", page.display()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let log: Value = serde_json::from_slice(&std::fs::read(&netlog).unwrap()).unwrap();
    let start_job = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
        .as_u64()
        .unwrap();
    let urls = log["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e["type"].as_u64() == Some(start_job))
        .filter(|e| {
            e["params"]["network_isolation_key"]
                .as_str()
                .is_some_and(|k| k.contains("file://"))
        })
        .filter_map(|e| e["params"]["url"].as_str().map(String::from))
        .collect();
    (std::fs::read(&shot).unwrap(), urls)
}

/// The DOM of `page` after its scripts ran, at `window` ("W,H").
pub fn dump_dom(chromium: &str, page: &Path, dir: &Path, tag: &str, window: &str) -> String {
    let out = Command::new(chromium)
        .args(FLAGS)
        .arg(format!("--window-size={window}"))
        .arg(format!(
            "--user-data-dir={}",
            dir.join(format!("{tag}-profile")).display()
        ))
        .arg("--dump-dom")
        .arg(format!("file://{}", page.display()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Lays `page` out in a frame `width` px wide (Chromium's headless window is at least
/// 500 px wide; a frame can be narrower) and returns what `script` reports about it.
/// The script runs in a copy of the page without its Content-Security-Policy (which
/// forbids scripts) and reports with `report(text)`.
pub fn probe_at_width(chromium: &str, page: &Path, dir: &Path, width: u32, script: &str) -> String {
    let html = std::fs::read_to_string(page).unwrap();
    let csp = html
        .find(r#"<meta http-equiv="Content-Security-Policy""#)
        .unwrap();
    let csp_end = csp + html[csp..].find('>').unwrap() + 1;
    let probed = format!("{}{}", &html[..csp], &html[csp_end..]).replace(
        "</body>",
        &format!(
            "<script>function report(t) {{ parent.postMessage(t, '*'); }}\n{script}</script></body>"
        ),
    );
    let folder = page.parent().unwrap();
    let copy = folder.join(format!("probe-{width}.html"));
    std::fs::write(&copy, probed).unwrap();
    let frame = folder.join(format!("frame-{width}.html"));
    std::fs::write(
        &frame,
        format!(
            r#"<html><head><title>none</title></head><body style="margin:0"><script>addEventListener('message', function (e) {{ document.title = 'PROBE[' + e.data + ']PROBE'; }});</script><iframe src="probe-{width}.html" style="border:0;width:{width}px;height:900px"></iframe></body></html>"#
        ),
    )
    .unwrap();
    // Virtual time lets the frame load and its message arrive before the DOM is dumped.
    let out = Command::new(chromium)
        .args(FLAGS)
        .arg("--window-size=1400,1000")
        .arg(format!(
            "--user-data-dir={}",
            dir.join(format!("frame-{width}-profile")).display()
        ))
        .arg("--hide-scrollbars")
        .arg("--virtual-time-budget=5000")
        .arg("--dump-dom")
        .arg(format!("file://{}", frame.display()))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dom = String::from_utf8_lossy(&out.stdout).into_owned();
    std::fs::remove_file(&copy).ok();
    std::fs::remove_file(&frame).ok();
    let start = dom
        .find("PROBE[")
        .unwrap_or_else(|| panic!("no report from the probe at {width} px: {dom}"));
    let rest = &dom[start + 6..];
    rest[..rest.find("]PROBE").unwrap()].to_string()
}

/// What [`fits_at_width`] asks of a page: the page's and the viewport's widths, the
/// elements reaching past the viewport or scrolling sideways, and the first row of
/// `#zone-table`'s layout and text.
const FIT_PROBE: &str = r#"
document.querySelectorAll('details').forEach(function (d) { d.open = true; });
var root = document.documentElement, wide = [];
document.querySelectorAll('body *').forEach(function (e) {
  var r = e.getBoundingClientRect();
  var scrolls = e.scrollWidth > e.clientWidth + 1 && getComputedStyle(e).overflowX != 'visible';
  if ((r.width > 0 && r.right > root.clientWidth + 1) || scrolls)
    wide.push(e.tagName + '.' + (e.getAttribute('class') || ''));
});
var row = document.querySelector('#zone-table tbody tr');
report(JSON.stringify({ scroll: root.scrollWidth, client: root.clientWidth, wide: wide.slice(0, 6),
  display: row ? getComputedStyle(row).display : '', card: row ? row.innerText : '' }));
"#;

/// Lays `page` out `width` px wide and asserts that nothing on it is wider than the frame
/// (no sideways scroll, no element past the edge) and that `#zone-table`'s rows are cards
/// below 900 px and table rows above. Returns the first zone row's text.
pub fn assert_fits_at_width(chromium: &str, page: &Path, dir: &Path, width: u32) -> String {
    let probe = probe_at_width(chromium, page, dir, width, FIT_PROBE);
    let p: Value = serde_json::from_str(&probe).unwrap();
    assert_eq!(p["client"], width, "{probe}");
    assert!(
        p["scroll"].as_u64() <= p["client"].as_u64(),
        "horizontal scroll at {width} px: {probe}"
    );
    assert_eq!(p["wide"], serde_json::json!([]), "too wide at {width} px");
    let want = if width < 900 { "grid" } else { "table-row" };
    assert_eq!(p["display"], want, "zone rows at {width} px: {probe}");
    p["card"].as_str().unwrap().to_string()
}

/// A marker on a map as a finger meets it ([`finger_taps`]).
#[derive(Debug, Clone)]
pub struct FingerTap {
    /// Width of its hit area in CSS px (its `.hit` circle's box, or its link's where the
    /// circle is a `<use>` copy).
    pub width: f64,
    /// How many of the four points 8 px left, right, above and below its centre
    /// hit-test to its own link.
    pub own: u32,
    /// Whether it stands clear: no other marker's centre within its hit area's width,
    /// and nothing matching `covers` over those four points.
    pub clear: bool,
}

/// What [`finger_taps`] asks of a page: `LINKS` and `COVERS` are replaced by selectors.
const FINGER_PROBE: &str = r##"
var marks = Array.prototype.slice.call(document.querySelectorAll('LINKS'));
var others = Array.prototype.slice.call(document.querySelectorAll('COVERS'));
function area(a) { return (a.querySelector('.hit') || a).getBoundingClientRect(); }
var centres = marks.map(function (a) { var r = area(a); return [r.left + r.width / 2, r.top + r.height / 2, r.width]; });
var out = [];
marks.forEach(function (a, i) {
  a.scrollIntoView({ block: 'center', inline: 'center' });
  var r = area(a), cx = r.left + r.width / 2, cy = r.top + r.height / 2;
  var points = [[cx - 8, cy], [cx + 8, cy], [cx, cy - 8], [cx, cy + 8]];
  var own = points.filter(function (p) { var e = document.elementFromPoint(p[0], p[1]); return e && e.closest('a') === a; }).length;
  var covered = others.some(function (o) { var b = o.getBoundingClientRect(); return points.some(function (p) { return p[0] >= b.left && p[0] <= b.right && p[1] >= b.top && p[1] <= b.bottom; }); });
  var crowded = centres.some(function (c, j) { return j != i && Math.hypot(c[0] - centres[i][0], c[1] - centres[i][1]) < centres[i][2]; });
  out.push({ width: r.width, own: own, clear: !covered && !crowded });
});
report(JSON.stringify(out));
"##;

/// Lays `page` out `width` px wide and taps about each marker link matching `links` as
/// a finger would, with the real hit-testing of the page's own SVG and CSS
/// (`elementFromPoint` runs in the probe's copy only: the page has no script).
pub fn finger_taps(
    chromium: &str,
    page: &Path,
    dir: &Path,
    width: u32,
    links: &str,
    covers: &str,
) -> Vec<FingerTap> {
    let script = FINGER_PROBE
        .replace("LINKS", links)
        .replace("COVERS", covers);
    let probe = probe_at_width(chromium, page, dir, width, &script);
    let marks: Vec<Value> = serde_json::from_str(&probe).unwrap();
    marks
        .iter()
        .map(|m| FingerTap {
            width: m["width"].as_f64().unwrap(),
            own: m["own"].as_u64().unwrap() as u32,
            clear: m["clear"] == true,
        })
        .collect()
}

/// Asserts what a finger needs of the markers `taps` describes: each hit area at least
/// 24 CSS px across, at least `min_clear` markers standing clear, and each of those
/// taking a tap 8 px off its centre on every side.
pub fn assert_fingers_find(taps: &[FingerTap], min_clear: usize) {
    assert!(!taps.is_empty(), "no marker");
    let narrowest = taps.iter().map(|t| t.width).fold(f64::INFINITY, f64::min);
    assert!(narrowest >= 24.0, "a marker {narrowest} px across");
    let clear: Vec<&FingerTap> = taps.iter().filter(|t| t.clear).collect();
    assert!(
        clear.len() >= min_clear,
        "too few markers stand clear: {taps:?}"
    );
    assert!(
        clear.iter().all(|t| t.own == 4),
        "a tap 8 px off a marker's centre misses it: {taps:?}"
    );
}

/// What [`tap_shows_card`] asks of a page: `LINK` is replaced by a selector.
const CARD_PROBE: &str = r##"
function tap(el) { el.dispatchEvent(new MouseEvent('click', { bubbles: true, cancelable: true, view: window })); }
var link = document.querySelector('LINK'), out = {};
var id = link ? link.getAttribute('href').slice(1) : '', card = document.getElementById(id);
out.id = id;
out.before = card ? getComputedStyle(card).display : 'no card';
if (link) tap(link.querySelector('path, circle, rect, use') || link);
setTimeout(function () {
  out.target = (document.querySelector(':target') || {}).id || '';
  out.after = card ? getComputedStyle(card).display : '';
  out.height = card ? card.getBoundingClientRect().height : 0;
  out.text = card ? card.innerText : '';
  out.shown = Array.prototype.filter.call(document.querySelectorAll('ol.marks li'), function (c) { return getComputedStyle(c).display != 'none'; }).length;
  report(JSON.stringify(out));
}, 100);
"##;

/// Lays `page` out `width` px wide, taps the first link matching `link` (a zone or
/// marker on a map) and asserts that the card it links to (an `ol.marks` item) was
/// hidden, is the page's target afterwards, shown and the only card shown. Returns the
/// card's id and text.
pub fn tap_shows_card(
    chromium: &str,
    page: &Path,
    dir: &Path,
    width: u32,
    link: &str,
) -> (String, String) {
    let probe = probe_at_width(
        chromium,
        page,
        dir,
        width,
        &CARD_PROBE.replace("LINK", link),
    );
    let p: Value = serde_json::from_str(&probe).unwrap();
    let id = p["id"].as_str().unwrap().to_string();
    assert!(!id.is_empty(), "no link {link}: {probe}");
    assert_eq!(
        p["before"], "none",
        "cards are hidden until tapped: {probe}"
    );
    assert_eq!(
        p["target"],
        id.as_str(),
        "the tap targets the card: {probe}"
    );
    assert_eq!(p["after"], "block", "the card is shown: {probe}");
    assert!(p["height"].as_f64().unwrap() > 10.0, "{probe}");
    assert_eq!(p["shown"], 1, "one card at a time: {probe}");
    (id, p["text"].as_str().unwrap().to_string())
}
