//! `eval`: V̂ of one θ on a scenario set, with per-scenario payoffs and episodes on
//! request.

use std::time::Instant;

use pegasus_core::{ScenarioSet, TaskSpec};
use serde::Serialize;

use crate::backends::builder::{BackendSpec, build_evaluator};
use crate::process::error::SessionError;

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
    /// Every scenario's payoff, in scenario order (if asked for), computed as it is
    /// written out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub payoffs: Option<PerScenario>,
    /// How many episodes the simulator ended (with `episodes`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub terminated_episodes: Option<usize>,
    /// Every scenario's episode (if asked for), computed as it is written out.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub episodes: Option<PerScenario>,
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
            crate::process::human::estimate(self.objective, self.standard_error),
            self.backend,
            crate::process::human::count(self.workers, noun),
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
    progress: crate::run::progress_view::ProgressMode,
) -> Result<EvalReport, SessionError> {
    if (want_payoffs || want_episodes) && pegasus_core::is_foreign(&spec.env) {
        let flag = if want_payoffs {
            "--payoffs"
        } else {
            "--episodes"
        };
        return Err(SessionError::setting(
            flag,
            format!(
                "replays every scenario in this process, and {} runs in Python workers",
                spec.env
            ),
        ));
    }
    let mut evaluator = build_evaluator(spec, backend)?;
    let what = format!("evaluating {} on {scenarios}", spec.env);
    let spinner = crate::run::progress_view::ProgressView::spinner(progress, what);
    let started = Instant::now();
    let evaluation = evaluator.evaluate(scenarios, theta)?;
    let seconds = started.elapsed().as_secs_f64();
    drop(spinner);
    let objective = evaluation.values().map_err(SessionError::Undefined)?[0];
    let per_scenario = |episodes| PerScenario {
        task: evaluator.task().clone(),
        scenarios: *scenarios,
        theta: theta.to_vec(),
        episodes,
    };
    let payoffs = want_payoffs.then(|| per_scenario(false));
    let episodes = want_episodes.then(|| per_scenario(true));
    let terminated_episodes = episodes.as_ref().map(|e| {
        let mut terminated = 0;
        e.for_each(&mut |episode| terminated += usize::from(episode.terminated));
        terminated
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
        payoffs,
        terminated_episodes,
        episodes,
    })
}

/// Every scenario's payoff or episode, recomputed window by window as it is
/// serialized: per-scenario results are never held, whatever the scenario count.
/// They are the very episodes the backend reduced.
#[derive(Clone, Debug)]
pub struct PerScenario {
    task: pegasus_core::Task,
    scenarios: ScenarioSet,
    theta: Vec<f64>,
    /// Episodes rather than payoffs.
    episodes: bool,
}

/// Scenarios computed at a time while streaming.
const WINDOW: usize = 4096;

impl PerScenario {
    fn for_each(&self, visit: &mut dyn FnMut(&pegasus_core::Episode)) {
        each_episode(&self.task, &self.scenarios, &self.theta, visit);
    }
}

/// Visits the episode of θ on every scenario in order, a window at a time, so that
/// memory stays flat whatever the scenario count.
pub(crate) fn each_episode(
    task: &pegasus_core::Task,
    scenarios: &ScenarioSet,
    theta: &[f64],
    visit: &mut dyn FnMut(&pegasus_core::Episode),
) {
    let mut window = Vec::with_capacity(WINDOW.min(scenarios.count));
    for start in (0..scenarios.count).step_by(WINDOW) {
        let end = (start + WINDOW).min(scenarios.count);
        window.clear();
        task.episodes(
            scenarios,
            theta,
            start..end,
            &mut |_, _| {},
            &mut |_, episode| window.push(episode),
        );
        window.iter().for_each(&mut *visit);
    }
}

impl Serialize for PerScenario {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = serializer.serialize_seq(Some(self.scenarios.count))?;
        let mut failed = None;
        self.for_each(&mut |episode| {
            if failed.is_some() {
                return;
            }
            let written = if self.episodes {
                seq.serialize_element(&EpisodeReport {
                    steps: episode.steps,
                    terminated: episode.terminated,
                    final_reward: episode.final_reward,
                })
            } else {
                seq.serialize_element(&episode.payoff)
            };
            failed = written.err();
        });
        match failed {
            Some(e) => Err(e),
            None => seq.end(),
        }
    }
}
