//! The one run loop: ask → evaluate → tell → record → stop?

use crate::Optimizer;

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
#[derive(Clone, Debug, PartialEq, Eq)]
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

/// The result of a run: the best candidate evaluated, not merely the last one.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    /// The best parameters evaluated.
    pub best: Vec<f64>,
    /// Their value.
    pub best_value: f64,
    /// Objective evaluations used.
    pub evaluations: usize,
    /// Batches evaluated.
    pub iterations: usize,
    /// Why the run ended.
    pub stop: Stop,
}

/// The objective as the loop sees it: flat `K × dim` candidates in, K values out.
pub type BatchObjective<'a, E> = dyn FnMut(&[f64]) -> Result<Vec<f64>, E> + 'a;

/// Runs `optimizer` on `evaluate` (flat `K × dim` candidates in, K values out;
/// larger is better) for at most `budget` evaluations, calling `observe` after every
/// batch. A batch that would exceed the budget is not evaluated. Ties keep the
/// earlier candidate, so the outcome is a function of the values alone.
pub fn run<E>(
    optimizer: &mut dyn Optimizer,
    evaluate: &mut BatchObjective<'_, E>,
    budget: usize,
    observe: &mut dyn FnMut(&Progress),
) -> Result<Outcome, E> {
    let mut best: Option<(Vec<f64>, f64)> = None;
    let mut evaluations = 0;
    let mut iterations = 0;
    let stop = loop {
        if let Some(reason) = optimizer.converged() {
            break Stop::Converged(reason);
        }
        let batch = optimizer.ask();
        if batch.is_empty() || evaluations + batch.len() > budget {
            break Stop::Budget;
        }
        let flat: Vec<f64> = batch.iter().flatten().copied().collect();
        let values = evaluate(&flat)?;
        assert_eq!(values.len(), batch.len(), "one value per candidate");
        evaluations += batch.len();
        iterations += 1;

        let mut batch_best = f64::NEG_INFINITY;
        for (theta, &value) in batch.iter().zip(&values) {
            batch_best = batch_best.max(value);
            if best.as_ref().is_none_or(|(_, v)| value > *v) {
                best = Some((theta.clone(), value));
            }
        }
        optimizer.tell(&values);
        observe(&Progress {
            iteration: iterations,
            evaluations,
            batch_best,
            best_value: best.as_ref().map_or(f64::NEG_INFINITY, |(_, v)| *v),
            note: optimizer.note(),
        });
    };
    let (best, best_value) = best.unwrap_or_else(|| (optimizer.start().to_vec(), f64::NAN));
    Ok(Outcome {
        best,
        best_value,
        evaluations,
        iterations,
        stop,
    })
}
