//! The `clearsight` command: parses arguments and dispatches to one module per subcommand.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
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

#[path = "cli/mod.rs"]
mod clearsight_cli;
