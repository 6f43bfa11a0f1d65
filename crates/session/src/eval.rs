//! `eval`: V̂ of one θ on a scenario set, with per-scenario payoffs and episodes on
//! request.

use std::time::Instant;

use pegasus_core::{ScenarioSet, TaskSpec};
use serde::Serialize;

use crate::error::SessionError;
use crate::objective::{BackendSpec, build_evaluator};

/// How one scenario's episode went.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct EpisodeReport {
    /// Steps simulated.
    pub steps: usize,
    /// Whether the simulator ended it (a crash, a fall, a goal; also the helicopter's
    /// 6000th step, which ends every flight, as in the 2008 competition code).
    pub terminated: bool,
    /// The reward of its last step.
    pub final_reward: f64,
}

/// The result of an evaluation, as `eval --json` prints it.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    /// V̂.
    pub objective: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
    /// Scenarios evaluated.
    pub scenarios: usize,
    /// Their seed.
    pub seed: u64,
    /// Training or held-out.
    pub split: pegasus_core::Split,
    /// The environment id.
    pub env: String,
    /// Steps per episode.
    pub horizon: usize,
    /// The discount γ.
    pub discount: f64,
    /// Steps simulated.
    pub steps: u64,
    /// Wall time of the evaluation.
    pub seconds: f64,
    /// The backend's name.
    pub backend: &'static str,
    /// Its threads or processes.
    pub workers: usize,
    /// Every scenario's payoff, in scenario order (if asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payoffs: Option<Vec<f64>>,
    /// How many episodes the simulator ended (with `episodes`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub terminated_episodes: Option<usize>,
    /// Every scenario's episode (if asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episodes: Option<Vec<EpisodeReport>>,
}

impl std::fmt::Display for EvalReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let scenarios = ScenarioSet {
            seed: self.seed,
            split: self.split,
            count: self.scenarios,
        };
        let noun = if self.backend == "inproc" {
            "thread"
        } else {
            "worker"
        };
        write!(
            f,
            "V̂ = {} on {scenarios} ({}, {}; {} steps in {:.3} s)",
            crate::human::estimate(self.objective, self.standard_error),
            self.backend,
            crate::human::count(self.workers, noun),
            self.steps,
            self.seconds
        )
    }
}

/// Evaluates `theta` for the task of `spec` on `scenarios`.
pub fn evaluate_policy(
    spec: &TaskSpec,
    backend: &BackendSpec,
    theta: &[f64],
    scenarios: &ScenarioSet,
    want_payoffs: bool,
    want_episodes: bool,
) -> Result<EvalReport, SessionError> {
    let mut evaluator = build_evaluator(spec, backend)?;
    let started = Instant::now();
    let evaluation = evaluator.evaluate(scenarios, theta)?;
    let seconds = started.elapsed().as_secs_f64();
    let objective = evaluation.values().map_err(SessionError::Undefined)?[0];
    let episodes = want_episodes.then(|| {
        let mut episodes = Vec::with_capacity(scenarios.count);
        evaluator.task().episodes(
            scenarios,
            theta,
            0..scenarios.count,
            &mut |_, _| {},
            &mut |_, e| {
                episodes.push(EpisodeReport {
                    steps: e.steps,
                    terminated: e.terminated,
                    final_reward: e.final_reward,
                })
            },
        );
        episodes
    });
    let backend = evaluator.backend();
    Ok(EvalReport {
        objective,
        standard_error: evaluation.standard_error(0),
        scenarios: scenarios.count,
        seed: scenarios.seed,
        split: scenarios.split,
        env: spec.env.clone(),
        horizon: spec.horizon,
        discount: spec.discount,
        steps: evaluation.steps(),
        seconds,
        backend: backend.name,
        workers: backend.workers,
        payoffs: want_payoffs.then(|| evaluation.payoffs(0).to_vec()),
        terminated_episodes: episodes
            .as_ref()
            .map(|e| e.iter().filter(|e| e.terminated).count()),
        episodes,
    })
}
