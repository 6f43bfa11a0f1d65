//! What can go wrong in a session, each naming the input, file or flag involved.

use std::path::{Path, PathBuf};

use pegasus_core::{EvalError, Fault};

use crate::artifacts::checkpoint::CheckpointError;

/// A session failure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// A file could not be read, written or created.
    #[error("cannot {action} {}: {source}", path.display())]
    Io {
        /// What was being done (`read`, `write`, `create`).
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A file the user named could not be read.
    #[error("cannot read {what} {}: {source}", path.display())]
    Read {
        /// What the file should hold (`policy file`, `environment config`).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A JSON file is malformed.
    #[error("{what} {} is malformed: {source}", path.display())]
    Malformed {
        /// What the file should hold (`policy file`, `environment config`).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// serde's description, naming the field and position.
        source: serde_json::Error,
    },
    /// A line of input that cannot be used.
    #[error("stdin line {number}{problem}")]
    Line {
        /// Its number, from 1.
        number: usize,
        /// What is wrong with it, from `: …` or ` is …`.
        problem: String,
    },
    /// A setting outside its range.
    #[error("{setting} {problem}")]
    Setting {
        /// The setting, as the command line spells it (`--step`).
        setting: &'static str,
        /// What is wrong with it.
        problem: String,
    },
    /// A policy file that does not fit the task.
    #[error("policy file {}: {problem}", path.display())]
    Policy {
        /// The file.
        path: PathBuf,
        /// What does not fit.
        problem: String,
    },
    /// The environment of a user's config could not be built.
    #[error("{source_name}: {source}")]
    EnvConfig {
        /// Where the config came from (`--env-config FILE`, `--env ID`).
        source_name: String,
        /// Why.
        source: pegasus_envs::EnvError,
    },
    /// The environment, its config or the task could not be built.
    #[error(transparent)]
    Env(#[from] pegasus_envs::EnvError),
    /// The interpreter of Python workers could not describe a gym environment.
    #[error("--python {}: {problem}", python.display())]
    Python {
        /// The interpreter.
        python: std::path::PathBuf,
        /// What went wrong.
        problem: String,
    },
    /// The farm could not start.
    #[error("cannot start the farm: {0}")]
    Farm(#[from] pegasus_farm::FarmError),
    /// A batch could not be evaluated.
    #[error(transparent)]
    Eval(#[from] EvalError),
    /// A policy's objective is undefined.
    #[error("{0}: the objective is undefined")]
    Undefined(Fault),
    /// Every candidate of the run had a non-finite payoff.
    #[error("every candidate had a non-finite payoff (first: {0})")]
    AllFaulted(Fault),
    /// The budget does not cover one batch.
    #[error("--budget {budget} is smaller than the optimizer's first batch")]
    BudgetTooSmall {
        /// The budget.
        budget: usize,
    },
    /// The same θ gave two objectives: a defect, not a user error.
    #[error("internal error: the objective is not deterministic ({first} then {second})")]
    NotDeterministic {
        /// The first value.
        first: f64,
        /// The second.
        second: f64,
    },
    /// A size that does not fit in memory.
    #[error(
        "{what} needs {needed} of memory, more than half of the {available} available: use fewer scenarios or candidates"
    )]
    TooLarge {
        /// What was sized (`--scenarios 100000000 × 16 candidates`).
        what: String,
        /// The bytes it needs, in GiB.
        needed: String,
        /// The bytes available, in GiB.
        available: String,
    },
    /// SIGINT or SIGTERM stopped the run (after its last checkpoint).
    #[error("stopped by {} (the run directory holds the last checkpoint)", signal_name(*.0))]
    Interrupted(i32),
    /// SIGINT or SIGTERM stopped the run in the middle of a batch that other MPI
    /// ranks were computing (after its last checkpoint).
    #[error("stopped by {} (the run directory holds the last checkpoint) {waiting}", signal_name(*signal))]
    InterruptedWaiting {
        /// The signal.
        signal: i32,
        /// Which ranks the batch was waiting for.
        waiting: String,
    },
    /// A checkpoint could not be used.
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    /// A plot could not be drawn.
    #[error("cannot draw {}: {source}", path.display())]
    Plot {
        /// The file it was for.
        path: PathBuf,
        /// Why.
        source: pegasus_report::PlotError,
    },
    /// A directory that holds no finished run.
    #[error("{} holds no finished run: {problem}", dir.display())]
    NotARun {
        /// The directory.
        dir: PathBuf,
        /// What is missing or wrong.
        problem: String,
    },
}

impl SessionError {
    /// An I/O failure on `path`.
    pub(crate) fn io(
        action: &'static str,
        path: &Path,
    ) -> impl FnOnce(std::io::Error) -> SessionError {
        let path = path.to_path_buf();
        move |source| SessionError::Io {
            action,
            path,
            source,
        }
    }

    /// A setting outside its range.
    pub(crate) fn setting(setting: &'static str, problem: impl Into<String>) -> SessionError {
        SessionError::Setting {
            setting,
            problem: problem.into(),
        }
    }
}

/// `value` if it is a positive finite number, else an error naming `setting`.
pub(crate) fn positive(setting: &'static str, value: f64) -> Result<f64, SessionError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(SessionError::setting(
            setting,
            format!("must be a positive number, not {value}"),
        ))
    }
}

/// `SIGINT`, `SIGTERM`, or the number.
pub fn signal_name(signal: i32) -> String {
    match signal {
        libc::SIGINT => "SIGINT".into(),
        libc::SIGTERM => "SIGTERM".into(),
        other => format!("signal {other}"),
    }
}
