//! End-to-end tests of the `pegasus` binary, one module per thing they protect.

mod common;

mod artifacts;
mod checkpoints;
mod cli_errors;
#[cfg(feature = "mpi")]
mod cluster;
mod config_files;
mod conformance;
mod determinism;
mod documentation;
mod envs_and_bench;
mod farm;
mod first_contact;
mod gym_workers;
mod gymnasium_fixtures;
mod hostile_input;
mod lanes;
mod lqg_theory;
#[cfg(feature = "mpi")]
mod mpi_faults;
mod noise_memory;
mod optimizers;
mod progress;
mod reference_fixtures;
mod signals;
#[cfg(feature = "mpi")]
mod slurm;
mod trained;
mod training;
