//! The one run loop: statistics? → ask → evaluate → tell → record → stop?

use serde::{Deserialize, Serialize};

use crate::validate::{Check, StateError};
use crate::{InputStatistics, Optimizer};

/// What the loop reports after every batch.
#[derive(Clone, Debug, PartialEq)]
pub struct Progress {
    /// Batches evaluated so far.
    pub iteration: usize,
    /// Objective evaluations so far (one per candidate).
    pub evaluations: usize,
    /// The best value in this batch.
    pub batch_best: f64,
    /// The best value seen so far.
    pub best_value: f64,
    /// What the optimizer did, in its own words.
    pub note: String,
}

/// Why a run ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Stop {
    /// The next batch would have exceeded the evaluation budget.
    Budget,
    /// The optimizer declared convergence, for the reason given.
    Converged(String),
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Budget => f.write_str("evaluation budget reached"),
            Stop::Converged(reason) => f.write_str(reason),
        }
    }
}

/// Where a run stands: the best candidate evaluated (not merely the last one) and
/// the evaluations spent. Serializable, with the optimizer, to resume a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    /// The best parameters evaluated, empty before the first batch.
    pub best: Vec<f64>,
    /// Their value (−∞ before the first batch).
    #[serde(with = "crate::real")]
    pub best_value: f64,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Batches evaluated.
    pub iterations: usize,
}

impl RunState {
    /// A run not yet started.
    pub fn new() -> RunState {
        RunState {
            best_value: f64::NEG_INFINITY,
            ..RunState::default()
        }
    }

    /// Checks a loaded run state for an optimizer of `dim` parameters: the best point
    /// is empty (before the first batch) or has `dim` finite parameters, its value is
    /// not NaN, no batch was empty (batches ≤ evaluations, and none without the
    /// other), nothing is recorded before the first batch, and the counters stay below
    /// [`MAX_EVALUATIONS`](crate::MAX_EVALUATIONS), so adding a batch never wraps.
    pub fn validate(&self, dim: usize) -> Result<(), StateError> {
        let check = Check::new("run state");
        if !self.best.is_empty() {
            check.length(
                "best",
                self.best.len(),
                "parameters",
                dim,
                "the length of the optimizer's `start`",
            )?;
        }
        check.finite("best", &self.best)?;
        check.value("best_value", self.best_value)?;
        check.count("evaluations", self.evaluations)?;
        check.not_above(
            "iterations",
            self.iterations,
            "evaluations",
            self.evaluations,
        )?;
        if self.iterations == 0 && self.evaluations > 0 {
            return check.inconsistent(
                "iterations",
                format!("is 0, but {} evaluations were spent", self.evaluations),
            );
        }
        if self.evaluations == 0 && !self.best.is_empty() {
            return check.inconsistent(
                "best",
                "is recorded before any evaluation (`evaluations` is 0)",
            );
        }
        Ok(())
    }
}

/// The objective as the loop sees it: flat `K × dim` candidates in, K values out.
pub type BatchObjective<'a, E> = dyn FnMut(&[f64]) -> Result<Vec<f64>, E> + 'a;

/// The statistics of the inputs a policy visits, for optimizers that ask for them.
pub type InputSource<'a, E> = dyn FnMut(&[f64]) -> Result<InputStatistics, E> + 'a;

/// What [`run_with`] drives besides the optimizer: the objective, the input
/// statistics some optimizers ask for, and what happens after each batch. One object,
/// so that all three can share the caller's evaluator and records.
pub trait LoopObjective<O: ?Sized, E> {
    /// The values of the flat `K × dim` candidates, larger is better.
    fn evaluate(&mut self, candidates: &[f64]) -> Result<Vec<f64>, E>;
    /// The statistics of the inputs the policy `point` visits, for optimizers that
    /// ask for them (ARS V2); `None` when this objective has none to give.
    fn input_statistics(&mut self, point: &[f64]) -> Option<Result<InputStatistics, E>>;
    /// Called after every batch with the run state and the optimizer (to log, plot or
    /// checkpoint); an error stops the run at once.
    fn observe(&mut self, progress: &Progress, state: &RunState, optimizer: &O) -> Result<(), E>;
}

/// [`run_with`] on closures: `evaluate`, `inputs` (if any) and `observe`.
pub fn run<O: Optimizer + ?Sized, E>(
    optimizer: &mut O,
    state: &mut RunState,
    evaluate: &mut BatchObjective<'_, E>,
    inputs: Option<&mut InputSource<'_, E>>,
    budget: usize,
    observe: &mut dyn FnMut(&Progress, &RunState, &O) -> Result<(), E>,
) -> Result<Stop, E> {
    struct Closures<'c, 'e, 'i, O: ?Sized, E> {
        evaluate: &'c mut BatchObjective<'e, E>,
        inputs: Option<&'c mut InputSource<'i, E>>,
        observe: &'c mut dyn FnMut(&Progress, &RunState, &O) -> Result<(), E>,
    }
    impl<O: ?Sized, E> LoopObjective<O, E> for Closures<'_, '_, '_, O, E> {
        fn evaluate(&mut self, candidates: &[f64]) -> Result<Vec<f64>, E> {
            (self.evaluate)(candidates)
        }
        fn input_statistics(&mut self, point: &[f64]) -> Option<Result<InputStatistics, E>> {
            self.inputs.as_deref_mut().map(|source| source(point))
        }
        fn observe(&mut self, progress: &Progress, state: &RunState, o: &O) -> Result<(), E> {
            (self.observe)(progress, state, o)
        }
    }
    let mut closures = Closures {
        evaluate,
        inputs,
        observe,
    };
    run_with(optimizer, state, budget, &mut closures)
}

/// Runs `optimizer` on `objective` from `state` until the budget of evaluations or
/// convergence, calling its `observe` after every batch. A batch that would exceed
/// the budget is not evaluated; one evaluation is kept for the optimizer's
/// [recommendation](Optimizer::recommendation), scored last. Ties keep the earlier
/// candidate, so the outcome is a function of the values alone, and resuming from a
/// saved (state, optimizer) continues the same run.
pub fn run_with<O: Optimizer + ?Sized, E>(
    optimizer: &mut O,
    state: &mut RunState,
    budget: usize,
    objective: &mut dyn LoopObjective<O, E>,
) -> Result<Stop, E> {
    let reserve = usize::from(optimizer.recommendation().is_some());
    let stop = loop {
        if let Some(reason) = optimizer.converged() {
            break Stop::Converged(reason);
        }
        if let Some(theta) = optimizer.wants_input_statistics()
            && let Some(statistics) = objective.input_statistics(&theta)
        {
            optimizer.tell_input_statistics(&statistics?);
        }
        let batch = optimizer.ask();
        if batch.is_empty() || state.evaluations + batch.len() + reserve > budget {
            break Stop::Budget;
        }
        let values = evaluate_batch(&batch, state, objective)?;
        optimizer.tell(&values);
        let progress = Progress {
            iteration: state.iterations,
            evaluations: state.evaluations,
            batch_best: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            best_value: state.best_value,
            note: optimizer.note(),
        };
        objective.observe(&progress, state, optimizer)?;
    };
    if let Some(theta) = optimizer.recommendation()
        && state.evaluations < budget
    {
        let values = evaluate_batch(&[theta], state, objective)?;
        let progress = Progress {
            iteration: state.iterations,
            evaluations: state.evaluations,
            batch_best: values[0],
            best_value: state.best_value,
            note: "evaluated the recommendation".into(),
        };
        objective.observe(&progress, state, optimizer)?;
    }
    Ok(stop)
}

/// Evaluates one batch, counts it, and keeps its best candidate if it beats the best.
fn evaluate_batch<O: ?Sized, E>(
    batch: &[Vec<f64>],
    state: &mut RunState,
    objective: &mut dyn LoopObjective<O, E>,
) -> Result<Vec<f64>, E> {
    let flat: Vec<f64> = batch.iter().flatten().copied().collect();
    let values = objective.evaluate(&flat)?;
    assert_eq!(values.len(), batch.len(), "one value per candidate");
    state.evaluations += batch.len();
    state.iterations += 1;
    for (theta, &value) in batch.iter().zip(&values) {
        if value > state.best_value || state.best.is_empty() {
            state.best = theta.clone();
            state.best_value = value;
        }
    }
    Ok(values)
}
