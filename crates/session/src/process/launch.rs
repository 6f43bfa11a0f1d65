//! How a command runs: its signal handling, its exit status, and under `mpirun`
//! rank 0 running it while every other rank serves rank 0.

use crate::backends::builder::BackendSpec;

/// Runs `command` as one rank of an MPI job (`--backend mpi`) and returns the exit
/// code: rank 0 runs the command and then ends the job; every other rank evaluates
/// the pieces rank 0 deals it with local backends of `backend.local`, and prints
/// its own errors, prefixed by its rank.
#[cfg(feature = "mpi")]
pub fn run_as_rank(backend: &BackendSpec, command: impl FnOnce() -> u8) -> u8 {
    use pegasus_farm::mpi::{World, serve_rank};
    let world = match World::start() {
        Ok(world) => world,
        Err(e) => {
            crate::process::human::tell_user(format_args!("error: {e}"));
            return 1;
        }
    };
    let rank = world.rank();
    if rank == 0 {
        let code = command();
        return world.finish(i32::from(code)).clamp(0, 255) as u8;
    }
    let code = match backend.local_spec() {
        Err(e) => {
            eprintln!("error: rank {rank}: {e}");
            1
        }
        Ok(local) => {
            let mut build = |spec: &pegasus_core::TaskSpec| {
                crate::backends::builder::build_evaluator(spec, &local)
                    .map_err(|e| crate::process::exit::one_line(&e))
            };
            match serve_rank(&mut build) {
                Ok(()) => 0,
                // mpirun ends the job; rank 0 says why.
                Err(pegasus_farm::mpi::MpiError::Interrupted { signal, .. }) => 128 + signal,
                Err(e) => {
                    eprintln!("error: rank {rank}: {}", crate::process::exit::one_line(&e));
                    1
                }
            }
        }
    };
    world.finish(code).clamp(0, 255) as u8
}

/// Without MPI built in, the command runs alone; building its `mpi` backend then
/// says how to get one.
#[cfg(not(feature = "mpi"))]
pub fn run_as_rank(_backend: &BackendSpec, command: impl FnOnce() -> u8) -> u8 {
    command()
}

/// This process's rank and the job's size when a launcher (mpirun, srun) started
/// several processes, read from the environment before MPI starts.
pub fn launched_rank() -> Option<(usize, usize)> {
    let var = |names: &[&str]| {
        names
            .iter()
            .find_map(|name| std::env::var(name).ok()?.parse::<usize>().ok())
    };
    let size = var(&["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_SIZE"])?;
    let rank = var(&["OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"]).unwrap_or(0);
    (size > 1).then_some((rank, size))
}

/// A command that mpirun started several times with another backend than `mpi`
/// would run once per rank, into the same files: refused with exit status 2, rank 0
/// saying why and the others saying nothing. `None` when it may run.
pub fn refuse_stray_rank(backend: Option<crate::BackendKind>) -> Option<u8> {
    let (rank, size) = launched_rank()?;
    if backend? == crate::BackendKind::Mpi {
        return None;
    }
    if rank == 0 {
        crate::process::human::tell_user(format_args!(
            "error: mpirun started {size} processes, but the backend is not mpi: add --backend mpi, or run pegasus without mpirun"
        ));
    }
    Some(2)
}

/// Runs a command of the command line and returns its exit status.
///
/// - `backend` is the command's `--backend`, if it has one: under mpirun anything but
///   `mpi` is refused ([`refuse_stray_rank`]).
/// - SIGINT and SIGTERM stop the command cleanly (a run after its checkpoint, a farm or
///   a rank after removing its shared memory) when it `cleans_up` or evaluates away
///   from this process; otherwise they end it at once.
/// - A panic prints one line and exits 1; an error prints its line ([`crate::exit_for`]).
/// - With `--backend mpi`, `mpi` gives the backend spec and the command runs as one
///   rank of the job ([`run_as_rank`]).
pub fn run_command<E: AsRef<dyn std::error::Error + Send + Sync>>(
    backend: Option<crate::BackendKind>,
    cleans_up: bool,
    mpi: impl FnOnce() -> Option<BackendSpec>,
    command: impl FnOnce() -> Result<(), E>,
) -> u8 {
    if let Some(code) = refuse_stray_rank(backend) {
        return code;
    }
    if cleans_up || backend.is_some_and(|b| b != crate::BackendKind::Inproc) {
        crate::stop_on_signals();
    }
    crate::report_panics_in_one_line();
    let run = || match std::panic::catch_unwind(std::panic::AssertUnwindSafe(command)) {
        Ok(Ok(())) => 0,
        Ok(Err(err)) => crate::exit_for(err.as_ref()),
        Err(_) => 1,
    };
    match (backend == Some(crate::BackendKind::Mpi))
        .then(mpi)
        .flatten()
    {
        Some(backend) => run_as_rank(&backend, run),
        None => run(),
    }
}
