//! `compare`: several optimizers on one objective and one rollout budget.

use std::time::Instant;

use pegasus_core::{PolicyFile, ScenarioSet, TaskSpec};
use pegasus_optim::RunState;
use serde::Serialize;

use crate::error::SessionError;
use crate::objective::{BackendSpec, build_evaluator};
use crate::optimizer::{Hyperparameters, OptimizerName, build_optimizer};
use crate::progress::{ProgressMode, ProgressView};
use crate::reinforce::reinforce;
use crate::run::{optimize, report};
use crate::scaling::Scaling;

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
        use crate::human::estimate;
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

/// Runs each of `optimizers` from `start` with `rollouts` rollouts (PEGASUS ones:
/// `rollouts / m` evaluations), and reports each on `heldout_scenarios` held-out
/// scenarios, showing its progress as `progress` says; their learning curves drawn to
/// `svg` if given.
#[allow(clippy::too_many_arguments)]
pub fn compare(
    spec: &TaskSpec,
    start: &[f64],
    backend: &BackendSpec,
    optimizers: &[OptimizerName],
    settings: &Hyperparameters,
    rollouts: usize,
    heldout_scenarios: usize,
    progress: ProgressMode,
    svg: Option<&std::path::Path>,
) -> Result<Comparison, SessionError> {
    let training = spec.scenarios;
    let m = training.count;
    let heldout = ScenarioSet::heldout(training.seed, heldout_scenarios);
    if rollouts < m && optimizers.iter().any(|o| *o != OptimizerName::Reinforce) {
        return Err(SessionError::setting(
            "--rollouts",
            format!("{rollouts} is less than one evaluation ({m} scenarios)"),
        ));
    }
    crate::spec::check_scenario_count("--heldout-scenarios", heldout.count)?;
    if pegasus_core::is_foreign(&spec.env) && optimizers.contains(&OptimizerName::Reinforce) {
        return Err(SessionError::setting(
            "--optimizers",
            format!(
                "reinforce runs its episodes in this process, and {} runs in Python workers: \
                 list the others (--optimizers fd,nelder-mead,cmaes,...)",
                spec.env
            ),
        ));
    }
    let mut evaluator = build_evaluator(spec, backend)?;
    let class = evaluator.task().policy().clone();
    let scaling = Scaling::for_run(settings, &class, evaluator.task().simulator());
    let mut rows = Vec::with_capacity(optimizers.len());
    if let Some(path) = svg {
        crate::plot::check_svg_path(path)?;
    }
    let total = (rollouts as u64).saturating_mul(optimizers.len() as u64);
    let mut view = ProgressView::new(progress, total, "rollouts", 1);
    for (i, &which) in optimizers.iter().enumerate() {
        let started = Instant::now();
        let base = (rollouts as u64).saturating_mul(i as u64);
        let trained = if which == OptimizerName::Reinforce {
            view.start_part(which.name(), base, 1);
            reinforce(
                spec,
                start,
                settings,
                rollouts,
                training.seed,
                None,
                &mut view,
            )
            .map_err(|e| rollouts_too_few(e, which, rollouts))?
        } else {
            let budget = rollouts / m;
            let optimizer = build_optimizer(
                which,
                settings,
                start.to_vec(),
                &class,
                budget,
                training.seed,
            )?;
            let state = RunState::new();
            view.start_part(which.name(), base, m as u64);
            optimize(
                evaluator.as_mut(),
                &training,
                &scaling,
                optimizer,
                state,
                0,
                budget,
                None,
                None,
                &mut view,
            )
            .map_err(|e| rollouts_too_few(e, which, rollouts))?
        };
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
        scenarios: m,
        seed: training.seed,
        heldout_scenarios,
        rollout_budget: rollouts,
        results: rows,
    };
    if let Some(path) = svg {
        crate::plot::write_svg(path, comparison.svg())?;
    }
    Ok(comparison)
}
