//! The process's command line, parsed as the `pegasus` binary declares it: with
//! `train --config FILE` expanded, negative numbers taken as values, and one error
//! line (from rank 0 alone under `mpirun`).

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches};
use pegasus_session::FlagValue;

/// A parsed command line, and the flags `train` resolved (defaults included), which
/// a run records to be run again.
pub struct Parsed<C> {
    /// The command line.
    pub cli: C,
    /// `train`'s flags by long name (empty for other commands).
    pub train_flags: Vec<(String, FlagValue)>,
}

/// Parses the process's arguments as `C`. What does not parse has been dealt with
/// when this returns `Err`: `--help` and `--version` printed (exit 0), or an error
/// line (exit 2).
pub fn parse<C: CommandFactory + FromArgMatches>() -> Result<Parsed<C>, ExitCode> {
    // Negative numbers are values: `--seed -1` is refused as a seed, not as a flag.
    let command = C::command()
        .mut_subcommands(|c| c.allow_negative_numbers(true))
        // A flag beside `--config` overrides the file's, which go first.
        .mut_subcommand("train", |c| c.args_override_self(true));
    let train = command
        .find_subcommand("train")
        .cloned()
        .unwrap_or_default();
    let args = crate::expand(std::env::args_os().collect(), &train).map_err(|err| {
        eprintln!("error: {}", pegasus_session::one_line(&err));
        ExitCode::from(2)
    })?;
    let matches = command.try_get_matches_from(args);
    let train_flags = (matches.as_ref().ok())
        .and_then(|m| m.subcommand_matches("train"))
        .map(|m| crate::resolved(&train, m))
        .unwrap_or_default();
    match matches.and_then(|m| C::from_arg_matches(&m)) {
        Ok(cli) => Ok(Parsed { cli, train_flags }),
        Err(err) if !err.use_stderr() => {
            // --help and --version.
            let _ = err.print();
            Err(ExitCode::SUCCESS)
        }
        Err(err) => {
            // Under mpirun every rank parses the same line: rank 0 speaks for all.
            if pegasus_session::launched_rank().is_none_or(|(rank, _)| rank == 0) {
                eprintln!("{}", crate::error_line(&err, &C::command()));
            }
            Err(ExitCode::from(2))
        }
    }
}
