//! Statistics of the observations a policy visits (ARS V2 normalizes by them),
//! computed per scenario and reduced along the scenario tree, so that every backend gives
//! the same bits.

use std::ops::Range;

use crate::reduction::Reduced;
use crate::scenario::ScenarioSet;
use crate::task::Task;

/// Count, sum and sum of squares of the observations θ visits on a scenario set.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservationStatistics {
    /// Observations seen (steps).
    pub count: f64,
    /// Per component, Σx.
    pub sum: Vec<f64>,
    /// Per component, Σx².
    pub sum_squares: Vec<f64>,
}

impl ObservationStatistics {
    /// Rows per scenario for observations of `n` components: the count, n sums and n
    /// sums of squares.
    pub fn rows(n: usize) -> usize {
        1 + 2 * n
    }

    /// The statistics from the reduced rows (see [`Task::observation_statistics`]).
    pub fn from_reduced(n: usize, reduced: &Reduced) -> ObservationStatistics {
        assert_eq!(reduced.rows(), Self::rows(n), "statistics rows");
        ObservationStatistics {
            count: reduced.sum(0),
            sum: (1..=n).map(|r| reduced.sum(r)).collect(),
            sum_squares: (n + 1..=2 * n).map(|r| reduced.sum(r)).collect(),
        }
    }
}

impl Task {
    /// The per-scenario statistics of the observations θ visits on the scenarios
    /// `range`, into `out` (`rows(n) × range.len()`, row-major: counts, then each
    /// component's sums, then its sums of squares), each summed in step order,
    /// calling `after_scenario` as each scenario is done (a worker's heartbeat).
    ///
    /// # Panics
    /// If θ is not one candidate or `out` has the wrong length: evaluators check.
    pub fn observation_statistics(
        &self,
        scenarios: &ScenarioSet,
        theta: &[f64],
        range: Range<usize>,
        out: &mut [f64],
        after_scenario: &mut dyn FnMut(),
    ) {
        let n = self.policy().input_dim();
        let len = range.len();
        assert_eq!(
            out.len(),
            ObservationStatistics::rows(n) * len,
            "table size"
        );
        out.fill(0.0);
        let start = range.start;
        self.episodes(
            scenarios,
            theta,
            range,
            &mut |j, step| {
                let col = j - start;
                out[col] += 1.0;
                for (i, x) in step.observation.iter().enumerate() {
                    out[(1 + i) * len + col] += x;
                    out[(1 + n + i) * len + col] += x * x;
                }
            },
            &mut |_, _| after_scenario(),
        );
    }
}
