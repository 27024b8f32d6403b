//! The `roadwatch` command: arguments -> config -> pipeline -> sinks.

mod args;
mod commands;
mod config_file;
mod exit;
mod summary;

use clap::Parser;
use std::process::ExitCode;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    match commands::dispatch(cli) {
        Ok(code) => code.into(),
        Err(err) => {
            let code = exit::code_of(&err);
            if !exit::is_broken_pipe(&err) {
                eprintln!("roadwatch: error: {err:#}");
            }
            code.into()
        }
    }
}
