//! `train`: a whole run in a run directory, from settings to `policy.json` and
//! `summary.json`, resumable from its checkpoint.

use std::path::{Path, PathBuf};

use pegasus_core::{ScenarioSet, TaskSpec};
use pegasus_optim::{Optimizer, RunState};
use serde::Serialize;
use serde_json::json;

use crate::checkpoint::Checkpoint;
use crate::error::SessionError;
use crate::objective::{BackendSpec, build_evaluator};
use crate::optimizer::{Hyperparameters, OptimizerName, build_optimizer};
use crate::progress::ProgressView;
use crate::reinforce::reinforce;
use crate::run::{HeldoutChecks, RunDir, Trained, optimize, report, write_atomically};
use crate::scaling::Scaling;

/// Everything a training run is made of.
#[derive(Clone, Debug)]
pub struct TrainConfig {
    /// The objective.
    pub spec: TaskSpec,
    /// Where it is evaluated.
    pub backend: BackendSpec,
    /// The optimizer.
    pub optimizer: OptimizerName,
    /// Its hyperparameters.
    pub settings: Hyperparameters,
    /// The starting θ.
    pub start: Vec<f64>,
    /// Objective evaluations allowed (reinforce: episodes).
    pub budget: usize,
    /// Held-out scenarios for the final report (same seed, disjoint streams).
    pub heldout: usize,
    /// Batches between checks of the best point on the held-out scenarios during the
    /// run (0: at the end only).
    pub heldout_every: usize,
    /// The run directory.
    pub out: PathBuf,
    /// Continue the run whose checkpoint is in `out`.
    pub resume: bool,
    /// Replace a run already in `out` (otherwise refused).
    pub overwrite: bool,
    /// How progress is shown on stderr.
    pub progress: crate::progress::ProgressMode,
    /// The flags the run was given, defaults included, for `config.toml`.
    pub flags: Vec<(String, crate::config_file::FlagValue)>,
}

/// What a run reports, as `summary.json` holds it (and, printed, where its page is).
#[derive(Clone, Debug, Serialize)]
pub struct TrainSummary {
    /// V̂ on the training scenarios.
    pub objective: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
    /// V̂ on the held-out scenarios.
    pub heldout_objective: f64,
    /// Its standard error.
    pub heldout_standard_error: Option<f64>,
    /// Held-out scenarios.
    pub heldout_scenarios: usize,
    /// Training scenarios.
    pub scenarios: usize,
    /// Their seed.
    pub seed: u64,
    /// The environment id.
    pub env: String,
    /// The policy class of the result.
    pub policy_kind: pegasus_core::PolicyKind,
    /// The optimizer.
    pub optimizer: OptimizerName,
    /// Objective evaluations spent (reinforce: episodes).
    pub evaluations: usize,
    /// Batches.
    pub iterations: usize,
    /// Rollouts.
    pub rollouts: usize,
    /// Why it ended.
    pub stop: String,
    /// Candidates with a non-finite payoff.
    pub faulted_candidates: usize,
    /// Wall time of the optimization.
    pub seconds: f64,
    /// The backend's name.
    pub backend: &'static str,
    /// Its threads or processes.
    pub workers: usize,
    /// Workers that died or hung and were replaced.
    pub worker_failures: usize,
    /// The policy file written (as text: a path that is not UTF-8 shows lossily).
    pub policy: String,
    /// The page with the plots, `report.html`, unless drawing it failed.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub report: Option<String>,
}

/// What must not change when a run is resumed, as JSON text: the task spec, the
/// optimizer and its settings, the start and the budget.
pub fn run_identity(config: &TrainConfig) -> String {
    json!({
        "task": config.spec,
        "optimizer": config.optimizer,
        "settings": config.settings,
        "start": config.start,
        "budget": config.budget,
    })
    .to_string()
}

fn write_json(path: &Path, value: &impl Serialize) -> Result<(), SessionError> {
    let text = serde_json::to_string_pretty(value).map_err(|source| SessionError::Malformed {
        what: "the report for",
        path: path.to_path_buf(),
        source,
    })? + "\n";
    write_atomically(path, text.as_bytes())
}

/// The files a run writes into its directory.
pub const RUN_FILES: [&str; 11] = [
    "task.json",
    "config.toml",
    RunDir::HISTORY,
    crate::history_csv::CsvHistory::FILE,
    RunDir::CHECKPOINT,
    RunDir::BEST_POLICY,
    "policy.json",
    "summary.json",
    crate::plot::CURVE,
    crate::plot::HELDOUT_PLOT,
    crate::plot::REPORT,
];

/// The files of another run in `out` that a new run would replace: refused unless
/// `overwrite` (never deleting a result nobody asked to delete); none when resuming.
fn other_run_files(
    out: &Path,
    resume: bool,
    overwrite: bool,
) -> Result<Vec<PathBuf>, SessionError> {
    let present: Vec<&str> = RUN_FILES
        .into_iter()
        .filter(|name| out.join(name).exists())
        .collect();
    if resume || present.is_empty() {
        return Ok(Vec::new());
    }
    if !overwrite {
        return Err(SessionError::setting(
            "--out",
            format!(
                "{} holds another run ({}): continue it with --resume, replace it with --overwrite, or choose another --out",
                out.display(),
                present.join(", ")
            ),
        ));
    }
    Ok(present.into_iter().map(|name| out.join(name)).collect())
}

/// Takes `out` for this run, once everything about the run has been checked: removes
/// the replaced run's files and creates the directory.
fn claim_run_dir(out: &Path, replaced: &[PathBuf]) -> Result<(), SessionError> {
    for path in replaced {
        std::fs::remove_file(path).map_err(SessionError::io("remove", path))?;
    }
    std::fs::create_dir_all(out).map_err(SessionError::io("create --out", out))
}

/// Runs `config` to the end and writes the run directory: `task.json`,
/// `history.jsonl` and `history.csv`, `checkpoint.bin`, `best_policy.json`,
/// `policy.json`, `summary.json` and `config.toml`, then its plots and page.
pub fn train(config: &TrainConfig) -> Result<TrainSummary, SessionError> {
    let out = &config.out;
    let replaced = other_run_files(out, config.resume, config.overwrite)?;
    let spec = &config.spec;
    let training = spec.scenarios;
    let heldout = ScenarioSet::heldout(training.seed, config.heldout);
    crate::spec::check_scenario_count("--heldout-scenarios", heldout.count)?;
    let mut evaluator = build_evaluator(spec, &config.backend)?;
    let class = evaluator.task().policy().clone();
    if config.start.len() != class.param_count() {
        return Err(SessionError::setting(
            "--init",
            format!(
                "holds {} parameters, the policy class {}",
                config.start.len(),
                class.param_count()
            ),
        ));
    }
    let identity = run_identity(config);
    let scaling = Scaling::for_run(&config.settings, &class, evaluator.task().simulator());

    let trained = if config.optimizer == OptimizerName::Reinforce {
        if config.resume {
            return Err(SessionError::setting(
                "--resume",
                "reinforce runs keep no checkpoint",
            ));
        }
        crate::reinforce::check_settings(&config.settings)?;
        if config.heldout_every > 0 {
            return Err(SessionError::setting(
                "--heldout-every",
                "is for PEGASUS optimizers: reinforce is checked on the held-out scenarios at the end",
            ));
        }
        claim_run_dir(out, &replaced)?;
        write_json(&out.join("task.json"), spec)?;
        let mut dir = RunDir::open(out, identity, None)?;
        let mut progress = ProgressView::new(config.progress, config.budget as u64, "episodes", 1);
        reinforce(
            spec,
            &config.start,
            &config.settings,
            config.budget,
            training.seed,
            Some(&mut dir),
            &mut progress,
        )?
    } else {
        let (optimizer, state, faulted, finished, seconds) = if config.resume {
            let checkpoint = Checkpoint::load(
                &out.join(RunDir::CHECKPOINT),
                &identity,
                config.optimizer.name(),
                class.param_count(),
            )?;
            let c = checkpoint;
            (c.optimizer, c.state, c.faulted, c.finished, c.seconds)
        } else {
            let optimizer = build_optimizer(
                config.optimizer,
                &config.settings,
                scaling.to_search(&config.start),
                &class,
                config.budget,
                training.seed,
            )?;
            let first_batch = optimizer.clone().ask().len();
            let reserve = usize::from(optimizer.recommendation().is_some());
            if first_batch + reserve > config.budget {
                return Err(SessionError::BudgetTooSmall {
                    budget: config.budget,
                });
            }
            (optimizer, RunState::new(), 0, None, 0.0)
        };
        claim_run_dir(out, &replaced)?;
        write_json(&out.join("task.json"), spec)?;
        match finished {
            // Resuming a finished run is idempotent: nothing is evaluated or appended.
            Some(stop) => Trained::finished(
                class.clone(),
                &scaling,
                state,
                faulted,
                stop,
                training.count,
                seconds,
            ),
            None => {
                let resume_after = config.resume.then_some((state.iterations, seconds));
                let mut dir = RunDir::open(out, identity, resume_after)?;
                let budget = config.budget as u64;
                let m = training.count as u64;
                let mut progress = ProgressView::new(config.progress, budget, "evaluations", m);
                optimize(
                    evaluator.as_mut(),
                    &training,
                    &scaling,
                    optimizer,
                    state,
                    faulted,
                    config.budget,
                    Some(&mut dir),
                    Some(HeldoutChecks {
                        scenarios: heldout,
                        every: config.heldout_every,
                    }),
                    &mut progress,
                )?
            }
        }
    };

    let report = report(evaluator.as_mut(), &training, &heldout, &trained.theta)?;
    if let Some(value) = trained.best_value
        && value.to_bits() != report.objective.to_bits()
    {
        return Err(SessionError::NotDeterministic {
            first: value,
            second: report.objective,
        });
    }
    let policy_path = out.join("policy.json");
    write_json(
        &policy_path,
        &trained.class.to_file(&trained.theta, &spec.env),
    )?;
    let backend = evaluator.backend();
    let summary = TrainSummary {
        objective: report.objective,
        standard_error: report.standard_error,
        heldout_objective: report.heldout_objective,
        heldout_standard_error: report.heldout_standard_error,
        heldout_scenarios: heldout.count,
        scenarios: training.count,
        seed: training.seed,
        env: spec.env.clone(),
        policy_kind: trained.class.kind(),
        optimizer: config.optimizer,
        evaluations: trained.evaluations,
        iterations: trained.iterations,
        rollouts: trained.rollouts,
        stop: trained.stop,
        faulted_candidates: trained.faulted,
        seconds: trained.seconds,
        backend: backend.name,
        workers: backend.workers,
        worker_failures: evaluator.failures(),
        policy: policy_path.display().to_string(),
        report: None,
    };
    write_json(&out.join("summary.json"), &summary)?;
    crate::config_file::write_config(&out.join("config.toml"), &config.flags)?;
    // The run is complete and kept: a plot that cannot be drawn is a warning.
    let report = match crate::plot::plot_run(out) {
        Ok(_) => Some(out.join(crate::plot::REPORT).display().to_string()),
        Err(e) => {
            if config.progress.shows_warnings() {
                crate::run::tell_user(format_args!(
                    "warning: the run is complete, but its plots were not drawn ({}); pegasus plot {} draws them",
                    crate::exit::one_line(&e),
                    out.display()
                ));
            }
            None
        }
    };
    Ok(TrainSummary { report, ..summary })
}

impl std::fmt::Display for TrainSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        use crate::human::estimate;
        let training = ScenarioSet::training(self.seed, self.scenarios);
        let heldout = ScenarioSet::heldout(self.seed, self.heldout_scenarios);
        writeln!(
            f,
            "{} on {}: V̂ = {} on {training}, {} on {heldout}",
            self.optimizer,
            self.env,
            estimate(self.objective, self.standard_error),
            estimate(self.heldout_objective, self.heldout_standard_error),
        )?;
        write!(
            f,
            "{} evaluations in {} batches ({} rollouts), {:.2} s ({}); policy in {}",
            self.evaluations, self.iterations, self.rollouts, self.seconds, self.stop, self.policy
        )?;
        match &self.report {
            Some(report) => write!(f, "; plots in {report}"),
            None => Ok(()),
        }
    }
}
