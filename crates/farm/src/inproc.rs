//! The in-process backend: the scenarios cut into one contiguous slice per thread.

use pegasus_core::{
    BackendInfo, EvalError, Evaluation, Evaluator, NoiseCache, ScenarioSet, Task, check_batch,
    slices,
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

    fn evaluate(
        &mut self,
        scenarios: &ScenarioSet,
        thetas: &[f64],
    ) -> Result<Evaluation, EvalError> {
        let candidates = check_batch(&self.task, scenarios, thetas)?;
        let m = scenarios.count;
        let ranges = slices(m, self.threads);
        let task = &self.task;
        let run = |range: std::ops::Range<usize>, cache: &mut NoiseCache| {
            let mut out = vec![0.0; candidates * range.len()];
            let steps = task.payoffs(scenarios, thetas, range.clone(), cache, &mut out);
            (range, out, steps)
        };
        let parts: Vec<_> = if ranges.len() == 1 {
            vec![run(ranges[0].clone(), &mut self.caches[0])]
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = ranges
                    .into_iter()
                    .zip(self.caches.iter_mut())
                    .map(|(range, cache)| scope.spawn(move || run(range, cache)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("a rollout thread panicked"))
                    .collect()
            })
        };

        // Gather the slices into one candidate-major table, then the shared reduction.
        let mut payoffs = vec![0.0; candidates * m];
        let mut steps = 0;
        for (range, out, part_steps) in parts {
            let len = range.len();
            for c in 0..candidates {
                payoffs[c * m + range.start..c * m + range.end]
                    .copy_from_slice(&out[c * len..(c + 1) * len]);
            }
            steps += part_steps;
        }
        Ok(Evaluation::from_payoffs(m, payoffs, steps))
    }
}
