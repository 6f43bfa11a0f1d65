//! The session: everything a command does around an optimizer, above the evaluator
//! backends and below the command line. Its rooms, bottom up (each imports only from
//! the rooms before it):
//!
//! - `process`: errors, the exit status and one-line messages, signals, output for
//!   people, and how a command runs (under `mpirun`, as one rank of the job);
//! - `backends`: the task spec from the flags, the one builder of the evaluator for
//!   every command ([`build_evaluator`]), its guard on memory, and gym's Python workers;
//! - `artifacts`: what a run reads and writes: input files, the run directory and its
//!   history (JSON lines and CSV), checkpoints, the config file;
//! - `run`: the one run loop ([`optimize`]: ask → evaluate → tell → record →
//!   checkpoint → stop?), the optimizer's construction, the progress view, parameter
//!   scaling, and REINFORCE's episode loop ([`reinforce`]);
//! - `commands`: one file per subcommand ([`train`], [`evaluate_policy`], [`compare`],
//!   [`bench`], [`bench_kernels`], [`landscape`], [`plot_run`], [`environments`],
//!   [`lqg_optimum`], [`step_lines`]), each with a report that prints itself
//!   (`Display`) and serializes (`--json`).
//!
//! ```no_run
//! use pegasus_core::{PolicyKind, PolicySpec, ScenarioSet, TaskSpec};
//! use pegasus_session::{BackendKind, BackendSpec, FarmSettings, build_evaluator};
//!
//! let spec = TaskSpec {
//!     env: "cartpole".into(),
//!     env_config: None,
//!     policy: PolicySpec { kind: PolicyKind::Linear, bias: true, hidden: vec![] },
//!     horizon: 500,
//!     discount: 1.0,
//!     scenarios: ScenarioSet::training(1, 64),
//!     spaces: None,
//! };
//! let backend = BackendSpec {
//!     kind: BackendKind::Farm,
//!     local: BackendKind::Inproc,
//!     workers: 2,
//!     noise_memory: 64 << 20,
//!     farm: FarmSettings::new("target/release/pegasus".into()),
//! };
//! let mut evaluator = build_evaluator(&spec, &backend)?;
//! let theta = vec![0.0; evaluator.task().dim()];
//! let v = evaluator.evaluate(&spec.scenarios, &theta)?.values().map(|v| v[0]);
//! # Ok::<(), pegasus_session::SessionError>(())
//! ```

#![deny(missing_docs)]

mod artifacts;
mod backends;
mod commands;
mod process;
mod run;

pub use artifacts::checkpoint::{Checkpoint, CheckpointError, FORMAT_VERSION, MAGIC};
pub use artifacts::config_file::{
    ConfigFileError, FlagValue, config_path, flags_of_file, write_config,
};
pub use artifacts::input_files::{
    policy_for_env, policy_from_file, read_env_config, read_json, read_policy_file,
};
pub use artifacts::run_dir::{RunDir, write_atomically};
pub use backends::builder::{BackendKind, BackendSpec, FarmSettings, build_evaluator};
pub use backends::guard::{available_memory, check_table_fits};
pub use backends::objective_spec::{ObjectiveChoice, PolicyChoice, build_spec};
pub use backends::python_workers::DEFAULT_PYTHON;
pub use commands::bench::{
    BackendFigures, BenchConfig, BenchReport, RoundTrip, bench, mpi_backend,
};
pub use commands::compare::{CompareConfig, CompareRow, Comparison, compare};
pub use commands::envs::{EnvironmentRow, environments};
pub use commands::eval::{EpisodeReport, EvalReport, evaluate_policy};
pub use commands::kernels::{KernelBenchConfig, KernelReport, KernelRow, bench_kernels};
pub use commands::landscape::{Landscape, landscape};
pub use commands::lqg_optimum::{LqgReport, lqg_optimum};
pub use commands::plot::{CURVE, HELDOUT_PLOT, Plotted, REPORT, plot_run};
pub use commands::sim::step_lines;
pub use commands::train::{RUN_FILES, TrainConfig, TrainSummary, run_identity, train};
pub use pegasus_core::{Evaluator, TaskSpec};
pub use process::error::{SessionError, signal_name};
pub use process::exit::{exit_for, one_line, report_panics_in_one_line, show};
pub use process::human::{count, estimate, significant};
pub use process::launch::{launched_rank, refuse_stray_rank, run_as_rank, run_command};
pub use process::stop_signals::stop_on_signals;
pub use run::optimizer_choice::{Hyperparameters, OptimizerName, build_optimizer};
pub use run::progress_view::{ProgressMode, ProgressView};
pub use run::reinforce_episodes::{reinforce, stochastic_kind};
pub use run::run_loop::{Records, Report, RunStart, Trained, optimize, report};
pub use run::scaling::Scaling;
