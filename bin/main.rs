//! `pegasus`: parses the command line and dispatches; the work happens in the crates.

mod args;
mod commands;
mod config;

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
            eprintln!("{}", clap_line(&err));
            return ExitCode::from(2);
        }
    };
    if !matches!(cli.command, Command::Worker(_)) {
        pegasus_session::stop_on_signals();
    }
    pegasus_session::report_panics_in_one_line();
    match std::panic::catch_unwind(|| dispatch(&cli.command)) {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(err)) => pegasus_session::exit_for(err.as_ref()),
        Err(_) => ExitCode::FAILURE,
    }
}

fn dispatch(command: &Command) -> anyhow::Result<()> {
    match command {
        Command::Envs { json } => commands::envs(*json),
        Command::Sim(SimCommand::Step { env }) => commands::sim_step(env),
        Command::Eval(args) => commands::eval(args),
        Command::Train(args) => commands::train(args),
        Command::Compare(args) => commands::compare(args),
        Command::Landscape(args) => commands::landscape(args),
        Command::Worker(args) => commands::worker(args),
        Command::Bench(args) => commands::bench(args),
        Command::LqgOptimum(args) => commands::lqg_optimum(args),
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
    if err.kind() == ErrorKind::MissingRequiredArgument {
        // "Usage: pegasus train --env <ID> …": the words before the first flag.
        let usage = rendered
            .lines()
            .find(|l| l.starts_with("Usage:"))
            .unwrap_or("");
        let words = usage.split_whitespace().skip(2);
        let command: Vec<&str> = words
            .take_while(|w| !w.starts_with(['-', '<', '[']))
            .collect();
        let mut missing = strings(ContextKind::InvalidArg);
        let last = missing.pop().unwrap_or_default();
        let all = [missing.join(", "), last]
            .map(|s| s)
            .into_iter()
            .filter(|s| !s.is_empty());
        return format!(
            "error: {} needs {}",
            command.join(" "),
            all.collect::<Vec<_>>().join(" and ")
        );
    }
    let suggested = [
        ContextKind::SuggestedArg,
        ContextKind::SuggestedSubcommand,
        ContextKind::SuggestedValue,
    ];
    let suggested: Vec<String> = suggested
        .into_iter()
        .flat_map(strings)
        .map(|v| format!("'{v}'"))
        .collect();
    let valid = strings(ContextKind::ValidValue);
    match (
        suggested.is_empty(),
        valid.is_empty() || first.contains("possible values"),
    ) {
        (false, _) => format!("{first}; did you mean {}?", suggested.join(", ")),
        (true, false) => format!("{first}; possible values: {}", valid.join(", ")),
        (true, true) => first.to_string(),
    }
}
