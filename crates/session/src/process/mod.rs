//! How a command runs as a process: its errors and exit status, signals, output
//! for people, and under `mpirun` its rank.

pub(crate) mod error;
pub(crate) mod exit;
pub(crate) mod human;
pub(crate) mod launch;
pub(crate) mod stop_signals;
