//! Rank 0's side: the [`Evaluator`] over all ranks.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mpi::topology::{Communicator, SimpleCommunicator};
use pegasus_core::{
    BackendInfo, BatchTiming, EvalError, Evaluator, NodeId, PieceQueues, Quantity, ScenarioSet,
    Task, TaskSpec, TreeMerger, check_batch, piece_level, pieces,
};

use super::pace::{Pacer, Work};
use super::wire::{Command, Idle, ToRank, ToRoot, broadcast, send, try_receive};
use super::{MpiError, poison};
use crate::protocol::probe_payoffs;

/// How long ranks may take to build their local backends.
const STARTUP: Duration = Duration::from_secs(60);
/// Pieces each rank holds at a time: one it computes, one queued behind it, so it
/// never waits for rank 0's answer.
const AHEAD: usize = 2;

/// The MPI backend on rank 0: every rank, this one included, computes the pieces it
/// is dealt (its own share first, then pieces taken over from the rank with the
/// most left) with its local backend, and sends back each piece's tree nodes.
pub struct Ranks {
    world: SimpleCommunicator,
    size: i32,
    local: Box<dyn Evaluator>,
    stall: Duration,
    batches: u64,
    pacer: Pacer,
    last_timing: Option<BatchTiming>,
    /// When each rank was last heard from.
    heard: Vec<Instant>,
}

impl std::fmt::Debug for Ranks {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Ranks").field("size", &self.size).finish()
    }
}

impl Ranks {
    /// Sends the task spec to every rank, which builds its local backend, and waits
    /// until all are ready with the same task (their probe payoffs equal `local`'s).
    /// A rank silent for longer than `stall` while it computes is taken for lost.
    pub fn open(
        spec: &TaskSpec,
        local: Box<dyn Evaluator>,
        stall: Duration,
    ) -> Result<Ranks, MpiError> {
        if OPEN.swap(true, Ordering::SeqCst) {
            return Err(MpiError::AlreadyOpen);
        }
        let world = SimpleCommunicator::world();
        let size = world.size();
        let mut heard = vec![Instant::now(); size as usize];
        let open = Command::Open {
            spec: spec.to_json(),
        };
        let started = Instant::now();
        broadcast(&world, Some(&open), &mut || {
            listen(&world, &mut heard, started, stall)
        })
        .inspect_err(|_| poison())?;
        let probe = probe_payoffs(local.task());
        let mut ready = vec![false; size as usize];
        ready[0] = true;
        let mut hosts = vec![String::new(); size as usize];
        hosts[0] = super::this_host();
        let deadline = Instant::now() + STARTUP;
        let mut idle = Idle::in_batch();
        while ready.iter().any(|r| !r) {
            match try_receive::<ToRoot>(&world, None).inspect_err(|_| poison())? {
                Some((
                    ToRoot::Ready {
                        probe: theirs,
                        dim,
                        host,
                    },
                    from,
                )) => {
                    let same = theirs[0].to_bits() == probe[0].to_bits()
                        && theirs[1].to_bits() == probe[1].to_bits();
                    if !same || dim as usize != local.task().dim() {
                        poison();
                        return Err(MpiError::TaskMismatch {
                            rank: from,
                            detail: format!(
                                "{dim} parameters and probe payoffs {theirs:?}, rank 0's {} and {probe:?}",
                                local.task().dim()
                            ),
                        });
                    }
                    ready[from as usize] = true;
                    hosts[from as usize] = host;
                }
                Some((ToRoot::Failed { message }, from)) => {
                    poison();
                    return Err(MpiError::RankFailed {
                        rank: from,
                        message,
                    });
                }
                // A waiting rank's heartbeat, or a late result of an earlier run.
                Some((ToRoot::Heartbeat | ToRoot::Done { .. }, from)) => {
                    heard[from as usize] = Instant::now();
                }
                None => idle.wait(),
            }
            if Instant::now() > deadline {
                poison();
                let missing = missing(&ready);
                return Err(MpiError::Silent {
                    ranks: missing,
                    waited: STARTUP,
                });
            }
            if let Some(signal) = pegasus_core::stop_requested() {
                poison();
                return Err(MpiError::Interrupted {
                    signal,
                    waiting: missing(&ready),
                });
            }
        }
        super::know_hosts(hosts);
        Ok(Ranks {
            world,
            size,
            local,
            stall,
            batches: 0,
            pacer: Pacer::default(),
            last_timing: None,
            heard,
        })
    }

    /// Sends `command` to every rank, reading their messages while it waits.
    fn broadcast(&mut self, command: &Command) -> Result<(), MpiError> {
        let started = Instant::now();
        let (world, heard, stall) = (&self.world, &mut self.heard, self.stall);
        broadcast(world, Some(command), &mut || {
            listen(world, heard, started, stall)
        })?;
        Ok(())
    }

    /// One batch over all ranks; see [`Ranks`].
    fn run_batch(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        range: Range<u64>,
        into: &mut TreeMerger,
    ) -> Result<u64, MpiError> {
        let m = scenarios.count as u64;
        let started = Instant::now();
        let (bytes_before, messages_before) =
            (super::wire::bytes_moved(), super::wire::messages_moved());
        self.batches += 1;
        let batch = self.batches;
        let level = piece_level(&range, m, self.size as usize);
        let all = pieces(&range, level);
        self.broadcast(&Command::Batch {
            id: batch,
            statistics: what == Quantity::ObservationStatistics,
            scenarios: *scenarios,
            level,
            thetas: thetas.to_vec(),
        })?;
        let mut ledger = Ledger::new(batch, all.clone(), self.size as usize);
        for rank in 1..ledger.ranks() {
            for _ in 0..AHEAD {
                ledger.deal(&self.world, rank);
            }
        }
        let mut left = (all.end - all.start) as usize;
        let mut steps = 0;
        // Rank 0's piece under way: the scenarios left of it, and since when.
        let mut mine: Option<(Range<u64>, Instant)> = None;
        let work = Work {
            what,
            scenarios,
            thetas,
        };
        let mut idle = Idle::in_batch();
        let mut looked = Instant::now();
        while left > 0 {
            // Back from a long slice (or descheduled): the others' messages may still
            // be on their way, so nobody is blamed for the time this rank was away.
            if looked.elapsed() > self.stall / 4 {
                ledger.heard.fill(Instant::now());
            }
            looked = Instant::now();
            let taken = self.take_messages(&mut ledger, level, m, into)?;
            if taken.messages > 0 {
                idle.reset();
            }
            (left, steps) = (left - taken.pieces, steps + taken.steps);
            self.check_ranks(&ledger)?;
            // Rank 0's own share, a slice at a time between the messages.
            if mine.is_none() {
                mine = ledger
                    .queues
                    .next(0)
                    .map(|index| (NodeId { level, index }.range(m), Instant::now()));
            }
            match &mut mine {
                Some((rest, since)) => {
                    steps += self.pacer.step(self.local.as_mut(), &work, rest, into)?;
                    if rest.start == rest.end {
                        ledger.computing[0] += since.elapsed();
                        left -= 1;
                        mine = None;
                    }
                }
                None => idle.wait(),
            }
        }
        self.last_timing = Some(BatchTiming {
            wall: started.elapsed(),
            compute: ledger.computing.iter().copied().max().unwrap_or_default(),
            bytes: super::wire::bytes_moved() - bytes_before,
            messages: super::wire::messages_moved() - messages_before,
        });
        Ok(steps)
    }

    /// Reads every message that has arrived: a finished piece of this batch is merged
    /// and its rank dealt the next; a rank that failed ends the batch.
    fn take_messages(
        &mut self,
        ledger: &mut Ledger,
        level: u32,
        m: u64,
        into: &mut TreeMerger,
    ) -> Result<Taken, MpiError> {
        let mut taken = Taken::default();
        while let Some((message, from)) = try_receive::<ToRoot>(&self.world, None)? {
            taken.messages += 1;
            let rank = from as usize;
            ledger.heard[rank] = Instant::now();
            match message {
                ToRoot::Done {
                    batch: b,
                    index,
                    nodes,
                    steps: s,
                    compute_nanos,
                } if b == ledger.batch => {
                    take_piece(into, level, m, index, nodes, from)?;
                    ledger.out[rank] = ledger.out[rank].saturating_sub(1);
                    taken.pieces += 1;
                    taken.steps += s;
                    ledger.computing[rank] += Duration::from_nanos(compute_nanos);
                    ledger.deal(&self.world, rank);
                }
                ToRoot::Heartbeat | ToRoot::Done { .. } => {}
                ToRoot::Failed { message } => {
                    return Err(MpiError::RankFailed {
                        rank: from,
                        message,
                    });
                }
                ToRoot::Ready { .. } => {
                    return Err(MpiError::Wire {
                        rank: from,
                        detail: "ready twice".into(),
                    });
                }
            }
        }
        Ok(taken)
    }

    /// Ends the batch if a rank with pieces out has been silent past the stall
    /// timeout, or if this process was told to stop.
    fn check_ranks(&self, ledger: &Ledger) -> Result<(), MpiError> {
        let silent: Vec<i32> = ledger
            .waiting()
            .into_iter()
            .filter(|&r| ledger.heard[r as usize].elapsed() > self.stall)
            .collect();
        if !silent.is_empty() {
            return Err(MpiError::Silent {
                ranks: silent,
                waited: self.stall,
            });
        }
        if let Some(signal) = pegasus_core::stop_requested() {
            let waiting = ledger.waiting();
            return Err(MpiError::Interrupted { signal, waiting });
        }
        Ok(())
    }
}

/// What one look at the messages brought.
#[derive(Default)]
struct Taken {
    messages: usize,
    /// Pieces of this batch finished, and their steps.
    pieces: usize,
    steps: u64,
}

/// Where one batch stands with each rank: its queue of pieces, the pieces dealt and
/// not yet answered, whether it was told there are no more, when it was last heard,
/// and the time it spent computing.
struct Ledger {
    batch: u64,
    queues: PieceQueues,
    out: Vec<usize>,
    finished: Vec<bool>,
    heard: Vec<Instant>,
    computing: Vec<Duration>,
}

impl Ledger {
    fn new(batch: u64, all: Range<u64>, ranks: usize) -> Ledger {
        Ledger {
            batch,
            queues: PieceQueues::new(all, ranks),
            out: vec![0; ranks],
            finished: vec![false; ranks],
            heard: vec![Instant::now(); ranks],
            computing: vec![Duration::ZERO; ranks],
        }
    }

    fn ranks(&self) -> usize {
        self.out.len()
    }

    /// Sends `rank` its next piece, or, once, that there are no more.
    fn deal(&mut self, world: &SimpleCommunicator, rank: usize) {
        if self.finished[rank] {
            return;
        }
        let batch = self.batch;
        match self.queues.next(rank) {
            Some(index) => {
                self.out[rank] += 1;
                send(world, rank as i32, &ToRank::Piece { batch, index });
            }
            None => {
                self.finished[rank] = true;
                send(world, rank as i32, &ToRank::NoMore { batch });
            }
        }
    }

    /// The other ranks with pieces out.
    fn waiting(&self) -> Vec<i32> {
        (1..self.ranks())
            .filter(|&r| self.out[r] > 0)
            .map(|r| r as i32)
            .collect()
    }
}

/// Takes in the nodes of piece `index` that `from` computed: each inside the piece,
/// together covering it.
fn take_piece(
    into: &mut TreeMerger,
    level: u32,
    m: u64,
    index: u64,
    nodes: Vec<(NodeId, Vec<pegasus_core::Cell>)>,
    from: i32,
) -> Result<(), MpiError> {
    let piece = NodeId { level, index }.range(m);
    let mut covered = 0;
    for (id, _) in &nodes {
        let r = id.range(m);
        if r.start < piece.start || r.end > piece.end || r.start >= r.end {
            return Err(MpiError::Wire {
                rank: from,
                detail: format!("a node outside piece {index}"),
            });
        }
        covered += r.end - r.start;
    }
    if covered != piece.end - piece.start {
        return Err(MpiError::Wire {
            rank: from,
            detail: format!("nodes that do not cover piece {index}"),
        });
    }
    for (id, cells) in nodes {
        into.insert(id, cells).map_err(|e| MpiError::Wire {
            rank: from,
            detail: e.to_string(),
        })?;
    }
    Ok(())
}

/// What rank 0 does while a broadcast is under way: reads the ranks' messages
/// (heartbeats of ranks that wait for it, a failure), and gives up once the
/// broadcast has taken longer than `stall`, naming the ranks not heard from.
fn listen(
    world: &SimpleCommunicator,
    heard: &mut [Instant],
    started: Instant,
    stall: Duration,
) -> Result<(), MpiError> {
    while let Some((message, from)) = try_receive::<ToRoot>(world, None)? {
        heard[from as usize] = Instant::now();
        if let ToRoot::Failed { message } = message {
            return Err(MpiError::RankFailed {
                rank: from,
                message,
            });
        }
    }
    if let Some(signal) = pegasus_core::stop_requested() {
        return Err(MpiError::Interrupted {
            signal,
            waiting: Vec::new(),
        });
    }
    if started.elapsed() > stall {
        let ranks = (1..heard.len())
            .filter(|&r| heard[r].elapsed() > stall)
            .map(|r| r as i32)
            .collect();
        return Err(MpiError::Silent {
            ranks,
            waited: stall,
        });
    }
    Ok(())
}

fn missing(ready: &[bool]) -> Vec<i32> {
    (0..ready.len())
        .filter(|&r| !ready[r])
        .map(|r| r as i32)
        .collect()
}

impl Evaluator for Ranks {
    fn task(&self) -> &Task {
        self.local.task()
    }

    fn backend(&self) -> BackendInfo {
        // Ranks × each rank's threads or farm workers (every rank has rank 0's).
        BackendInfo {
            name: "mpi",
            workers: self.size as usize * self.local.backend().workers,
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
        check_batch(self.task(), scenarios, thetas)?;
        let range = range.start as u64..range.end as u64;
        self.run_batch(what, scenarios, thetas, range, into)
            .inspect_err(|_| poison())
            .map_err(|e| EvalError::Backend(Box::new(e)))
    }

    fn last_timing(&self) -> Option<BatchTiming> {
        self.last_timing
    }

    fn failures(&self) -> usize {
        self.local.failures()
    }
}

impl Drop for Ranks {
    fn drop(&mut self) {
        if !super::poisoned() && self.broadcast(&Command::Close).is_err() {
            poison();
        }
        OPEN.store(false, Ordering::SeqCst);
    }
}

/// Whether a [`Ranks`] is open: the ranks serve one at a time.
static OPEN: AtomicBool = AtomicBool::new(false);
