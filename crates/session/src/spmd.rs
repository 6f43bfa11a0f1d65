//! A command under `mpirun`: rank 0 runs it, every other rank serves rank 0.

use crate::objective::BackendSpec;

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
            crate::run::tell_user(format_args!("error: {e}"));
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
                crate::objective::build_evaluator(spec, &local)
                    .map_err(|e| crate::exit::one_line(&e))
            };
            match serve_rank(&mut build) {
                Ok(()) => 0,
                // mpirun ends the job; rank 0 says why.
                Err(pegasus_farm::mpi::MpiError::Interrupted { signal, .. }) => 128 + signal,
                Err(e) => {
                    eprintln!("error: rank {rank}: {}", crate::exit::one_line(&e));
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
