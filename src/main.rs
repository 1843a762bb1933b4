//! The `spall` binary: parse the command line, run it, report failure on stderr with a non-zero exit.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = spall::cli::Cli::parse();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match spall::cli::run(cli, &mut out) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("spall: error: {err:#}");
            ExitCode::FAILURE
        }
    }
}
