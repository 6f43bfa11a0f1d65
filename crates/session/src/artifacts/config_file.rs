//! `train --config FILE`: a TOML file of a command's flags, keyed by their long names
//! (`scenarios = 64`, `env-config = "sys.json"`, `fd-forward = true`, `hidden =
//! [32, 32]`), read into command-line flags; and the file a finished run writes of the
//! flags it ran with (`RUN_DIR/config.toml`), which reads back to the same run. The
//! command line decides which flags a file may hold and puts them before those typed
//! beside it, which win.

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use crate::process::error::SessionError;

/// Why a config file cannot be read into flags; each names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigFileError {
    /// The file cannot be read.
    #[error("cannot read --config {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML.
    #[error("--config {} is not TOML (line {line}): {message}", path.display())]
    Malformed {
        /// The file.
        path: PathBuf,
        /// Where the parser stopped.
        line: usize,
        /// What it found.
        message: String,
    },
    /// A key that is no flag a config file holds.
    #[error("--config {}: unknown key `{key}` (not a flag of pegasus train that a config holds)", path.display())]
    UnknownKey {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
    },
    /// A value of a kind no flag takes (a table, a date, a list of lists).
    #[error("--config {}: `{key}` must {requirement}", path.display())]
    BadValue {
        /// The file.
        path: PathBuf,
        /// The key.
        key: String,
        /// What it must be.
        requirement: &'static str,
    },
}

/// A flag's value as a run used it.
#[derive(Clone, Debug, PartialEq)]
pub enum FlagValue {
    /// A switch (`--json`), on or off.
    Switch(bool),
    /// The value of a flag that takes one; several are written as one comma list.
    Values(Vec<String>),
}

/// The command-line flags of the TOML file at `path`, whose keys must be among
/// `known` (long flag names; `_` is read as `-`).
pub fn flags_of_file(path: &Path, known: &[&str]) -> Result<Vec<OsString>, ConfigFileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigFileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map_or(1, |s| text[..s.start].lines().count().max(1));
        ConfigFileError::Malformed {
            path: path.to_path_buf(),
            line,
            message: e.message().to_string(),
        }
    })?;
    let bad = |key: &str, requirement| ConfigFileError::BadValue {
        path: path.to_path_buf(),
        key: key.to_string(),
        requirement,
    };
    let scalar = |v: &toml::Value| match v {
        toml::Value::String(s) => Some(s.clone()),
        toml::Value::Integer(i) => Some(i.to_string()),
        toml::Value::Float(f) => Some(f.to_string()),
        _ => None,
    };
    let mut flags = Vec::new();
    for (key, value) in &table {
        let name = key.replace('_', "-");
        if !known.contains(&name.as_str()) {
            return Err(ConfigFileError::UnknownKey {
                path: path.to_path_buf(),
                key: key.clone(),
            });
        }
        let flag = OsString::from(format!("--{name}"));
        match value {
            toml::Value::Boolean(true) => flags.push(flag),
            toml::Value::Boolean(false) => {}
            toml::Value::Array(items) => {
                let items: Option<Vec<String>> = items.iter().map(scalar).collect();
                let items = items.ok_or_else(|| bad(key, "list strings or numbers"))?;
                flags.extend([flag, items.join(",").into()]);
            }
            other => {
                let value = scalar(other)
                    .ok_or_else(|| bad(key, "be a string, a number, a boolean or a list"))?;
                flags.extend([flag, value.into()]);
            }
        }
    }
    Ok(flags)
}

/// Writes `flags` (long name and value) to `path` as a config file that
/// [`flags_of_file`] reads back: integers and floats as TOML numbers where they print
/// back the same, every other value as a string.
pub fn write_config(path: &Path, flags: &[(String, FlagValue)]) -> Result<(), SessionError> {
    let mut table = toml::Table::new();
    for (name, value) in flags {
        let value = match value {
            FlagValue::Switch(on) => toml::Value::Boolean(*on),
            FlagValue::Values(values) => {
                let joined = values.join(",");
                match (joined.parse::<i64>(), joined.parse::<f64>()) {
                    (Ok(i), _) if i.to_string() == joined => toml::Value::Integer(i),
                    (_, Ok(f)) if f.to_string() == joined => toml::Value::Float(f),
                    _ => toml::Value::String(joined),
                }
            }
        };
        table.insert(name.clone(), value);
    }
    let text = format!(
        "# The flags this run was trained with: pegasus train --config config.toml --out DIR\n{table}"
    );
    crate::artifacts::run_dir::write_atomically(path, text.as_bytes())
}

/// The value of `--config` among `args` (`--config FILE` or `--config=FILE`), if given.
pub fn config_path(args: &[OsString]) -> Option<OsString> {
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
