//! A progress bar on stderr, hidden when stderr is not a terminal or with `--quiet`.
//!
//! With `CLEARSIGHT_PROGRESS=lines` (what the QGIS plugin sets), the bar is written as
//! plain lines instead, `progress: WHAT POS/LEN`, a few a second, for a program that
//! reads stderr through a pipe to show the progress itself.

use std::io::{IsTerminal, Write};
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle, TermLike};

/// The environment variable that asks for progress as lines.
pub const PROGRESS_ENV: &str = "CLEARSIGHT_PROGRESS";

/// A bar counting `total` units of `what`.
pub fn bar(total: u64, what: &str, quiet: bool) -> ProgressBar {
    let lines = std::env::var_os(PROGRESS_ENV).is_some_and(|v| v == "lines");
    if lines && !quiet {
        let pb = ProgressBar::with_draw_target(
            Some(total),
            ProgressDrawTarget::term_like_with_hz(Box::new(Lines::default()), 2),
        );
        let style = ProgressStyle::with_template(&format!("{what} {{pos}}/{{len}}"))
            .unwrap_or_else(|_| ProgressStyle::default_bar());
        pb.set_style(style);
        return pb;
    }
    let pb = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if quiet || !std::io::stderr().is_terminal() {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    }
    let style = ProgressStyle::with_template(&format!(
        "{{spinner}} {what} [{{bar:40}}] {{pos}}/{{len}} {{percent}}% ETA {{eta}}"
    ))
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    pb.set_style(style.progress_chars("=> "));
    pb
}

/// A "terminal" that writes each drawing of the bar as one `progress: …` line on stderr.
#[derive(Debug, Default)]
struct Lines {
    /// The line being drawn.
    line: Mutex<String>,
}

impl Lines {
    /// Writes the line drawn so far, if any.
    fn emit(&self) -> std::io::Result<()> {
        let mut line = self.line.lock().unwrap_or_else(|e| e.into_inner());
        let text = line.trim();
        if !text.is_empty() {
            writeln!(std::io::stderr(), "progress: {text}")?;
        }
        line.clear();
        Ok(())
    }
}

impl TermLike for Lines {
    fn width(&self) -> u16 {
        200
    }

    fn move_cursor_up(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }

    fn move_cursor_down(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }

    fn move_cursor_right(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }

    fn move_cursor_left(&self, _: usize) -> std::io::Result<()> {
        Ok(())
    }

    fn write_line(&self, s: &str) -> std::io::Result<()> {
        self.line
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push_str(s);
        self.emit()
    }

    fn write_str(&self, s: &str) -> std::io::Result<()> {
        self.line
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push_str(s);
        Ok(())
    }

    fn clear_line(&self) -> std::io::Result<()> {
        self.line.lock().unwrap_or_else(|e| e.into_inner()).clear();
        Ok(())
    }

    fn flush(&self) -> std::io::Result<()> {
        self.emit()
    }
}

/// The command line's [`clearsight::progress::Progress`]: a [`bar`] per stage, notes as
/// `note: …` lines on stderr; nothing with `--quiet`.
#[derive(Debug)]
pub struct Shown {
    /// `--quiet`.
    quiet: bool,
    /// The current stage's bar.
    bar: Option<ProgressBar>,
}

impl Shown {
    /// Progress shown unless `quiet`.
    pub fn new(quiet: bool) -> Self {
        Shown { quiet, bar: None }
    }
}

impl clearsight::progress::Progress for Shown {
    fn start(&mut self, what: &str, total: u64) {
        self.bar = Some(bar(total, what, self.quiet));
    }

    fn set(&mut self, done: u64) {
        if let Some(b) = &self.bar {
            b.set_position(done);
        }
    }

    fn finish(&mut self) {
        if let Some(b) = self.bar.take() {
            b.finish_and_clear();
        }
    }

    fn note(&mut self, text: &str) {
        if !self.quiet {
            let _ = writeln!(std::io::stderr(), "{text}");
        }
    }
}
