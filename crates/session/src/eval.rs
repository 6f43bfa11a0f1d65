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
    /// Whether the simulator ended it (a crash, a fall, a goal).
    pub terminated: bool,
    /// The reward of its last step.
    pub final_reward: f64,
}

/// The result of an evaluation.
#[derive(Clone, Debug)]
pub struct EvalReport {
    /// V̂.
    pub objective: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
    /// Steps simulated.
    pub steps: u64,
    /// Wall time of the evaluation.
    pub seconds: f64,
    /// The backend's name.
    pub backend: &'static str,
    /// Its threads or processes.
    pub workers: usize,
    /// Every scenario's payoff, in scenario order (if asked for).
    pub payoffs: Option<Vec<f64>>,
    /// Every scenario's episode (if asked for).
    pub episodes: Option<Vec<EpisodeReport>>,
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
        steps: evaluation.steps(),
        seconds,
        backend: backend.name,
        workers: backend.workers,
        payoffs: want_payoffs.then(|| evaluation.payoffs(0).to_vec()),
        episodes,
    })
}
