//! `train --config FILE` on the command line: the file's flags (read by
//! `pegasus_session::flags_of_file`) go right after `train`, before those typed beside
//! it, which win (`train` parses with `args_override_self`); a run's flags,
//! defaults included, go to `RUN_DIR/config.toml` (written by the session).

use std::ffi::OsString;
use std::path::Path;

use clap::ArgMatches;
use pegasus_session::{ConfigFileError, FlagValue};

/// Flags a config file does not hold: where a run goes and what to do with one there.
const NOT_IN_CONFIG: [&str; 6] = ["config", "out", "resume", "overwrite", "help", "version"];

/// Flags a config file may hold but a run's `config.toml` leaves out: how this
/// invocation shows itself, not what the run is.
const NOT_WRITTEN: [&str; 3] = ["progress", "quiet", "json"];

/// `args` with the flags of `train --config FILE` put right after `train`; the
/// arguments of other commands unchanged.
pub fn expand(
    args: Vec<OsString>,
    train: &clap::Command,
) -> Result<Vec<OsString>, ConfigFileError> {
    if args.get(1).is_none_or(|a| a != "train") {
        return Ok(args);
    }
    let Some(path) = pegasus_session::config_path(&args[2..]) else {
        return Ok(args);
    };
    let known: Vec<&str> = (train.get_arguments())
        .filter_map(|a| a.get_long())
        .filter(|long| !NOT_IN_CONFIG.contains(long))
        .collect();
    let flags = pegasus_session::flags_of_file(Path::new(&path), &known)?;
    Ok([&args[..2], &flags, &args[2..]].concat())
}

/// The flags `matches` gave `train`, defaults included, by long name.
pub fn resolved(train: &clap::Command, matches: &ArgMatches) -> Vec<(String, FlagValue)> {
    // Built, so that every argument knows how many values it takes.
    let mut train = train.clone();
    train.build();
    (train.get_arguments())
        .filter_map(|arg| {
            let long = (arg.get_long())
                .filter(|l| !NOT_IN_CONFIG.contains(l) && !NOT_WRITTEN.contains(l))?;
            let raw = matches.get_raw(arg.get_id().as_str())?;
            let values: Vec<String> = raw.map(|v| v.to_string_lossy().into_owned()).collect();
            let value = if arg.get_num_args().is_some_and(|n| n.takes_values()) {
                FlagValue::Values(values)
            } else {
                FlagValue::Switch(values.iter().any(|v| v == "true"))
            };
            Some((long.to_string(), value))
        })
        .collect()
}
