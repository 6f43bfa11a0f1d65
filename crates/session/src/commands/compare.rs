//! `compare`: several optimizers on one objective and one rollout budget.

use std::time::Instant;

use pegasus_core::{Evaluator, PolicyClass, PolicyFile, ScenarioSet, TaskSpec};
use pegasus_optim::RunState;
use serde::Serialize;

use crate::backends::builder::{BackendSpec, build_evaluator};
use crate::process::error::SessionError;
use crate::run::optimizer_choice::{Hyperparameters, OptimizerName, build_optimizer};
use crate::run::progress_view::{ProgressMode, ProgressView};
use crate::run::reinforce_episodes::reinforce;
use crate::run::run_loop::{Records, RunStart, Trained, optimize, report};
use crate::run::scaling::Scaling;

/// One optimizer's line of the table.
#[derive(Clone, Debug, Serialize)]
pub struct CompareRow {
    /// The optimizer.
    pub optimizer: OptimizerName,
    /// Rollouts spent.
    pub rollouts: usize,
    /// Evaluations (reinforce: episodes).
    pub evaluations: usize,
    /// V̂ on the training scenarios.
    pub objective: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
    /// V̂ on the held-out scenarios.
    pub heldout_objective: f64,
    /// Its standard error.
    pub heldout_standard_error: Option<f64>,
    /// Wall time, optimization and report.
    pub seconds: f64,
    /// Why it ended.
    pub stop: String,
    /// The policy it found.
    pub policy: PolicyFile,
    /// (rollouts, best training V̂; reinforce: mean return) after each batch.
    #[serde(skip)]
    pub curve: Vec<(usize, f64)>,
}

/// A comparison, as `compare --json` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// The environment id.
    pub env: String,
    /// Training scenarios.
    pub scenarios: usize,
    /// Their seed.
    pub seed: u64,
    /// Held-out scenarios.
    pub heldout_scenarios: usize,
    /// Rollouts each optimizer could spend.
    pub rollout_budget: usize,
    /// One row per optimizer.
    pub results: Vec<CompareRow>,
}

impl std::fmt::Display for Comparison {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: {} rollouts each; PEGASUS optimizers on {} fixed scenarios (seed {}), reinforce on fresh ones; held out: {} scenarios",
            self.env, self.rollout_budget, self.scenarios, self.seed, self.heldout_scenarios
        )?;
        use crate::process::human::estimate;
        let cells: Vec<[String; 5]> = self
            .results
            .iter()
            .map(|row| {
                [
                    row.optimizer.name().to_string(),
                    row.rollouts.to_string(),
                    estimate(row.objective, row.standard_error),
                    estimate(row.heldout_objective, row.heldout_standard_error),
                    format!("{:.2}", row.seconds),
                ]
            })
            .collect();
        let header = [
            "optimizer",
            "rollouts",
            "training V̂ ± s.e.",
            "held-out V̂ ± s.e.",
            "seconds",
        ];
        let width = |i: usize| {
            let widest = cells
                .iter()
                .map(|c| c[i].chars().count())
                .max()
                .unwrap_or(0);
            widest.max(header[i].chars().count())
        };
        let widths: Vec<usize> = (0..5).map(width).collect();
        // Padded by characters: "V̂" and "±" are wider in bytes than on screen.
        let pad = |text: &str, w: usize, left: bool| {
            let fill = " ".repeat(w.saturating_sub(text.chars().count()));
            if left {
                format!("{text}{fill}")
            } else {
                format!("{fill}{text}")
            }
        };
        let line = |row: [&str; 5]| {
            (0..5)
                .map(|i| pad(row[i], widths[i], i == 0))
                .collect::<Vec<_>>()
                .join("   ")
        };
        write!(f, "{}", line(header))?;
        for c in &cells {
            write!(f, "\n{}", line([&c[0], &c[1], &c[2], &c[3], &c[4]]))?;
        }
        Ok(())
    }
}

impl Comparison {
    /// The rows' learning curves against rollouts, with their held-out V̂, as SVG.
    pub fn svg(&self) -> Result<String, pegasus_report::PlotError> {
        let curves: Vec<Vec<(f64, f64)>> = (self.results.iter())
            .map(|row| row.curve.iter().map(|&(r, v)| (r as f64, v)).collect())
            .collect();
        let runs: Vec<pegasus_report::ComparedRun<'_>> = (self.results.iter())
            .zip(&curves)
            .map(|(row, curve)| pegasus_report::ComparedRun {
                name: row.optimizer.name(),
                curve,
                heldout: row.heldout_objective,
            })
            .collect();
        let reinforce = self
            .results
            .iter()
            .any(|r| r.optimizer == OptimizerName::Reinforce);
        let title = format!(
            "{}: {} rollouts each, m = {}{}",
            self.env,
            self.rollout_budget,
            self.scenarios,
            if reinforce {
                " (reinforce: its batches' mean return)"
            } else {
                ""
            }
        );
        pegasus_report::comparison(&title, &runs)
    }
}

/// A budget error of one optimizer, in the terms of `compare`'s own flag.
fn rollouts_too_few(e: SessionError, which: OptimizerName, rollouts: usize) -> SessionError {
    match e {
        SessionError::BudgetTooSmall { .. }
        | SessionError::Setting {
            setting: "--budget",
            ..
        } => SessionError::setting(
            "--rollouts",
            format!("{rollouts} is too few for one batch of {which}"),
        ),
        other => other,
    }
}

/// What `compare` runs: the task, the start, the backend, the optimizers with their
/// settings, and the budget each gets.
pub struct CompareConfig<'a> {
    /// The task (its scenarios are the training set).
    pub spec: &'a TaskSpec,
    /// The start, for every optimizer.
    pub start: &'a [f64],
    /// Where the rollouts run.
    pub backend: &'a BackendSpec,
    /// The optimizers, in the order they run and are reported.
    pub optimizers: &'a [OptimizerName],
    /// Their settings.
    pub settings: &'a Hyperparameters,
    /// Rollouts for each (PEGASUS optimizers: `rollouts / m` evaluations).
    pub rollouts: usize,
    /// Held-out scenarios each result is reported on.
    pub heldout_scenarios: usize,
    /// How progress shows.
    pub progress: ProgressMode,
    /// Where to draw the learning curves, if anywhere.
    pub svg: Option<&'a std::path::Path>,
}

/// Runs each optimizer of `config` from its start with its rollouts, and reports each
/// on the held-out scenarios; their learning curves drawn to the SVG if given.
pub fn compare(config: &CompareConfig<'_>) -> Result<Comparison, SessionError> {
    let spec = config.spec;
    let training = spec.scenarios;
    let heldout = ScenarioSet::heldout(training.seed, config.heldout_scenarios);
    check(config, &heldout)?;
    let mut evaluator = build_evaluator(spec, config.backend)?;
    let class = evaluator.task().policy().clone();
    let scaling = Scaling::for_run(config.settings, &class, evaluator.task().simulator());
    if let Some(path) = config.svg {
        crate::commands::plot::check_svg_path(path)?;
    }
    let total = (config.rollouts as u64).saturating_mul(config.optimizers.len() as u64);
    let mut view = ProgressView::new(config.progress, total, "rollouts", 1);
    let mut rows = Vec::with_capacity(config.optimizers.len());
    for (i, &which) in config.optimizers.iter().enumerate() {
        let started = Instant::now();
        let base = (config.rollouts as u64).saturating_mul(i as u64);
        let trained = if which == OptimizerName::Reinforce {
            view.start_part(which.name(), base, 1);
            reinforce(
                spec,
                config.start,
                config.settings,
                config.rollouts,
                training.seed,
                None,
                &mut view,
            )
        } else {
            view.start_part(which.name(), base, training.count as u64);
            run_pegasus(
                config,
                which,
                evaluator.as_mut(),
                &class,
                &scaling,
                &mut view,
            )
        }
        .map_err(|e| rollouts_too_few(e, which, config.rollouts))?;
        let report = report(evaluator.as_mut(), &training, &heldout, &trained.theta)?;
        rows.push(CompareRow {
            optimizer: which,
            rollouts: trained.rollouts,
            evaluations: trained.evaluations,
            objective: report.objective,
            standard_error: report.standard_error,
            heldout_objective: report.heldout_objective,
            heldout_standard_error: report.heldout_standard_error,
            seconds: started.elapsed().as_secs_f64(),
            stop: trained.stop,
            policy: trained.class.to_file(&trained.theta, &spec.env),
            curve: trained.curve,
        });
    }
    drop(view);
    let comparison = Comparison {
        env: spec.env.clone(),
        scenarios: training.count,
        seed: training.seed,
        heldout_scenarios: config.heldout_scenarios,
        rollout_budget: config.rollouts,
        results: rows,
    };
    if let Some(path) = config.svg {
        crate::commands::plot::write_svg(path, comparison.svg())?;
    }
    Ok(comparison)
}

/// Refuses what cannot be compared, before anything runs: a budget below one
/// evaluation, too many held-out scenarios, or REINFORCE on Python workers.
fn check(config: &CompareConfig<'_>, heldout: &ScenarioSet) -> Result<(), SessionError> {
    let (m, rollouts) = (config.spec.scenarios.count, config.rollouts);
    let optimizers = config.optimizers;
    if rollouts < m && optimizers.iter().any(|o| *o != OptimizerName::Reinforce) {
        return Err(SessionError::setting(
            "--rollouts",
            format!("{rollouts} is less than one evaluation ({m} scenarios)"),
        ));
    }
    crate::backends::objective_spec::check_scenario_count("--heldout-scenarios", heldout.count)?;
    if pegasus_core::is_foreign(&config.spec.env) && optimizers.contains(&OptimizerName::Reinforce)
    {
        return Err(SessionError::setting(
            "--optimizers",
            format!(
                "reinforce runs its episodes in this process, and {} runs in Python workers: \
                 list the others (--optimizers fd,nelder-mead,cmaes,...)",
                config.spec.env
            ),
        ));
    }
    Ok(())
}

/// One PEGASUS optimizer from the start, on `rollouts / m` evaluations.
fn run_pegasus(
    config: &CompareConfig<'_>,
    which: OptimizerName,
    evaluator: &mut dyn Evaluator,
    class: &PolicyClass,
    scaling: &Scaling,
    view: &mut ProgressView,
) -> Result<Trained, SessionError> {
    let training = config.spec.scenarios;
    let budget = config.rollouts / training.count;
    let optimizer = build_optimizer(
        which,
        config.settings,
        config.start.to_vec(),
        class,
        budget,
        training.seed,
    )?;
    let start = RunStart {
        optimizer,
        state: RunState::new(),
        faulted: 0,
    };
    let records = Records {
        run_dir: None,
        checks: None,
        progress: view,
    };
    optimize(evaluator, &training, scaling, start, budget, records)
}
