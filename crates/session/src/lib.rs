//! The session: everything a command does around an optimizer, above the evaluator
//! backends and below the command line.
//!
//! - [`build_evaluator`]: the one builder of the objective, a [`TaskSpec`] and a
//!   [`BackendSpec`] in, an [`Evaluator`] out, for every command.
//! - [`train`]: a run in a run directory: `task.json`, `history.jsonl`, a binary
//!   [`Checkpoint`] after every batch, resume, `policy.json`, `summary.json`.
//! - [`optimize`]: the one run loop (ask → evaluate → tell → record → checkpoint →
//!   stop?), shared by [`train`] and [`compare`]; [`reinforce`], the stochastic
//!   baseline's episode loop.
//! - [`evaluate_policy`], [`bench`], [`landscape`], [`environments`], [`lqg_optimum`]
//!   and [`step_lines`] for the other commands, each with a report that prints itself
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

mod bench;
mod checkpoint;
mod compare;
mod config_file;
mod error;
mod eval;
mod exit;
mod gym;
mod history_csv;
mod human;
mod kernels;
mod landscape;
mod limits;
mod listing;
mod lqg;
mod objective;
mod optimizer;
mod plot;
mod progress;
#[cfg(test)]
mod proptests;
mod reinforce;
mod run;
mod scaling;
mod signals;
mod sim;
mod spec;
mod spmd;
mod train;

pub use bench::{BackendFigures, BenchConfig, BenchReport, RoundTrip, bench, mpi_backend};
pub use checkpoint::{Checkpoint, CheckpointError, FORMAT_VERSION, MAGIC};
pub use compare::{CompareRow, Comparison, compare};
pub use config_file::{ConfigFileError, FlagValue, config_path, flags_of_file, write_config};
pub use error::{SessionError, signal_name};
pub use eval::{EpisodeReport, EvalReport, evaluate_policy};
pub use exit::{exit_for, one_line, report_panics_in_one_line, show};
pub use gym::DEFAULT_PYTHON;
pub use human::{count, estimate, significant};
pub use kernels::{KernelBenchConfig, KernelReport, KernelRow, bench_kernels};
pub use landscape::{Landscape, landscape};
pub use limits::{available_memory, check_table_fits};
pub use listing::{EnvironmentRow, environments};
pub use lqg::{LqgReport, lqg_optimum};
pub use objective::{
    BackendKind, BackendSpec, FarmSettings, build_evaluator, policy_for_env, policy_from_file,
    read_env_config, read_json, read_policy_file,
};
pub use optimizer::{Hyperparameters, OptimizerName, build_optimizer};
pub use pegasus_core::{Evaluator, TaskSpec};
pub use plot::{CURVE, HELDOUT_PLOT, Plotted, REPORT, plot_run};
pub use progress::{ProgressMode, ProgressView};
pub use reinforce::{reinforce, stochastic_kind};
pub use run::{Report, RunDir, Trained, optimize, report, write_atomically};
pub use scaling::Scaling;
pub use signals::stop_on_signals;
pub use sim::step_lines;
pub use spec::{ObjectiveChoice, PolicyChoice, build_spec};
pub use spmd::{launched_rank, refuse_stray_rank, run_as_rank, run_command};
pub use train::{RUN_FILES, TrainConfig, TrainSummary, run_identity, train};
