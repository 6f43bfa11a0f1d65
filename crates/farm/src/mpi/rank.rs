//! The side of every rank but 0: build the local backend for each task spec rank 0
//! sends, compute the pieces it deals, send back their nodes.

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use mpi::topology::{Communicator, SimpleCommunicator};
use pegasus_core::{Evaluator, NodeId, Quantity, TaskSpec, TreeMerger};

use super::MpiError;
use super::pace::{Pacer, Work};
use super::wire::{Command, Idle, ToRank, ToRoot, broadcast, send, try_receive};
use crate::protocol::probe_payoffs;

/// How often a rank says it is alive, computing or waiting.
const HEARTBEAT: Duration = Duration::from_millis(100);

/// Sends [`ToRoot::Heartbeat`] every [`HEARTBEAT`] from a thread of its own, so that
/// a rank is heard from however long its local backend takes over a slice (a
/// local farm replacing a worker) and while it waits for a command (rank 0 then
/// names the ranks it has not heard from). Stops when dropped.
pub(crate) struct Heartbeat {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Heartbeat {
    pub fn start() -> Heartbeat {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::spawn(move || {
            let world = SimpleCommunicator::world();
            while !flag.load(Ordering::SeqCst) {
                std::thread::sleep(HEARTBEAT);
                send(&world, 0, &ToRoot::Heartbeat);
            }
        });
        Heartbeat {
            stop,
            thread: Some(thread),
        }
    }
}

impl Drop for Heartbeat {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Builds a rank's local backend for a task spec; `Err` holds the reason.
pub type BuildLocal<'a> = dyn FnMut(&TaskSpec) -> Result<Box<dyn Evaluator>, String> + 'a;

/// Serves rank 0 until it says the run is over. A rank that cannot go on (its task
/// spec does not build, its local backend fails) tells rank 0, which ends the job,
/// and prints its error on its own standard error.
pub fn serve_rank(build: &mut BuildLocal<'_>) -> Result<(), MpiError> {
    let world = SimpleCommunicator::world();
    let rank = world.rank();
    let _heartbeat = Heartbeat::start();
    let mut local: Option<Box<dyn Evaluator>> = None;
    let mut pacer = Pacer::default();
    // Rank 0 deals a batch's pieces as soon as it has broadcast it, so they can
    // arrive while this rank still finishes the batch before: kept for their batch.
    let mut early = VecDeque::new();
    // Told to stop (mpirun ending the job): return, so that the local backend's farm
    // is stopped and its files removed before mpirun's SIGKILL a second later.
    let mut stopped = || match pegasus_core::stop_requested() {
        Some(signal) => Err(MpiError::Interrupted {
            signal,
            waiting: Vec::new(),
        }),
        None => Ok(()),
    };
    loop {
        let failure = match broadcast(&world, None, &mut stopped)? {
            Command::Exit => return Ok(()),
            Command::Close => {
                local = None;
                None
            }
            Command::Open { spec } => {
                let built = TaskSpec::from_json(&spec)
                    .map_err(|e| e.to_string())
                    .and_then(|spec| build(&spec));
                match built {
                    Ok(evaluator) => {
                        let probe = probe_payoffs(evaluator.task());
                        let dim = evaluator.task().dim() as u64;
                        let host = super::this_host();
                        send(&world, 0, &ToRoot::Ready { probe, dim, host });
                        local = Some(evaluator);
                        None
                    }
                    Err(message) => Some(message),
                }
            }
            Command::Batch {
                id,
                statistics,
                scenarios,
                level,
                thetas,
            } => match local.as_mut() {
                None => Some("a batch before any task".to_string()),
                Some(evaluator) => {
                    let what = match statistics {
                        true => Quantity::ObservationStatistics,
                        false => Quantity::Payoffs,
                    };
                    let work = Work {
                        what,
                        scenarios: &scenarios,
                        thetas: &thetas,
                    };
                    let batch = Batch {
                        id,
                        level,
                        early: &mut early,
                    };
                    run_batch(&world, evaluator.as_mut(), &mut pacer, &work, batch)
                        .err()
                        .map(|e| e.to_string())
                }
            },
        };
        if let Some(message) = failure {
            if let Some(signal) = pegasus_core::stop_requested() {
                return Err(MpiError::Interrupted {
                    signal,
                    waiting: Vec::new(),
                });
            }
            eprintln!("error: rank {rank}: {message}");
            send(&world, 0, &ToRoot::Failed { message });
        }
    }
}

/// A batch as a rank sees it.
struct Batch<'a> {
    id: u64,
    level: u32,
    /// Messages of later batches that came while an earlier one was computed.
    early: &'a mut VecDeque<ToRank>,
}

/// Computes the pieces rank 0 deals for the batch until it says there are no more.
fn run_batch(
    world: &SimpleCommunicator,
    local: &mut dyn Evaluator,
    pacer: &mut Pacer,
    work: &Work<'_>,
    current: Batch<'_>,
) -> Result<(), MpiError> {
    let Batch {
        id: batch,
        level,
        early,
    } = current;
    let m = work.scenarios.count as u64;
    let dim = local.task().dim().max(1);
    let rows = work.what.rows(local.task(), work.thetas.len() / dim);
    let mut queue = VecDeque::new();
    let mut no_more = false;
    let mut idle = Idle::in_batch();
    let mut arrived: VecDeque<ToRank> = std::mem::take(early);
    let mut take_messages =
        |queue: &mut VecDeque<u64>, no_more: &mut bool| -> Result<(), MpiError> {
            while let Some((message, _)) = try_receive::<ToRank>(world, Some(0))? {
                arrived.push_back(message);
            }
            for message in arrived.drain(..) {
                match message {
                    ToRank::Piece { batch: b, index } if b == batch => queue.push_back(index),
                    ToRank::NoMore { batch: b } if b == batch => *no_more = true,
                    later @ (ToRank::Piece { batch: b, .. } | ToRank::NoMore { batch: b })
                        if b > batch =>
                    {
                        early.push_back(later)
                    }
                    _ => {} // of an earlier batch
                }
            }
            Ok(())
        };
    loop {
        take_messages(&mut queue, &mut no_more)?;
        let Some(index) = queue.pop_front() else {
            if no_more {
                return Ok(());
            }
            idle.wait();
            continue;
        };
        idle.reset();
        let started = Instant::now();
        let mut rest = NodeId { level, index }.range(m);
        let mut merger = TreeMerger::new(rows, m);
        let mut steps = 0;
        while rest.start < rest.end {
            steps += pacer.step(local, work, &mut rest, &mut merger)?;
            take_messages(&mut queue, &mut no_more)?;
        }
        send(
            world,
            0,
            &ToRoot::Done {
                batch,
                index,
                nodes: merger.into_nodes(),
                steps,
                compute_nanos: started.elapsed().as_nanos() as u64,
            },
        );
    }
}
