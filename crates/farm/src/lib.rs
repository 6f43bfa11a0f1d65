//! Evaluator backends: where the rollouts of a batch run.
//!
//! - [`InProcess`]: the calling thread, or scoped threads over contiguous slices.
//! - [`Farm`]: worker processes (the same binary, `pegasus worker`), each computing
//!   contiguous slices of the scenarios, with parameters and payoffs passed through
//!   iceoryx2 zero-copy shared memory; crashed or hung workers are replaced and their
//!   slices re-run. [`serve`] is the worker's side.
//!
//! Every backend computes payoffs with `Task::payoffs` and reduces them with
//! `Evaluation::from_payoffs` in scenario order, so all of them give the same f64 for
//! the same batch, whatever the worker count, the slicing or the failures.

#![deny(missing_docs)]

mod coordinator;
mod error;
mod inproc;
pub mod protocol;
mod run_space;
mod services;
mod worker;

pub use coordinator::{Farm, FarmOptions};
pub use error::FarmError;
pub use inproc::InProcess;
pub use worker::{WorkerOptions, serve};
