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
    let result = match &cli.command {
        Command::Envs { json } => commands::envs(*json),
        Command::Sim(SimCommand::Step { env }) => commands::sim_step(env),
        Command::Eval(args) => commands::eval(args),
        Command::Train(args) => commands::train(args),
        Command::Compare(args) => commands::compare(args),
        Command::Landscape(args) => commands::landscape(args),
        Command::Worker(args) => commands::worker(args),
        Command::Bench(args) => commands::bench(args),
        Command::LqgOptimum(args) => commands::lqg_optimum(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) if is_broken_pipe(&err) => ExitCode::SUCCESS,
        Err(_) if pegasus_core::stop_requested().is_some() => {
            let signal = pegasus_core::stop_requested().unwrap_or(libc::SIGINT);
            let name = pegasus_session::signal_name(signal);
            eprintln!("error: stopped by {name}; what was written so far is kept");
            ExitCode::from((128 + signal) as u8)
        }
        Err(err) => {
            eprintln!("error: {}", one_line(&err));
            ExitCode::FAILURE
        }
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
    let quoted = |values: Vec<String>| {
        let values: Vec<String> = values.into_iter().map(|v| format!("'{v}'")).collect();
        values.join(", ")
    };
    if err.kind() == ErrorKind::MissingRequiredArgument {
        // "Usage: pegasus train --env <ID> …": the words before the first flag.
        let usage = err
            .get(ContextKind::Usage)
            .map(|u| u.to_string())
            .unwrap_or_default();
        let command: Vec<&str> = usage
            .split_whitespace()
            .skip_while(|w| *w != "pegasus")
            .skip(1)
            .take_while(|w| !w.starts_with(['-', '<', '[']))
            .collect();
        let mut missing = strings(ContextKind::InvalidArg);
        let last = missing.pop().unwrap_or_default();
        let list = match missing.is_empty() {
            true => last,
            false => format!("{} and {last}", missing.join(", ")),
        };
        return format!("error: {} needs {list}", command.join(" "));
    }
    let rendered = err.render().to_string();
    let mut line = rendered
        .lines()
        .next()
        .unwrap_or("error: bad arguments")
        .to_string();
    let suggested = [
        ContextKind::SuggestedArg,
        ContextKind::SuggestedSubcommand,
        ContextKind::SuggestedValue,
    ]
    .into_iter()
    .flat_map(strings)
    .collect::<Vec<_>>();
    if !suggested.is_empty() {
        line.push_str(&format!("; did you mean {}?", quoted(suggested)));
    } else if !line.contains("possible values") {
        let valid = strings(ContextKind::ValidValue);
        if !valid.is_empty() {
            line.push_str(&format!("; possible values: {}", valid.join(", ")));
        }
    }
    line
}

/// The error and its causes on one line, leaving out a cause whose text the line
/// already holds (library errors often carry their source's text).
fn one_line(err: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
    }
    line
}

/// A reader that stopped reading (`pegasus ... | head`) is not an error.
fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}
