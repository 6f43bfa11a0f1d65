//! Sizes checked against memory before anything is allocated: a flag such as
//! `--candidates 18446744073709551615` must get an error, not the OOM killer.

use std::ops::Range;

use pegasus_core::reduction::MAX_PIECE_LEVEL;
use pegasus_core::{
    BackendInfo, BatchTiming, EvalError, Evaluator, Quantity, ScenarioSet, Task, TreeMerger,
};

use crate::process::error::SessionError;

/// Copies of a piece's numbers that can be alive at once.
const TABLE_COPIES: usize = 3;
/// Tables up to this size are not checked against the available memory.
const SMALL: usize = 64 << 20;

/// Bytes of memory this machine has available (`MemAvailable`), or 8 GiB when the
/// kernel does not say.
pub fn available_memory() -> usize {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|info| {
            let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
            let kib: usize = line.split_whitespace().nth(1)?.parse().ok()?;
            kib.checked_mul(1024)
        })
        .unwrap_or(8 << 30)
}

/// Refuses a batch of `rows` numbers per scenario over `scenarios` scenarios whose
/// tables would not fit in half the available memory, naming the sizes.
pub fn check_table_fits(rows: usize, scenarios: usize, what: &str) -> Result<(), SessionError> {
    let needed = rows
        .checked_mul(scenarios)
        .and_then(|n| n.checked_mul(TABLE_COPIES * size_of::<f64>()));
    // Small tables always fit: reading /proc/meminfo would cost more than a small
    // farm batch's whole round trip.
    if needed.is_some_and(|bytes| bytes <= SMALL) {
        return Ok(());
    }
    let available = available_memory();
    match needed {
        Some(bytes) if bytes <= available / 2 => Ok(()),
        _ => Err(SessionError::TooLarge {
            what: what.to_string(),
            needed: needed.map_or("more than 2⁶⁴ bytes".into(), gib),
            available: gib(available),
        }),
    }
}

fn gib(bytes: usize) -> String {
    format!("{:.1} GiB", bytes as f64 / (1u64 << 30) as f64)
}

/// An evaluator whose every batch is first checked to fit in memory.
pub(crate) struct Guarded(pub Box<dyn Evaluator>);

impl Evaluator for Guarded {
    fn task(&self) -> &Task {
        self.0.task()
    }

    fn backend(&self) -> BackendInfo {
        self.0.backend()
    }

    fn compute_range(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        range: Range<usize>,
        into: &mut TreeMerger,
    ) -> Result<u64, EvalError> {
        let candidates = thetas.len() / self.task().dim().max(1);
        let rows = what.rows(self.task(), candidates);
        // Each thread or worker holds one piece's numbers at a time.
        let held = range.len().min(1 << MAX_PIECE_LEVEL) * self.backend().workers.max(1);
        check_table_fits(rows, held, "a batch").map_err(|e| EvalError::Backend(Box::new(e)))?;
        self.0.compute_range(what, scenarios, thetas, range, into)
    }

    fn last_timing(&self) -> Option<BatchTiming> {
        self.0.last_timing()
    }

    fn failures(&self) -> usize {
        self.0.failures()
    }
}
