//! The `clearsight` command as users run it: it blocks SIGINT and SIGTERM, then becomes
//! `clearsight-core` (installed beside it) with the same arguments.
//!
//! The core links GDAL, whose shared libraries the dynamic loader maps and relocates for
//! 0.1–0.2 s before any of clearsight's code runs; a signal in that time would end the
//! core by the signal's default action instead of its exit status 130 or 143. This
//! launcher loads only the C library, so its own window is a millisecond; the signals it
//! blocks stay blocked across `exec` and wait, pending, until the core has installed its
//! handler and unblocks them.

use std::os::unix::process::CommandExt;
use std::process::{Command, ExitCode};

use nix::sys::signal::{sigprocmask, SigSet, SigmaskHow, Signal};

fn main() -> ExitCode {
    let mut set = SigSet::empty();
    set.add(Signal::SIGINT);
    set.add(Signal::SIGTERM);
    let _ = sigprocmask(SigmaskHow::SIG_BLOCK, Some(&set), None);
    let core = std::env::current_exe()
        .ok()
        .and_then(|p| p.parent().map(|d| d.join("clearsight-core")));
    let err = match &core {
        Some(core) if core.is_file() => Command::new(core)
            .args(std::env::args_os().skip(1))
            .arg0("clearsight")
            .exec()
            .to_string(),
        _ => "it is not beside this program: `cargo build --release` builds both, `cargo install --path .` installs both".into(),
    };
    // Still here: the core could not be run. Signals act as usual again.
    let _ = sigprocmask(SigmaskHow::SIG_UNBLOCK, Some(&set), None);
    eprintln!(
        "clearsight: error: cannot run {}: {err}",
        core.map_or("clearsight-core".into(), |p| p.display().to_string())
    );
    ExitCode::from(1)
}
