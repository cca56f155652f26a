//! The `clearsight` command: parses arguments and dispatches to one module per subcommand.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    remove_partial_files_on_signal();
    let cli = clearsight_cli::Cli::parse();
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
            eprintln!("clearsight: interrupted; no output was changed");
            signal_hook::low_level::exit(128 + sig);
        }
    });
}

#[path = "cli/mod.rs"]
mod clearsight_cli;
