//! `pegasus`: parses the command line and dispatches; the work happens in the crates.

mod args;
mod commands;
mod config;

use std::process::ExitCode;

use args::{Cli, Command, SimCommand};

fn main() -> ExitCode {
    let parsed = match pegasus_cli::parse::<Cli>() {
        Ok(parsed) => parsed,
        Err(code) => return code,
    };
    let pegasus_cli::Parsed { cli, train_flags } = parsed;
    let command = &cli.command;
    let cleans_up = matches!(
        command,
        Command::Train(_) | Command::Compare(_) | Command::Bench(_)
    );
    ExitCode::from(pegasus_session::run_command(
        command.backend(),
        cleans_up,
        || config::mpi_backend(command),
        // A run records the flags it ran with, to be run again.
        || dispatch(command, train_flags),
    ))
}

fn dispatch(
    command: &Command,
    train_flags: Vec<(String, pegasus_session::FlagValue)>,
) -> anyhow::Result<()> {
    match command {
        Command::Envs { json } => commands::envs(*json),
        Command::Sim(SimCommand::Step { env }) => commands::sim_step(env),
        Command::Eval(args) => commands::eval(args),
        Command::Train(args) => commands::train(args, train_flags),
        Command::Compare(args) => commands::compare(args),
        Command::Landscape(args) => commands::landscape(args),
        Command::Worker(args) => commands::worker(args),
        Command::Bench(args) => commands::bench(args),
        Command::LqgOptimum(args) => commands::lqg_optimum(args),
        Command::Plot(args) => commands::plot(args),
    }
}
