//! Evaluator backends: where the rollouts of a batch run.
//!
//! - [`InProcess`]: the calling thread, or scoped threads taking pieces on demand.
//! - [`Farm`]: worker processes (the same binary, `pegasus worker`) taking pieces on
//!   demand, with parameters and partial results passed through iceoryx2 zero-copy
//!   shared memory; crashed or hung workers are replaced and their pieces re-run.
//!   [`serve`] is the worker's side.
//! - `mpi::Ranks` (feature `mpi`): MPI ranks on many hosts, each with one of the
//!   above as its local backend.
//!
//! Every backend computes payoffs with `Task::payoffs`, reduces each piece of the
//! scenarios to its node of the fixed tree of `pegasus_core::reduction` and merges
//! the nodes, so all of them give the same f64 for the same batch, whatever the
//! worker count, the scheduling or the failures.

#![deny(missing_docs)]

mod coordinator;
mod error;
mod inproc;
#[cfg(feature = "mpi")]
pub mod mpi;
pub mod protocol;
mod run_space;
mod services;
mod worker;

pub use coordinator::{Farm, FarmOptions, TaskBuilder};
pub use error::FarmError;
pub use inproc::InProcess;
pub use worker::{WorkerOptions, serve};
