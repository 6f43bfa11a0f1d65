//! The one builder of the objective, for every command: a task spec and a backend
//! choice in, the task and its evaluator out.

use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use pegasus_core::{Evaluator, TaskSpec};
use pegasus_farm::{Farm, FarmOptions, InProcess};

use crate::process::error::SessionError;

/// Where the rollouts run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BackendKind {
    /// In this process, on threads.
    Inproc,
    /// On worker processes, through iceoryx2 shared memory.
    Farm,
    /// On MPI ranks (`mpirun -np N`), each with a local backend of its own.
    Mpi,
}

impl BackendKind {
    /// Every backend, by its command-line name.
    pub const NAMES: [&str; 3] = ["inproc", "farm", "mpi"];
    /// The backends a rank can use locally.
    pub const LOCAL_NAMES: [&str; 2] = ["inproc", "farm"];
}

impl FromStr for BackendKind {
    type Err = String;
    fn from_str(text: &str) -> Result<BackendKind, String> {
        match text {
            "inproc" => Ok(BackendKind::Inproc),
            "farm" => Ok(BackendKind::Farm),
            "mpi" => Ok(BackendKind::Mpi),
            other => Err(format!("unknown backend `{other}`")),
        }
    }
}

/// How a farm treats its workers.
#[derive(Clone, Debug, PartialEq)]
pub struct FarmSettings {
    /// The executable a worker runs (`pegasus`, started as `pegasus worker …`).
    pub program: PathBuf,
    /// How long a busy worker may stay silent before it is replaced.
    pub stall_timeout: Duration,
    /// How long to busy-poll for an answer before blocking.
    pub spin: Duration,
    /// The interpreter of Python workers (`gym:` environments).
    pub python: PathBuf,
    /// The arguments that make `program` a worker, before the run's address
    /// (`worker`; `-m pegasus.farm_worker` when `program` is a Python interpreter).
    pub worker_args: Vec<std::ffi::OsString>,
    /// Variables added to every worker's environment (the conformance tests run
    /// workers on other instruction sets with `PEGASUS_ISA`).
    pub worker_env: Vec<(std::ffi::OsString, std::ffi::OsString)>,
}

/// The most threads or worker processes one backend may have.
const MAX_THREADS: usize = 1024;

/// The shortest stall timeout accepted: two of a computing worker's heartbeats.
const MIN_STALL_SECONDS: f64 = 0.2;
/// The longest stall timeout accepted: a day.
const MAX_STALL_SECONDS: f64 = 86_400.0;
/// The longest spin accepted: a second.
const MAX_SPIN_US: u64 = 1_000_000;

impl FarmSettings {
    /// Settings from a user's numbers (`--stall-timeout` seconds, `--spin-us`),
    /// bounded so that no deadline overflows.
    pub fn checked(
        program: PathBuf,
        stall_seconds: f64,
        spin_us: u64,
    ) -> Result<FarmSettings, SessionError> {
        if !(MIN_STALL_SECONDS..=MAX_STALL_SECONDS).contains(&stall_seconds) {
            return Err(SessionError::setting(
                "--stall-timeout",
                format!(
                    "must lie in {MIN_STALL_SECONDS}..={MAX_STALL_SECONDS} seconds, not {stall_seconds}"
                ),
            ));
        }
        if spin_us > MAX_SPIN_US {
            return Err(SessionError::setting(
                "--spin-us",
                format!("must be at most {MAX_SPIN_US}, not {spin_us}"),
            ));
        }
        Ok(FarmSettings {
            stall_timeout: Duration::from_secs_f64(stall_seconds),
            spin: Duration::from_micros(spin_us),
            ..FarmSettings::new(program)
        })
    }

    /// Defaults (2 s, 50 µs) for workers of `program`.
    pub fn new(program: PathBuf) -> FarmSettings {
        FarmSettings {
            program,
            stall_timeout: Duration::from_secs_f64(Self::STALL_SECONDS),
            spin: Duration::from_micros(Self::SPIN_US),
            python: Self::default_python(),
            worker_args: vec!["worker".into()],
            worker_env: Vec::new(),
        }
    }

    /// The interpreter of Python workers unless `--python` names one: `PEGASUS_PYTHON`,
    /// else `python3`.
    pub fn default_python() -> PathBuf {
        std::env::var_os("PEGASUS_PYTHON")
            .filter(|p| !p.is_empty())
            .map_or_else(
                || crate::backends::python_workers::DEFAULT_PYTHON.into(),
                PathBuf::from,
            )
    }

    /// The default stall timeout, in seconds (`--stall-timeout`).
    pub const STALL_SECONDS: f64 = 2.0;
    /// The default spin before blocking, in µs (`--spin-us`).
    pub const SPIN_US: u64 = 50;
}

/// A backend choice.
#[derive(Clone, Debug, PartialEq)]
pub struct BackendSpec {
    /// Which backend.
    pub kind: BackendKind,
    /// `mpi`: the backend each rank evaluates its pieces with (`inproc` or `farm`).
    pub local: BackendKind,
    /// Threads (inproc) or worker processes (farm).
    pub workers: usize,
    /// Bytes of scenario noise kept between batches, in all.
    pub noise_memory: usize,
    /// The farm's settings (unused in process).
    pub farm: FarmSettings,
}

impl BackendSpec {
    /// The backend of the command line's choices: `local` only with `mpi` (inproc
    /// unless given), the noise memory in MiB.
    pub fn of_flags(
        kind: BackendKind,
        local: Option<BackendKind>,
        workers: usize,
        noise_memory_mib: usize,
        farm: FarmSettings,
    ) -> Result<BackendSpec, SessionError> {
        let noise_memory = noise_memory_mib
            .checked_mul(1 << 20)
            .ok_or_else(|| SessionError::setting("--noise-memory", "is too large"))?;
        let local = match (kind, local) {
            (BackendKind::Mpi, local) => local.unwrap_or(BackendKind::Inproc),
            (_, None) => BackendKind::Inproc,
            (_, Some(_)) => {
                return Err(SessionError::setting(
                    "--local",
                    "applies to --backend mpi only",
                ));
            }
        };
        Ok(BackendSpec {
            kind,
            local,
            workers,
            noise_memory,
            farm,
        })
    }
}

/// The evaluator of `backend` for the task of `spec` (built here once, through the
/// environment registry, as every worker builds it).
pub fn build_evaluator(
    spec: &TaskSpec,
    backend: &BackendSpec,
) -> Result<Box<dyn Evaluator>, SessionError> {
    if backend.workers > MAX_THREADS {
        return Err(SessionError::setting(
            "--workers",
            format!("must be at most {MAX_THREADS}, not {}", backend.workers),
        ));
    }
    // One rollout keeps its scenario's noise up to the horizon: a horizon of 2⁶⁴
    // steps must be refused here, not by the OOM killer.
    let task = pegasus_envs::build_task(spec)?;
    let per_rollout = task.noise_bytes_per_scenario() / size_of::<f64>();
    let rollouts = backend.workers.max(1);
    let what = format!("--horizon {} ({rollouts} rollouts at a time)", spec.horizon);
    crate::backends::guard::check_table_fits(rollouts, per_rollout, &what)?;
    let foreign = task.simulator().is_foreign();
    let evaluator: Box<dyn Evaluator> = match backend.kind {
        BackendKind::Inproc | BackendKind::Mpi if foreign => {
            let name = if backend.kind == BackendKind::Mpi {
                "mpi"
            } else {
                "inproc"
            };
            return Err(SessionError::setting(
                "--backend",
                format!(
                    "{name} cannot evaluate {}: a gymnasium environment runs in Python \
                     workers, on the farm backend only (--backend farm --workers W)",
                    spec.env
                ),
            ));
        }
        BackendKind::Inproc => {
            Box::new(InProcess::new(task, backend.workers, backend.noise_memory))
        }
        BackendKind::Farm => {
            let (program, args, mut env) = if foreign {
                crate::backends::python_workers::worker_command(&backend.farm.python)
            } else {
                (
                    backend.farm.program.clone(),
                    backend.farm.worker_args.clone(),
                    Vec::new(),
                )
            };
            env.extend(backend.farm.worker_env.iter().cloned());
            let options = FarmOptions {
                noise_budget: backend.noise_memory,
                spin: backend.farm.spin,
                stall_timeout: backend.farm.stall_timeout,
                env,
                ..FarmOptions::new(backend.workers, program, args)
            };
            Box::new(Farm::start(spec, options)?)
        }
        BackendKind::Mpi => open_ranks(spec, backend)?,
    };
    Ok(Box::new(crate::backends::guard::Guarded(evaluator)))
}

/// The MPI backend over local backends of `backend.local` (rank 0's own is built here;
/// every other rank builds its own from the task spec rank 0 sends).
#[cfg(feature = "mpi")]
fn open_ranks(spec: &TaskSpec, backend: &BackendSpec) -> Result<Box<dyn Evaluator>, SessionError> {
    let local = build_evaluator(spec, &backend.local_spec()?)?;
    let ranks = pegasus_farm::mpi::Ranks::open(spec, local, backend.farm.stall_timeout)
        .map_err(|e| SessionError::Eval(pegasus_core::EvalError::Backend(Box::new(e))))?;
    Ok(Box::new(ranks))
}

#[cfg(not(feature = "mpi"))]
fn open_ranks(_: &TaskSpec, _: &BackendSpec) -> Result<Box<dyn Evaluator>, SessionError> {
    Err(SessionError::setting(
        "--backend",
        "mpi needs a pegasus built with `cargo build --release --features mpi` (and OpenMPI)",
    ))
}

impl BackendSpec {
    /// What each MPI rank evaluates with.
    pub fn local_spec(&self) -> Result<BackendSpec, SessionError> {
        if self.local == BackendKind::Mpi {
            return Err(SessionError::setting(
                "--local",
                "must be inproc or farm: a rank evaluates on its own host",
            ));
        }
        Ok(BackendSpec {
            kind: self.local,
            ..self.clone()
        })
    }
}
