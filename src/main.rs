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
            ExitCode::from(1)
        }
    }
}

/// On SIGINT or SIGTERM: delete every temporary output (earlier outputs stay as they
/// were) and exit with 128 + the signal's number (130, 143), as shells do.
fn remove_partial_files_on_signal() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM]) else {
        return;
    };
    std::thread::spawn(move || {
        if let Some(sig) = signals.forever().next() {
            clearsight::io::atomic::remove_pending_files();
            eprintln!("clearsight: interrupted; no output was changed");
            std::process::exit(128 + sig);
        }
    });
}

#[path = "cli/mod.rs"]
mod clearsight_cli;
