//! The in-process backend: the scenarios cut into pieces that threads take on demand,
//! each its own contiguous share first.

use std::ops::Range;
use std::sync::Mutex;

use pegasus_core::reduction::{Node, reduce};
use pegasus_core::{
    BackendInfo, EvalError, Evaluator, NodeId, NoiseCache, PieceQueues, Quantity, ScenarioSet,
    Task, TreeMerger, check_batch, piece_level, pieces,
};

/// Evaluates batches on the calling thread (`threads = 1`) or on scoped threads,
/// each with its noise cache, scheduled by [`PieceQueues`].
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

    fn compute_range(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        range: Range<usize>,
        into: &mut TreeMerger,
    ) -> Result<u64, EvalError> {
        let candidates = check_batch(&self.task, scenarios, thetas)?;
        let m = scenarios.count as u64;
        let rows = what.rows(&self.task, candidates);
        let range = range.start as u64..range.end as u64;
        let level = piece_level(&range, m, self.threads);
        let queues = Mutex::new(PieceQueues::new(pieces(&range, level), self.threads));
        let task = &self.task;
        let queues = &queues;
        let work = |thread: usize, cache: &mut NoiseCache| {
            let mut nodes = Vec::new();
            let mut values = Vec::new();
            let mut steps = 0;
            loop {
                let next = queues.lock().map(|mut q| q.next(thread));
                let Ok(Some(index)) = next else {
                    break;
                };
                let id = NodeId { level, index };
                let span = id.range(m);
                let span = span.start as usize..span.end as usize;
                values.clear();
                values.resize(rows * span.len(), 0.0);
                steps += what.compute(pegasus_core::BatchRange {
                    task,
                    scenarios,
                    thetas,
                    range: span.clone(),
                    cache,
                    out: &mut values,
                    after_scenario: &mut || {},
                });
                nodes.push((id, reduce(&values, rows, span.start as u64, id, m)));
            }
            (nodes, steps)
        };
        let parts: Vec<(Vec<Node>, u64)> = if self.threads == 1 {
            vec![work(0, &mut self.caches[0])]
        } else {
            std::thread::scope(|scope| {
                let handles: Vec<_> = self
                    .caches
                    .iter_mut()
                    .enumerate()
                    .map(|(thread, cache)| scope.spawn(move || work(thread, cache)))
                    .collect();
                handles
                    .into_iter()
                    .map(|h| h.join().expect("a rollout thread panicked"))
                    .collect()
            })
        };
        let mut steps = 0;
        for (nodes, part_steps) in parts {
            for (id, cells) in nodes {
                into.insert(id, cells)
                    .map_err(|e| EvalError::Backend(Box::new(e)))?;
            }
            steps += part_steps;
        }
        Ok(steps)
    }
}
