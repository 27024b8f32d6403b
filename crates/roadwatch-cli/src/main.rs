//! The `roadwatch` command: arguments -> config -> pipeline -> sinks.

/// `println!` that returns an error (a closed pipe, say) from the enclosing function instead of
/// panicking: `roadwatch eval ... | head` must end quietly.
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout(), $($t)*)?;
    }};
}

/// `print!` counterpart of [`outln!`].
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout(), $($t)*)?;
    }};
}

/// `eprintln!` that never panics: a closed stderr (`roadwatch run ... 2>&1 | head -0`) loses the
/// message, not the run (`eprintln!` panics when the write fails).
macro_rules! errln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stderr(), $($t)*);
    }};
}

mod args;
mod commands;
mod config_file;
mod exit;
mod files;
mod input_path;
mod run_state;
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
                errln!("roadwatch: error: {}", exit::message(&err));
            }
            code.into()
        }
    }
}
