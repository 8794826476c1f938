//! The `predator` binary: parse the command line, run it, map failure to an exit code.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    match predator::run(predator::cli::Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("predator: error: {}", predator::cli::error_text(&e));
            ExitCode::FAILURE
        }
    }
}
