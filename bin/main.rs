//! `pegasus`: parses the command line and dispatches; the work happens in the crates.

mod args;
mod commands;
mod config;

use std::process::ExitCode;

use args::{Cli, Command, SimCommand};

fn main() -> ExitCode {
    // Negative numbers are values: `--seed -1` is refused as a seed, not as a flag.
    let command = <Cli as clap::CommandFactory>::command()
        .mut_subcommands(|c| c.allow_negative_numbers(true))
        // A flag beside `--config` overrides the file's, which go first.
        .mut_subcommand("train", |c| c.args_override_self(true));
    let train = command
        .find_subcommand("train")
        .cloned()
        .unwrap_or_default();
    let args = match pegasus_cli::expand(std::env::args_os().collect(), &train) {
        Ok(args) => args,
        Err(err) => {
            eprintln!("error: {}", pegasus_session::one_line(&err));
            return ExitCode::from(2);
        }
    };
    let matches = command.try_get_matches_from(args);
    let train_matches = matches
        .as_ref()
        .ok()
        .and_then(|m| m.subcommand_matches("train").cloned());
    let parsed = matches.and_then(|m| <Cli as clap::FromArgMatches>::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(err) if !err.use_stderr() => {
            // --help and --version.
            let _ = err.print();
            return ExitCode::SUCCESS;
        }
        Err(err) => {
            // Under mpirun every rank parses the same line: rank 0 speaks for all.
            if pegasus_session::launched_rank().is_none_or(|(rank, _)| rank == 0) {
                eprintln!(
                    "{}",
                    pegasus_cli::error_line(&err, &<Cli as clap::CommandFactory>::command())
                );
            }
            return ExitCode::from(2);
        }
    };
    let command = &cli.command;
    let cleans_up = matches!(
        command,
        Command::Train(_) | Command::Compare(_) | Command::Bench(_)
    );
    ExitCode::from(pegasus_session::run_command(
        command.backend(),
        cleans_up,
        || config::mpi_backend(command),
        || {
            // A run records the flags it ran with, to be run again.
            let train_flags = (train_matches.as_ref())
                .map(|matches| pegasus_cli::resolved(&train, matches))
                .unwrap_or_default();
            dispatch(command, train_flags)
        },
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
