//! A piece computed through the local backend in slices of about 20 ms, so that a
//! rank can answer messages and send heartbeats between them however long the piece.

use std::ops::Range;
use std::time::{Duration, Instant};

use pegasus_core::reduction::MAX_PIECE_LEVEL;
use pegasus_core::{EvalError, Evaluator, Quantity, ScenarioSet, TreeMerger};

/// How long one slice should take.
const TARGET: Duration = Duration::from_millis(20);

/// Learns the slice size that takes about [`TARGET`] and keeps it across pieces.
#[derive(Debug, Default)]
pub(crate) struct Pacer {
    level: u32,
}

/// One batch's work as a local backend sees it.
pub(crate) struct Work<'a> {
    pub what: Quantity,
    pub scenarios: &'a ScenarioSet,
    pub thetas: &'a [f64],
}

impl Pacer {
    /// Computes the next slice of `rest` (whose start lies on the grid of its size)
    /// into `into` and moves `rest`'s start past it; returns the steps simulated.
    pub fn step(
        &mut self,
        local: &mut dyn Evaluator,
        work: &Work<'_>,
        rest: &mut Range<u64>,
        into: &mut TreeMerger,
    ) -> Result<u64, EvalError> {
        let mut level = self.level;
        if rest.start > 0 {
            level = level.min(rest.start.trailing_zeros());
        }
        let end = rest.start.saturating_add(1 << level).min(rest.end);
        let slice = rest.start as usize..end as usize;
        let started = Instant::now();
        let steps = local.compute_range(work.what, work.scenarios, work.thetas, slice, into)?;
        let took = started.elapsed();
        if took < TARGET / 2 && self.level < MAX_PIECE_LEVEL + 8 {
            self.level += 1;
        } else if took > TARGET * 2 && self.level > 0 {
            self.level -= 1;
        }
        rest.start = end;
        Ok(steps)
    }
}
