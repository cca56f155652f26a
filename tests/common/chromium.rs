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
