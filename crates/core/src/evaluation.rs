//! The evaluator interface every backend implements, and the one reduction they share.

use std::ops::Range;

use crate::scenario::ScenarioSet;
use crate::statistics::ObservationStatistics;
use crate::task::Task;

/// What a backend computes for every scenario: the rows of a [`ScenarioTable`].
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

    /// Computes the rows of the scenarios `range` into `out` (`rows × range.len()`),
    /// calling `after_scenario` as each is done; returns the steps simulated.
    #[allow(clippy::too_many_arguments)]
    pub fn compute(
        self,
        task: &Task,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        range: Range<usize>,
        cache: &mut crate::NoiseCache,
        out: &mut [f64],
        after_scenario: &mut dyn FnMut(),
    ) -> u64 {
        match self {
            Quantity::Payoffs => {
                task.payoffs_reporting(scenarios, thetas, range, cache, out, after_scenario)
            }
            Quantity::ObservationStatistics => {
                task.observation_statistics(scenarios, thetas, range, out, after_scenario);
                0
            }
        }
    }
}

/// A backend that computes V̂ for batches of candidates: in-process serial or threads,
/// the iceoryx2 farm, MPI. A backend only computes tables ([`Evaluator::compute`]);
/// the checks and the reductions are this trait's own methods, the same for every
/// backend, so every backend gives the same f64s.
pub trait Evaluator {
    /// The task being evaluated.
    fn task(&self) -> &Task;

    /// Backend name and parallelism, for reports.
    fn backend(&self) -> BackendInfo;

    /// The `what` of every scenario of `scenarios` for the candidates `thetas`
    /// (checked: a whole, non-zero number of candidates, a non-empty set), gathered
    /// into one table, with the steps simulated.
    fn compute(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<(ScenarioTable, u64), EvalError>;

    /// V̂ of each candidate in `thetas` (`K × dim` numbers, one candidate after another)
    /// on `scenarios`, with every per-scenario payoff. An empty batch has no values.
    fn evaluate(
        &mut self,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<Evaluation, EvalError> {
        let candidates = check_batch(self.task(), scenarios, thetas)?;
        if candidates == 0 {
            return Ok(Evaluation::from_payoffs(scenarios.count, Vec::new(), 0));
        }
        let (table, steps) = self.compute(Quantity::Payoffs, scenarios, thetas)?;
        Ok(Evaluation::from_payoffs(
            scenarios.count,
            table.into_inner(),
            steps,
        ))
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
        let (table, _) = self.compute(Quantity::ObservationStatistics, scenarios, theta)?;
        Ok(ObservationStatistics::from_table(
            n,
            scenarios.count,
            &table.into_inner(),
        ))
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
    /// From sending the batch to having every payoff.
    pub wall: std::time::Duration,
    /// The longest a single worker computed.
    pub compute: std::time::Duration,
}

/// A backend's name and how many threads or processes it uses.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BackendInfo {
    /// `inproc`, `farm`, ...
    pub name: &'static str,
    /// Threads (in-process) or worker processes (farm).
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

/// A table of `rows × m` numbers per scenario set (payoffs: one row per candidate;
/// statistics: one row per sum), filled piece by piece from the contiguous ranges that
/// threads or workers computed. Where a number lands depends only on its row and
/// scenario, so the gathering order cannot change the table.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioTable {
    rows: usize,
    m: usize,
    data: Vec<f64>,
}

impl ScenarioTable {
    /// A zeroed table of `rows` rows over `m` scenarios.
    pub fn new(rows: usize, m: usize) -> ScenarioTable {
        ScenarioTable {
            rows,
            m,
            data: vec![0.0; rows * m],
        }
    }

    /// Stores `piece` (`rows × range.len()`, row-major) at the scenarios `range`.
    ///
    /// # Panics
    /// If the piece does not fit: callers check pieces that come from outside.
    pub fn put(&mut self, range: Range<usize>, piece: &[f64]) {
        let len = range.len();
        assert!(
            range.end <= self.m && piece.len() == self.rows * len,
            "piece size"
        );
        for r in 0..self.rows {
            self.data[r * self.m + range.start..r * self.m + range.end]
                .copy_from_slice(&piece[r * len..(r + 1) * len]);
        }
    }

    /// The numbers, row-major.
    pub fn into_inner(self) -> Vec<f64> {
        self.data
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

/// The result of one batch: V̂ per candidate and the payoffs behind it.
#[derive(Clone, Debug, PartialEq)]
pub struct Evaluation {
    scenarios: usize,
    payoffs: Vec<f64>,
    values: Vec<f64>,
    faults: Vec<Fault>,
    steps: u64,
}

impl Evaluation {
    /// The reduction every backend uses: per candidate, the payoffs summed in scenario
    /// order and divided by their count. `payoffs` is candidate-major,
    /// `K × scenarios`. A candidate with a non-finite payoff gets no value; the first
    /// such scenario is recorded as its [`Fault`].
    pub fn from_payoffs(scenarios: usize, payoffs: Vec<f64>, steps: u64) -> Evaluation {
        assert!(scenarios > 0 && payoffs.len().is_multiple_of(scenarios));
        let mut values = Vec::with_capacity(payoffs.len() / scenarios);
        let mut faults = Vec::new();
        for (candidate, row) in payoffs.chunks_exact(scenarios).enumerate() {
            match row.iter().position(|p| !p.is_finite()) {
                Some(scenario) => {
                    faults.push(Fault {
                        candidate,
                        scenario,
                        payoff: row[scenario],
                    });
                    values.push(f64::NAN);
                }
                None => values.push(mean_in_order(row)),
            }
        }
        Evaluation {
            scenarios,
            payoffs,
            values,
            faults,
            steps,
        }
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

    /// Candidate `c`'s payoff on every scenario, in scenario order.
    pub fn payoffs(&self, c: usize) -> &[f64] {
        &self.payoffs[c * self.scenarios..(c + 1) * self.scenarios]
    }

    /// The standard error of candidate `c`'s V̂ (the sample standard deviation of its
    /// payoffs over √m); `None` with fewer than two scenarios or with a fault.
    pub fn standard_error(&self, c: usize) -> Option<f64> {
        let mean = self.values[c];
        if self.scenarios < 2 || mean.is_nan() {
            return None;
        }
        let m = self.scenarios as f64;
        // Deviations scaled by the largest, so that payoffs near 1e154 and beyond do
        // not overflow when squared.
        let deviations = || self.payoffs(c).iter().map(|p| (p - mean).abs());
        let scale = deviations().fold(0.0, f64::max);
        if scale == 0.0 || !scale.is_finite() {
            return Some(scale);
        }
        let squares: f64 = deviations().map(|d| (d / scale) * (d / scale)).sum();
        Some(scale * (squares / (m - 1.0)).sqrt() / m.sqrt())
    }

    /// Steps simulated for the whole batch.
    pub fn steps(&self) -> u64 {
        self.steps
    }
}

/// The mean of `values`, summed strictly in order: the order is part of the invariant.
fn mean_in_order(values: &[f64]) -> f64 {
    let mut total = 0.0;
    for v in values {
        total += v;
    }
    total / values.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduces_in_scenario_order_and_reports_faults() {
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
    fn the_standard_error_of_huge_payoffs_is_finite() {
        let evaluation = Evaluation::from_payoffs(2, vec![1e154, -1e154], 0);
        let se = evaluation.standard_error(0).unwrap();
        assert!((se / 1e154 - 1.0).abs() < 1e-12, "{se}");
        let evaluation = Evaluation::from_payoffs(2, vec![1e300, -1e300], 0);
        assert!(evaluation.standard_error(0).unwrap().is_finite());
    }

    #[test]
    fn the_order_of_summation_is_fixed() {
        // 1e16 + 1 + 1 − 1e16 is 0 summed left to right, 2 in another order.
        let evaluation = Evaluation::from_payoffs(4, vec![1e16, 1.0, 1.0, -1e16], 0);
        assert_eq!(evaluation.values().unwrap()[0], 0.0);
    }
}
