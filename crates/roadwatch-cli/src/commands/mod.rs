//! One module per subcommand.

mod bench;
mod calibrate;
mod eval;
mod eval_measures;
mod queue;
mod report;
pub mod run;
mod serve;
pub mod store;
mod synth;
mod worker;

use crate::args::{Cli, Command};
use crate::exit::Exit;
use anyhow::Result;

/// Runs the chosen subcommand.
pub fn dispatch(cli: Cli) -> Result<Exit> {
    match cli.command {
        Command::Run(a) => run::command(&a),
        Command::Demo(a) => synth::demo(&a),
        Command::Synth(a) => synth::synth(&a),
        Command::Eval(e) => eval::command(e),
        Command::Report(a) => report::command(&a),
        Command::Bench(a) => bench::command(&a),
        Command::Calibrate(a) => calibrate::command(&a),
        Command::Worker(a) => worker::command(&a),
        Command::Queue(q) => queue::command(&q),
        Command::Serve(a) => serve::command(&a),
        Command::Config => {
            out!(
                "{}",
                crate::config_file::to_toml(&roadwatch::pipeline::PipelineConfig::default())?
            );
            Ok(Exit::Success)
        }
    }
}

/// Starts the global pool of `n` worker threads (`--threads`); an error naming the count where the
/// system cannot create them.
pub fn start_threads(n: usize) -> anyhow::Result<()> {
    use anyhow::Context;
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build_global()
        .with_context(|| format!("cannot start {n} worker threads (--threads)"))
}
