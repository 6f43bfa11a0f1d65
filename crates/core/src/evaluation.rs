//! The evaluator interface every backend implements; the reduction they share is
//! [`crate::reduction`]'s.

use std::ops::Range;

use crate::reduction::{Reduced, TreeMerger};
use crate::scenario::ScenarioSet;
use crate::statistics::ObservationStatistics;
use crate::task::Task;

/// What a backend computes for every scenario, reduced over scenarios per candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Each candidate's payoff: K rows, by [`Task::payoffs`].
    Payoffs,
    /// One candidate's observation statistics: [`ObservationStatistics::rows`] rows,
    /// by [`Task::observation_statistics`].
    ObservationStatistics,
}

impl Quantity {
    /// Rows per scenario for `candidates` candidates of `task`.
    pub fn rows(self, task: &Task, candidates: usize) -> usize {
        match self {
            Quantity::Payoffs => candidates,
            Quantity::ObservationStatistics => {
                ObservationStatistics::rows(task.policy().input_dim())
            }
        }
    }

    /// Computes the rows of the scenarios of `request.range` into `request.out`,
    /// calling `after_scenario` as each is done; returns the steps simulated.
    pub fn compute(self, request: crate::BatchRange<'_>) -> u64 {
        match self {
            Quantity::Payoffs => request.task.environment().payoffs(request),
            Quantity::ObservationStatistics => {
                let crate::BatchRange {
                    task,
                    scenarios,
                    thetas,
                    range,
                    out,
                    after_scenario,
                    ..
                } = request;
                task.observation_statistics(scenarios, thetas, range, out, after_scenario);
                0
            }
        }
    }
}

/// A backend that computes V̂ for batches of candidates: in-process serial or threads,
/// the iceoryx2 farm, MPI. A backend only computes the tree nodes of a range of
/// scenarios ([`Evaluator::compute_range`]); the checks and the reduction are this
/// trait's own methods, the same for every backend, so every backend gives the same
/// f64s.
pub trait Evaluator {
    /// The task being evaluated.
    fn task(&self) -> &Task;

    /// Backend name and parallelism, for reports.
    fn backend(&self) -> BackendInfo;

    /// Computes `what` on the scenarios `range` of `scenarios` for the candidates
    /// `thetas` (checked by the caller: whole candidates, a non-empty set) and merges
    /// the nodes into `into` (a tree over `scenarios`); returns the steps simulated.
    /// `range`'s ends lie on the grid of [`crate::piece_level`]`(range, m, 1)`.
    fn compute_range(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        range: Range<usize>,
        into: &mut TreeMerger,
    ) -> Result<u64, EvalError>;

    /// The `what` of every scenario of `scenarios` for the candidates `thetas`,
    /// reduced, with the steps simulated.
    fn compute(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<(Reduced, u64), EvalError> {
        let candidates = check_batch(self.task(), scenarios, thetas)?;
        let m = scenarios.count;
        let mut merger = TreeMerger::new(what.rows(self.task(), candidates), m as u64);
        let steps = self.compute_range(what, scenarios, thetas, 0..m, &mut merger)?;
        let root = merger.root().ok_or(EvalError::Incomplete)?;
        Ok((Reduced::new(m as u64, root.to_vec()), steps))
    }

    /// V̂ of each candidate in `thetas` (`K × dim` numbers, one candidate after another)
    /// on `scenarios`, with its standard error. An empty batch has no values.
    fn evaluate(
        &mut self,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<Evaluation, EvalError> {
        let candidates = check_batch(self.task(), scenarios, thetas)?;
        if candidates == 0 {
            return Ok(Evaluation::from_reduced(
                &Reduced::new(scenarios.count as u64, Vec::new()),
                0,
            ));
        }
        let (reduced, steps) = self.compute(Quantity::Payoffs, scenarios, thetas)?;
        Ok(Evaluation::from_reduced(&reduced, steps))
    }

    /// The statistics of the observations one candidate θ visits on `scenarios`,
    /// computed per scenario wherever the backend runs rollouts.
    fn observation_statistics(
        &mut self,
        scenarios: &ScenarioSet,
        theta: &[f64],
    ) -> Result<ObservationStatistics, EvalError> {
        check_candidate(self.task(), scenarios, theta)?;
        let n = self.task().policy().input_dim();
        let (reduced, _) = self.compute(Quantity::ObservationStatistics, scenarios, theta)?;
        Ok(ObservationStatistics::from_reduced(n, &reduced))
    }

    /// Where the time of the last batch went, for backends that can tell.
    fn last_timing(&self) -> Option<BatchTiming> {
        None
    }

    /// Workers that died or hung and were replaced so far (their work was re-run).
    fn failures(&self) -> usize {
        0
    }
}

/// The wall time of a batch, and how much of it the slowest worker spent computing:
/// the difference is the backend's overhead (messaging, waking, gathering).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BatchTiming {
    /// From sending the batch to having every result.
    pub wall: std::time::Duration,
    /// The longest a single worker computed.
    pub compute: std::time::Duration,
    /// Bytes the coordinator sent and received for the batch (requests and partial
    /// results; a broadcast counts once per receiving rank).
    pub bytes: u64,
    /// Messages the coordinator sent and received for the batch, counted as
    /// [`BatchTiming::bytes`] are: what a network's latency is paid on.
    pub messages: u64,
}

/// A backend's name and how many threads or processes it uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BackendInfo {
    /// `inproc`, `farm`, `mpi`.
    pub name: &'static str,
    /// Threads (in-process), worker processes (farm) or ranks (mpi).
    pub workers: usize,
}

/// Why a batch could not be evaluated.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EvalError {
    /// The batch is not a whole number of candidates.
    #[error("a batch of {len} numbers is not a whole number of candidates of {dim} parameters")]
    BatchShape {
        /// Numbers in the batch.
        len: usize,
        /// Parameters per candidate.
        dim: usize,
    },
    /// An empty scenario set.
    #[error("the scenario set is empty: at least 1 scenario is needed")]
    NoScenarios,
    /// The backend returned without every scenario's result.
    #[error("the backend returned before every scenario was computed")]
    Incomplete,
    /// The backend failed (processes, shared memory, ...).
    #[error(transparent)]
    Backend(Box<dyn std::error::Error + Send + Sync>),
}

/// Checks that `thetas` is a whole number of candidates for `task` (K = 0, an empty
/// batch, is allowed and evaluates to no values) and that `scenarios` is not empty;
/// returns K.
pub fn check_batch(
    task: &Task,
    scenarios: &ScenarioSet,
    thetas: &[f64],
) -> Result<usize, EvalError> {
    let dim = task.dim();
    if !thetas.len().is_multiple_of(dim) {
        return Err(EvalError::BatchShape {
            len: thetas.len(),
            dim,
        });
    }
    if scenarios.count == 0 {
        return Err(EvalError::NoScenarios);
    }
    Ok(thetas.len() / dim)
}

/// Checks that `theta` is exactly one candidate for `task` and `scenarios` not empty.
pub fn check_candidate(
    task: &Task,
    scenarios: &ScenarioSet,
    theta: &[f64],
) -> Result<(), EvalError> {
    match check_batch(task, scenarios, theta)? {
        1 => Ok(()),
        _ => Err(EvalError::BatchShape {
            len: theta.len(),
            dim: task.dim(),
        }),
    }
}

/// A payoff that is NaN or ±∞: reported, never averaged in.
#[derive(Clone, Copy, Debug, PartialEq, thiserror::Error)]
#[error("candidate {candidate} has the non-finite payoff {payoff} on scenario {scenario}")]
pub struct Fault {
    /// Index of the candidate in its batch.
    pub candidate: usize,
    /// Index of the scenario in its set.
    pub scenario: usize,
    /// The payoff.
    pub payoff: f64,
}

/// The result of one batch: V̂ per candidate and its standard error.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    values: Vec<f64>,
    standard_errors: Vec<Option<f64>>,
    faults: Vec<Fault>,
    steps: u64,
}

impl Evaluation {
    /// The values of a batch's reduced payoffs (one row per candidate). A candidate
    /// with a non-finite payoff gets no value; its first such scenario is recorded as
    /// its [`Fault`].
    pub fn from_reduced(reduced: &Reduced, steps: u64) -> Evaluation {
        let candidates = reduced.rows();
        let faults = (0..candidates)
            .filter_map(|c| {
                let (scenario, payoff) = reduced.cell(c).fault?;
                Some(Fault {
                    candidate: c,
                    scenario: scenario as usize,
                    payoff,
                })
            })
            .collect();
        Evaluation {
            values: (0..candidates).map(|c| reduced.mean(c)).collect(),
            standard_errors: (0..candidates).map(|c| reduced.standard_error(c)).collect(),
            faults,
            steps,
        }
    }

    /// The values of a whole table of payoffs (`K × scenarios`, candidate-major),
    /// through the same reduction as every backend's.
    pub fn from_payoffs(scenarios: usize, payoffs: Vec<f64>, steps: u64) -> Evaluation {
        assert!(scenarios > 0 && payoffs.len().is_multiple_of(scenarios));
        let rows = payoffs.len() / scenarios;
        Evaluation::from_reduced(&Reduced::of_table(rows, scenarios as u64, &payoffs), steps)
    }

    /// V̂ of every candidate, or the first fault if any candidate has one.
    pub fn values(&self) -> Result<&[f64], Fault> {
        match self.faults.first() {
            Some(fault) => Err(*fault),
            None => Ok(&self.values),
        }
    }

    /// V̂ of every candidate, with `faulted` standing in for the candidates that have a
    /// fault (an optimizer passes −∞: such a policy is worse than any other).
    pub fn values_or(&self, faulted: f64) -> Vec<f64> {
        self.values
            .iter()
            .map(|&v| if v.is_nan() { faulted } else { v })
            .collect()
    }

    /// The candidates with a non-finite payoff, with the first such scenario of each.
    pub fn faults(&self) -> &[Fault] {
        &self.faults
    }

    /// Candidates in the batch.
    pub fn candidates(&self) -> usize {
        self.values.len()
    }

    /// The standard error of candidate `c`'s V̂ (the sample standard deviation of its
    /// payoffs over √m); `None` with fewer than two scenarios or with a fault.
    pub fn standard_error(&self, c: usize) -> Option<f64> {
        self.standard_errors[c]
    }

    /// Steps simulated for the whole batch.
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reports_faults_and_values() {
        let payoffs = vec![1.0, 2.0, 3.0, 1.0, f64::INFINITY, f64::NAN];
        let evaluation = Evaluation::from_payoffs(3, payoffs, 6);
        assert_eq!(evaluation.candidates(), 2);
        assert_eq!(
            evaluation.values_or(f64::NEG_INFINITY),
            vec![2.0, f64::NEG_INFINITY]
        );
        let fault = evaluation.values().unwrap_err();
        assert_eq!((fault.candidate, fault.scenario), (1, 1));
        assert_eq!(
            fault.to_string(),
            "candidate 1 has the non-finite payoff inf on scenario 1"
        );
        assert_eq!(evaluation.standard_error(0), Some(1.0 / 3f64.sqrt()));
        assert_eq!(evaluation.standard_error(1), None);
    }

    #[test]
    fn the_order_of_summation_is_the_tree_s() {
        // Pairwise: (1e16 + 1) + (1 − 1e16) is 0 in f64; (1e16 − 1e16) + 2 would be 2.
        let evaluation = Evaluation::from_payoffs(4, vec![1e16, 1.0, 1.0, -1e16], 0);
        assert_eq!(evaluation.values().unwrap()[0], 0.0);
        let evaluation = Evaluation::from_payoffs(4, vec![1e16, -1e16, 1.0, 1.0], 0);
        assert_eq!(evaluation.values().unwrap()[0], 0.5);
    }
}
