//! `pegasus`: parses the command line and dispatches; the work happens in the crates.

mod args;
mod bench;
mod compare;
mod envs;
mod eval;
mod landscape;
mod lqg;
mod setup;
mod sim;
mod train;
mod training;
mod worker;

use std::process::ExitCode;

use clap::Parser;

use args::{Cli, Command, SimCommand};

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) if !err.use_stderr() => {
            // --help and --version.
            let _ = err.print();
            return ExitCode::SUCCESS;
        }
        Err(err) => {
            // clap's first line names the flag and the value; the usage lines follow.
            let rendered = err.render().to_string();
            let first = rendered.lines().next().unwrap_or("error: bad arguments");
            eprintln!("{first}");
            return ExitCode::from(2);
        }
    };
    let result = match &cli.command {
        Command::Envs { json } => envs::list(*json),
        Command::Sim(SimCommand::Step { env }) => sim::step(env),
        Command::Eval(args) => eval::eval(args),
        Command::Train(args) => train::train(args),
        Command::Compare(args) => compare::compare(args),
        Command::Landscape(args) => landscape::landscape(args),
        Command::Worker(args) => worker::worker(args),
        Command::Bench(args) => bench::bench(args),
        Command::LqgOptimum(args) => lqg::optimum(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}");
            ExitCode::FAILURE
        }
    }
}

/// A reader that stopped reading (`pegasus ... | head`) is not an error.
fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
