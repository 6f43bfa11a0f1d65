//! The MPI backend (feature `mpi`): ranks on many hosts, each evaluating its pieces
//! with a local backend (threads, or an iceoryx2 farm on its host).
//!
//! The launch is SPMD: `mpirun -np N pegasus … --backend mpi`. Rank 0 runs the
//! command (the optimizer, the session, every file) and holds [`Ranks`], the
//! evaluator; every other rank runs [`serve_rank`]. Per run the task spec goes out
//! once as bytes; per batch θ goes out by broadcast, and pieces of the scenario tree
//! are dealt on demand: each rank answers with one piece's nodes at a time, so
//! neither rank 0's memory nor the bytes moved grow with K × m, and the reduction
//! ([`pegasus_core::reduction`]) gives the same bits for any number of ranks.
//!
//! A rank that dies makes `mpirun` end the job; one that hangs is found by rank 0
//! within the stall timeout. Either way rank 0 names the rank, cleans up its own
//! farm, and the process ends through [`finish`], which aborts the job rather than
//! wait on a rank that will never answer.

mod pace;
mod rank;
mod root;
mod wire;

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use mpi::topology::{Communicator, SimpleCommunicator};

pub use rank::{BuildLocal, serve_rank};
pub use root::Ranks;

/// What went wrong between the ranks.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum MpiError {
    /// This process was not started by `mpirun`, or MPI failed to start.
    #[error("MPI did not start (run under mpirun -np N)")]
    NoMpi,
    /// The MPI library cannot take calls from two threads in turn.
    #[error("this MPI library does not support MPI_THREAD_SERIALIZED")]
    Threading,
    /// Ranks silent for too long.
    #[error("rank {} was silent for {waited:?} and is taken for lost", list(ranks))]
    Silent {
        /// The ranks.
        ranks: Vec<i32>,
        /// How long.
        waited: Duration,
    },
    /// A rank reported a failure.
    #[error("rank {} failed: {message}", named(*rank))]
    RankFailed {
        /// The rank.
        rank: i32,
        /// Its message.
        message: String,
    },
    /// A rank built another task.
    #[error("rank {} built another task: {detail} (the same pegasus on every host?)", named(*rank))]
    TaskMismatch {
        /// The rank.
        rank: i32,
        /// What differs.
        detail: String,
    },
    /// A message that is not what the protocol says.
    #[error("rank {} sent a malformed message: {detail}", named(*rank))]
    Wire {
        /// The sender.
        rank: i32,
        /// What was wrong.
        detail: String,
    },
    /// Stopped by a signal (`mpirun` sends SIGTERM to every rank when one dies).
    #[error(
        "while waiting for rank {} (mpirun stops every rank when one of them dies, or when it is itself interrupted)",
        list(waiting)
    )]
    Interrupted {
        /// The signal.
        signal: i32,
        /// Ranks that had pieces out.
        waiting: Vec<i32>,
    },
    /// A second MPI backend while one is open.
    #[error("one MPI backend at a time: the ranks serve a single task")]
    AlreadyOpen,
    /// This rank's local backend failed.
    #[error(transparent)]
    Local(#[from] pegasus_core::EvalError),
}

fn list(ranks: &[i32]) -> String {
    match ranks {
        [] => "none".into(),
        _ => ranks
            .iter()
            .map(|&r| named(r))
            .collect::<Vec<_>>()
            .join(", "),
    }
}

/// Each rank's host, from the moment all ranks have said where they run: a message
/// about a rank names its host too, which is what a user of many hosts looks for.
static HOSTS: OnceLock<Vec<String>> = OnceLock::new();

fn know_hosts(hosts: Vec<String>) {
    // One MPI backend per process: the hosts of a second would be the same.
    let _ = HOSTS.set(hosts);
}

/// `rank`, and its host once known: `2 on node-b`.
fn named(rank: i32) -> String {
    let host = HOSTS
        .get()
        .and_then(|hosts| hosts.get(usize::try_from(rank).ok()?));
    match host {
        Some(host) if !host.is_empty() => format!("{rank} on {host}"),
        _ => rank.to_string(),
    }
}

/// The name of this rank's host, as MPI gives it (the hostname).
fn this_host() -> String {
    mpi::environment::processor_name().unwrap_or_else(|_| "an unnamed host".into())
}

/// Set once a rank is lost: the job can then only be aborted, never ended in step.
static POISONED: AtomicBool = AtomicBool::new(false);

fn poison() {
    POISONED.store(true, Ordering::SeqCst);
}

fn poisoned() -> bool {
    POISONED.load(Ordering::SeqCst)
}

/// How long rank 0 waits for the other ranks to take the end of the job.
const EXIT_PATIENCE: Duration = Duration::from_secs(10);

/// The MPI environment of this process, from start to [`finish`].
pub struct World {
    universe: mpi::environment::Universe,
}

impl World {
    /// Starts MPI.
    pub fn start() -> Result<World, MpiError> {
        // Serialized: a rank's heartbeat thread makes MPI calls too, one at a time.
        let (universe, threading) =
            mpi::initialize_with_threading(mpi::Threading::Serialized).ok_or(MpiError::NoMpi)?;
        if threading < mpi::Threading::Serialized {
            return Err(MpiError::Threading);
        }
        Ok(World { universe })
    }

    /// This process's rank.
    pub fn rank(&self) -> i32 {
        self.universe.world().rank()
    }

    /// Ranks in the job.
    pub fn size(&self) -> i32 {
        self.universe.world().size()
    }

    /// Ends MPI for this process with `code`: rank 0 tells the other ranks to
    /// return, then every rank finalizes; after a lost rank the job is aborted with
    /// `code` instead (which ends every rank, here and on other hosts). A rank that a
    /// signal stopped just exits: that is mpirun ending the job (it signals every
    /// rank), so there is no one to tell, and an abort would only add its banner to
    /// the line this rank printed.
    pub fn finish(self, code: i32) -> i32 {
        if pegasus_core::stop_requested().is_some() {
            // MPI_Finalize would wait for ranks that are gone.
            std::mem::forget(self.universe);
            return code;
        }
        let world = SimpleCommunicator::world();
        let abort = || -> ! {
            let _serial = wire::serialized();
            world.abort(code.max(1))
        };
        if poisoned() {
            abort();
        }
        let started = std::time::Instant::now();
        let mut patience = || match started.elapsed() > EXIT_PATIENCE {
            true => Err(MpiError::Silent {
                ranks: Vec::new(),
                waited: EXIT_PATIENCE,
            }),
            false => Ok(()),
        };
        if world.rank() == 0
            && wire::broadcast(&world, Some(&wire::Command::Exit), &mut patience).is_err()
        {
            abort();
        }
        // The ranks reach the barrier once their heartbeats have stopped: rank 0 must
        // not finalize, closing its connections, while one may still be sent to it
        // (its sender's MPI would spin for ever, reconnecting to a rank that is gone).
        if wire::barrier(&world, &mut patience).is_err() {
            abort();
        }
        drop(self.universe);
        code
    }
}
