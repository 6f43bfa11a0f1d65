//! What can go wrong in the farm, each naming the worker or resource involved.

/// A farm failure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FarmError {
    /// An iceoryx2 call failed.
    #[error("iceoryx2: cannot {action}: {detail}")]
    Ipc {
        /// What was being done.
        action: String,
        /// iceoryx2's description.
        detail: String,
    },
    /// A file of the run's namespace could not be created or removed.
    #[error("{action} {path}: {source}")]
    Files {
        /// What was being done.
        action: &'static str,
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The temporary directory, where runs keep their iceoryx2 files, is missing.
    #[error("the temporary directory {path} (TMPDIR) does not exist")]
    NoTempDir {
        /// The directory.
        path: String,
    },
    /// A worker process could not be started.
    #[error("cannot start worker {slot} ({program}): {source}")]
    Spawn {
        /// The worker slot.
        slot: u32,
        /// The program run.
        program: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A worker speaks another protocol version.
    #[error(
        "worker {slot} speaks farm protocol {theirs} but this coordinator speaks {ours}: \
         run coordinator and workers from the same build"
    )]
    VersionMismatch {
        /// The worker slot.
        slot: u32,
        /// The worker's version.
        theirs: u32,
        /// The coordinator's version.
        ours: u32,
    },
    /// A worker built a different task than the coordinator.
    #[error("worker {slot} built a different task: {detail}")]
    TaskMismatch {
        /// The worker slot.
        slot: u32,
        /// What differs.
        detail: String,
    },
    /// A worker reported an error.
    #[error("worker {slot}: {message}")]
    Worker {
        /// The worker slot.
        slot: u32,
        /// Its message.
        message: String,
    },
    /// Workers kept failing.
    #[error("{failures} worker failures in this run (the last: {last}); giving up")]
    TooManyFailures {
        /// Failures so far.
        failures: usize,
        /// The last one, described.
        last: String,
    },
    /// The task spec does not describe a task that can be built.
    #[error(transparent)]
    Task(#[from] pegasus_envs::EnvError),
    /// The batch does not fit the protocol's limits.
    #[error("{0}")]
    Limits(String),
    /// A worker's command line lacks an option the coordinator passes, or holds a
    /// bad value.
    #[error("worker arguments: {0}")]
    WorkerArguments(String),
    /// A signal asked the process to stop (the farm stops its workers as it goes).
    #[error("stopped by signal {0}")]
    Interrupted(i32),
    /// The coordinator went away (worker side).
    #[error("the coordinator is gone")]
    CoordinatorGone,
}

impl FarmError {
    /// An iceoryx2 failure while doing `action`.
    pub(crate) fn ipc(action: impl Into<String>, detail: impl std::fmt::Debug) -> FarmError {
        FarmError::Ipc {
            action: action.into(),
            detail: format!("{detail:?}"),
        }
    }
}
