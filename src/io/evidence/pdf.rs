//! `report.pdf`: the HTML report printed to A4 by headless Chromium, the same engine a
//! reader's browser prints it with (the page's print stylesheet applies). Chromium is
//! found as `$CLEARSIGHT_CHROMIUM`, else `chromium`, `chromium-browser` or
//! `google-chrome` on the PATH; without it `--pdf` is refused before any work, with the
//! package to install.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::error::{Error, Result};

const CANDIDATES: [&str; 3] = ["chromium", "chromium-browser", "google-chrome"];

/// Flags for a quiet, offline, throwaway headless browser.
pub const HEADLESS_FLAGS: [&str; 8] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
];

/// The Chromium executable to print with.
///
/// # Errors
/// [`Error::Write`] naming the fix when none is found.
pub fn find_chromium(target: &Path) -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("CLEARSIGHT_CHROMIUM") {
        let p = PathBuf::from(p);
        if p.is_file() {
            return Ok(p);
        }
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for c in CANDIDATES {
            let p = dir.join(c);
            if p.is_file() {
                return Ok(p);
            }
        }
    }
    Err(Error::Write {
        path: target.to_path_buf(),
        message: "--pdf prints the report with headless Chromium, which is not installed: `apt-get install chromium` (or set CLEARSIGHT_CHROMIUM to a Chrome/Chromium executable), or drop --pdf and print report.html from a browser".into(),
    })
}

/// Prints the page `html` to `pdf` with Chromium: A4 from the page's print stylesheet,
/// no header or footer, no network. The page is printed from a private copy with an
/// `.html` name (Chromium reads a file by its extension).
///
/// # Errors
/// [`Error::Write`] with Chromium's message when it fails or writes nothing.
pub fn print_pdf(chromium: &Path, html: &[u8], pdf: &Path, target: &Path) -> Result<()> {
    let werr = |message: String| Error::Write {
        path: target.to_path_buf(),
        message,
    };
    let scratch = std::env::temp_dir().join(format!("clearsight-print-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    crate::io::atomic::register_temporary(&scratch);
    std::fs::create_dir_all(&scratch).map_err(|e| werr(format!("{}: {e}", scratch.display())))?;
    let page = scratch.join("report.html");
    std::fs::write(&page, html).map_err(|e| werr(format!("{}: {e}", page.display())))?;
    let result = run_chromium(chromium, &scratch, &page, pdf, &werr);
    crate::io::atomic::remove_temporary(&scratch);
    result
}

fn run_chromium(
    chromium: &Path,
    scratch: &Path,
    page: &Path,
    pdf: &Path,
    werr: &dyn Fn(String) -> Error,
) -> Result<()> {
    let profile = scratch.join("profile");
    let html_abs = page.to_path_buf();
    let pdf_abs = std::path::absolute(pdf).map_err(|e| werr(e.to_string()))?;
    let mut cmd = Command::new(chromium);
    cmd.args(HEADLESS_FLAGS)
        .arg("--no-pdf-header-footer")
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--print-to-pdf={}", pdf_abs.display()))
        .arg(format!("file://{}", html_abs.display()));
    // Tracked: an interrupt kills Chromium before it removes the pending PDF.
    let (status, stderr) = crate::io::atomic::run_tracked(&mut cmd)
        .map_err(|e| werr(format!("cannot run {}: {e}", chromium.display())))?;
    let written = std::fs::metadata(pdf).map(|m| m.len()).unwrap_or(0);
    if !status.success() || written == 0 {
        return Err(werr(format!(
            "{} did not print the report ({status}): {}",
            chromium.display(),
            stderr.lines().last().unwrap_or("")
        )));
    }
    Ok(())
}
