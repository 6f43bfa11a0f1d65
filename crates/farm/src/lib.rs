//! Evaluator backends: where the rollouts of a batch run.
//!
//! - [`InProcess`]: the calling thread, or scoped threads over contiguous slices.
//!
//! Every backend computes payoffs with `Task::payoffs` and reduces them with
//! `Evaluation::from_payoffs`, so all of them give the same f64 for the same batch.

#![deny(missing_docs)]

mod inproc;

pub use inproc::InProcess;
