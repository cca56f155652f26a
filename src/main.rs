//! `clearsight-core`, the program behind the `clearsight` launcher (src/launcher.rs):
//! parses arguments and dispatches to one module per subcommand.

use std::process::ExitCode;

fn main() -> ExitCode {
    remove_partial_files_on_signal();
    // The `clearsight` launcher blocked SIGINT and SIGTERM before this program was
    // loaded (src/launcher.rs); with the handler installed they can arrive. One that
    // came meanwhile is delivered now.
    let mut set = nix::sys::signal::SigSet::empty();
    set.add(nix::sys::signal::Signal::SIGINT);
    set.add(nix::sys::signal::Signal::SIGTERM);
    let _ =
        nix::sys::signal::sigprocmask(nix::sys::signal::SigmaskHow::SIG_UNBLOCK, Some(&set), None);
    let cli = clearsight_cli::parse();
    clearsight::io::init_gdal();
    match clearsight_cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("clearsight: error: {e:#}");
            // A batch's exit status is the number of its sites that failed.
            match e.downcast_ref::<clearsight_cli::batch::SitesFailed>() {
                Some(f) => ExitCode::from(f.failed.clamp(1, 125) as u8),
                None => ExitCode::from(1),
            }
        }
    }
}

/// On SIGINT or SIGTERM: delete every temporary output (earlier outputs stay as they
/// were) and exit with 128 + the signal's number (130, 143), as shells do.
///
/// The exit is `_exit`, not `std::process::exit`: the latter runs the C library's
/// `atexit` handlers and static destructors (GDAL's among them) while worker threads may
/// still be inside GDAL, which can crash the process so that it dies of a signal
/// instead of exiting with 130/143. Nothing needs flushing: the outputs are removed and
/// stderr is unbuffered.
fn remove_partial_files_on_signal() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            clearsight::io::atomic::remove_pending_files();
            // Not eprintln!: it panics when stderr is a closed pipe (a terminal or a
            // parent that died with the signal), and this thread must reach the exit.
            use std::io::Write as _;
            let _ = writeln!(
                std::io::stderr(),
                "clearsight: interrupted; no output was changed"
            );
            signal_hook::low_level::exit(128 + sig);
        }
    });
}

#[path = "cli/mod.rs"]
mod clearsight_cli;
