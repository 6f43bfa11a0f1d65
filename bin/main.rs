//! `pegasus`: parses the command line and dispatches; the work happens in the crates.

mod args;
mod commands;
mod config;
mod config_file;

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
    let args = match config_file::expand(std::env::args_os().collect(), &train) {
        Ok(args) => args,
        Err(err) => {
            eprintln!("error: {}", pegasus_session::one_line(err.as_ref()));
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
                eprintln!("{}", clap_line(&err));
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
                .map(|matches| config_file::resolved(&train, matches))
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

/// clap's error as one line that says it all: every missing flag by name, and the
/// suggestion or the valid values that clap would print on later lines.
fn clap_line(err: &clap::Error) -> String {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    let strings = |kind| match err.get(kind) {
        Some(ContextValue::Strings(values)) => values.clone(),
        Some(ContextValue::String(value)) => vec![value.clone()],
        _ => Vec::new(),
    };
    let rendered = err.render().to_string();
    let first = rendered.lines().next().unwrap_or("error: bad arguments");
    // "Usage: pegasus train --env <ID> …": the command's words, before the first flag.
    let usage = rendered.lines().find(|l| l.starts_with("Usage:"));
    let words: Vec<&str> = (usage.unwrap_or("").split_whitespace().skip(2))
        .take_while(|w| !w.starts_with(['-', '<', '[']))
        .collect();
    match err.kind() {
        ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand | ErrorKind::MissingSubcommand => {
            // `pegasus` or `pegasus sim` alone: name the commands there are.
            let root = <Cli as clap::CommandFactory>::command();
            let command =
                (words.iter()).fold(root, |c, w| c.find_subcommand(w).cloned().unwrap_or(c));
            let names: Vec<&str> = (command.get_subcommands())
                .filter(|c| !c.is_hide_set())
                .map(|c| c.get_name())
                .collect();
            let name = std::iter::once("pegasus").chain(words.iter().copied());
            let name = name.collect::<Vec<_>>().join(" ");
            let names = names.join(", ");
            format!("error: {name} needs a command: {names} (see {name} --help)")
        }
        ErrorKind::MissingRequiredArgument => {
            let missing = match strings(ContextKind::InvalidArg).split_last() {
                Some((last, [])) => last.clone(),
                Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
                None => String::new(),
            };
            format!("error: {} needs {missing}", words.join(" "))
        }
        _ => {
            let suggested: Vec<String> = [
                ContextKind::SuggestedArg,
                ContextKind::SuggestedSubcommand,
                ContextKind::SuggestedValue,
            ]
            .into_iter()
            .flat_map(strings)
            .map(|v| format!("'{v}'"))
            .collect();
            let valid = strings(ContextKind::ValidValue);
            if !suggested.is_empty() {
                format!("{first}; did you mean {}?", suggested.join(", "))
            } else if valid.is_empty() || first.contains("possible values") {
                first.to_string()
            } else {
                format!("{first}; possible values: {}", valid.join(", "))
            }
        }
    }
}
