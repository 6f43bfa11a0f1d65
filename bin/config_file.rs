//! `train --config FILE`: a TOML file of `train`'s flags, keyed by their long names
//! (`scenarios = 64`, `env-config = "sys.json"`, `fd-forward = true`, `hidden =
//! [32, 32]`). Its flags go before those typed beside it, which win (the command line
//! parses with `args_override_self`). A finished run writes the flags it ran with
//! into `RUN_DIR/config.toml`, so `train --config RUN_DIR/config.toml --out OTHER`
//! runs it again.

use std::ffi::OsString;
use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::ArgMatches;

/// Flags a config file does not hold: where a run goes and what to do with one there.
const NOT_IN_CONFIG: [&str; 6] = ["config", "out", "resume", "overwrite", "help", "version"];

/// `args` with the flags of `train --config FILE` put right after `train`; the
/// arguments of other commands unchanged.
pub fn expand(args: Vec<OsString>, train: &clap::Command) -> Result<Vec<OsString>> {
    if args.get(1).is_none_or(|a| a != "train") {
        return Ok(args);
    }
    let Some(path) = config_path(&args[2..]) else {
        return Ok(args);
    };
    let flags = flags_of(Path::new(&path), train)?;
    let mut expanded = args[..2].to_vec();
    expanded.extend(flags);
    expanded.extend_from_slice(&args[2..]);
    Ok(expanded)
}

/// The value of `--config` among `args`, if given.
fn config_path(args: &[OsString]) -> Option<OsString> {
    let mut args = args.iter();
    while let Some(arg) = args.next() {
        if arg == "--config" {
            return args.next().cloned();
        }
        if let Some(path) = arg.to_str().and_then(|a| a.strip_prefix("--config=")) {
            return Some(path.into());
        }
    }
    None
}

/// The command-line flags the TOML file at `path` holds.
fn flags_of(path: &Path, train: &clap::Command) -> Result<Vec<OsString>> {
    let shown = path.display();
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read --config {shown}"))?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map_or(1, |s| text[..s.start].lines().count().max(1));
        anyhow::anyhow!(
            "--config {shown} is not TOML (line {line}): {}",
            e.message()
        )
    })?;
    let mut flags = Vec::new();
    for (key, value) in &table {
        let name = key.replace('_', "-");
        let known = train.get_arguments().any(|a| {
            a.get_long() == Some(name.as_str()) && !NOT_IN_CONFIG.contains(&name.as_str())
        });
        if !known {
            bail!(
                "--config {shown}: unknown key `{key}` (not a flag of pegasus train that a config holds)"
            );
        }
        let text = |v: &toml::Value| match v {
            toml::Value::String(s) => Some(s.clone()),
            toml::Value::Integer(i) => Some(i.to_string()),
            toml::Value::Float(f) => Some(f.to_string()),
            _ => None,
        };
        match value {
            toml::Value::Boolean(true) => flags.push(format!("--{name}").into()),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                let items: Option<Vec<String>> = items.iter().map(text).collect();
                let Some(items) = items else {
                    bail!("--config {shown}: `{key}` must list strings or numbers");
                };
                flags.extend([format!("--{name}"), items.join(",")].map(OsString::from));
            }
            other => {
                let Some(value) = text(other) else {
                    bail!(
                        "--config {shown}: `{key}` must be a string, a number, a boolean or a list"
                    );
                };
                flags.extend([format!("--{name}"), value].map(OsString::from));
            }
        }
    }
    Ok(flags)
}

/// Writes the flags `matches` ran `train` with (defaults included) to `path`, as a
/// config file that `--config` reads back.
pub fn write_resolved(path: &Path, train: &clap::Command, matches: &ArgMatches) -> Result<()> {
    let mut table = toml::Table::new();
    // Built, so that every argument knows how many values it takes.
    let mut train = train.clone();
    train.build();
    for arg in train.get_arguments() {
        let (Some(long), id) = (arg.get_long(), arg.get_id().as_str()) else {
            continue;
        };
        if NOT_IN_CONFIG.contains(&long) {
            continue;
        }
        let Some(raw) = matches.get_raw(id) else {
            continue;
        };
        let values: Vec<String> = raw.map(|v| v.to_string_lossy().into_owned()).collect();
        let value = if arg.get_num_args().is_some_and(|n| n.takes_values()) {
            let joined = values.join(",");
            match (joined.parse::<i64>(), joined.parse::<f64>()) {
                (Ok(i), _) if i.to_string() == joined => toml::Value::Integer(i),
                (_, Ok(f)) if f.to_string() == joined => toml::Value::Float(f),
                _ => toml::Value::String(joined),
            }
        } else {
            toml::Value::Boolean(values.iter().any(|v| v == "true"))
        };
        table.insert(long.to_string(), value);
    }
    let text = format!(
        "# The flags this run was trained with: pegasus train --config config.toml --out DIR\n{table}"
    );
    pegasus_session::write_atomically(path, text.as_bytes())
        .with_context(|| format!("cannot write {}", path.display()))
}
