//! The in-process backend: the scenarios cut into one contiguous slice per thread.

use std::ops::Range;

use pegasus_core::{
    BackendInfo, EvalError, Evaluation, Evaluator, NoiseCache, ObservationStatistics, ScenarioSet,
    ScenarioTable, Task, check_batch, check_candidate, slices,
};

/// A thread's slice and what it computed there: its numbers and a count.
type Part = (Range<usize>, (Vec<f64>, u64));

/// Evaluates batches on the calling thread (`threads = 1`) or on scoped threads,
/// each owning one contiguous slice of the scenarios and its noise cache.
#[derive(Debug)]
pub struct InProcess {
    task: Task,
    threads: usize,
    caches: Vec<NoiseCache>,
}

impl InProcess {
    /// A backend with `threads` threads (at least 1) that keeps up to `noise_budget`
    /// bytes of scenario noise between batches, shared out among the threads.
    pub fn new(task: Task, threads: usize, noise_budget: usize) -> InProcess {
        let threads = threads.max(1);
        InProcess {
            task,
            threads,
            caches: (0..threads)
                .map(|_| NoiseCache::new(noise_budget / threads))
                .collect(),
        }
    }

    /// Runs `work` on each thread's slice of `0..m` with that thread's cache, and
    /// gathers the `rows × len` pieces it returns into one table, with the summed
    /// second results.
    fn on_slices<F>(&mut self, m: usize, rows: usize, work: F) -> (ScenarioTable, u64)
    where
        F: Fn(Range<usize>, &mut NoiseCache) -> (Vec<f64>, u64) + Sync,
    {
        let ranges = slices(m, self.threads);
        let work = &work;
        let parts: Vec<Part> = if ranges.len() == 1 {
            let range = ranges[0].clone();
            vec![(range.clone(), work(range, &mut self.caches[0]))]
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = ranges
                    .into_iter()
                    .zip(self.caches.iter_mut())
                    .map(|(range, cache)| scope.spawn(move || (range.clone(), work(range, cache))))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("a rollout thread panicked"))
                    .collect()
            })
        };
        let mut table = ScenarioTable::new(rows, m);
        let mut total = 0;
        for (range, (piece, count)) in parts {
            table.put(range, &piece);
            total += count;
        }
        (table, total)
    }
}

impl Evaluator for InProcess {
    fn task(&self) -> &Task {
        &self.task
    }

    fn backend(&self) -> BackendInfo {
        BackendInfo {
            name: "inproc",
            workers: self.threads,
        }
    }

    fn evaluate(
        &mut self,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<Evaluation, EvalError> {
        let candidates = check_batch(&self.task, scenarios, thetas)?;
        let m = scenarios.count;
        if candidates == 0 {
            return Ok(Evaluation::from_payoffs(m, Vec::new(), 0));
        }
        let task = self.task.clone();
        let (table, steps) = self.on_slices(m, candidates, |range, cache| {
            let mut out = vec![0.0; candidates * range.len()];
            let steps = task.payoffs(scenarios, thetas, range, cache, &mut out);
            (out, steps)
        });
        Ok(Evaluation::from_payoffs(m, table.into_inner(), steps))
    }

    fn observation_statistics(
        &mut self,
        scenarios: &ScenarioSet,
        theta: &[f64],
    ) -> Result<ObservationStatistics, EvalError> {
        check_candidate(&self.task, scenarios, theta)?;
        let n = self.task.policy().input_dim();
        let rows = ObservationStatistics::rows(n);
        let m = scenarios.count;
        let task = self.task.clone();
        let (table, _) = self.on_slices(m, rows, |range, _| {
            let mut out = vec![0.0; rows * range.len()];
            task.observation_statistics(scenarios, theta, range, &mut out, &mut || {});
            (out, 0)
        });
        Ok(ObservationStatistics::from_table(n, m, &table.into_inner()))
    }
}
