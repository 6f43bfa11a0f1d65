//! The in-process backend: the scenarios cut into one contiguous slice per thread.

use std::ops::Range;

use pegasus_core::{
    BackendInfo, EvalError, Evaluator, NoiseCache, Quantity, ScenarioSet, ScenarioTable, Task,
    check_batch, slices,
};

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

    fn compute(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<(ScenarioTable, u64), EvalError> {
        let candidates = check_batch(&self.task, scenarios, thetas)?;
        let m = scenarios.count;
        let rows = what.rows(&self.task, candidates);
        let task = &self.task;
        let work = |range: Range<usize>, cache: &mut NoiseCache| {
            let mut out = vec![0.0; rows * range.len()];
            let steps = what.compute(
                task,
                scenarios,
                thetas,
                range.clone(),
                cache,
                &mut out,
                &mut || {},
            );
            (range, out, steps)
        };
        let ranges = slices(m, self.threads);
        let parts: Vec<(Range<usize>, Vec<f64>, u64)> = if ranges.len() == 1 {
            vec![work(ranges[0].clone(), &mut self.caches[0])]
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = ranges
                    .into_iter()
                    .zip(self.caches.iter_mut())
                    .map(|(range, cache)| scope.spawn(move || work(range, cache)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("a rollout thread panicked"))
                    .collect()
            })
        };
        let mut table = ScenarioTable::new(rows, m);
        let mut steps = 0;
        for (range, piece, part_steps) in parts {
            table.put(range, &piece);
            steps += part_steps;
        }
        Ok((table, steps))
    }
}
