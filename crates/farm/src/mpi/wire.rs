//! What rank 0 and the other ranks say to each other, encoded with bincode 2.
//!
//! Rank 0 broadcasts [`Command`]s (a run's task spec once, then each batch's θ);
//! within a batch it deals pieces to each rank point to point ([`ToRank`]), and each
//! rank answers with one piece's tree nodes at a time ([`ToRoot`]): a fixed-size
//! partial result per piece, whatever the number of scenarios in it.

use mpi::point_to_point::{Destination, MatchedReceiveVec, Source};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

use mpi::datatype::Equivalence;
use mpi::request::{Request, StaticScope};
use mpi::traits::{CommunicatorCollectives, Root};
use pegasus_core::{Cell, NodeId, ScenarioSet};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::MpiError;

/// What rank 0 tells every rank at once.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) enum Command {
    /// Build the local backend for this task spec (JSON bytes) and say [`ToRoot::Ready`].
    Open { spec: Vec<u8> },
    /// A batch: the scenarios, the piece level, the candidates.
    Batch {
        id: u64,
        statistics: bool,
        scenarios: ScenarioSet,
        level: u32,
        thetas: Vec<f64>,
    },
    /// Drop the local backend.
    Close,
    /// The run is over: return.
    Exit,
}

/// What rank 0 tells one rank during a batch.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) enum ToRank {
    /// Compute this piece.
    Piece { batch: u64, index: u64 },
    /// No more pieces for you in this batch.
    NoMore { batch: u64 },
}

/// What a rank tells rank 0.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub(crate) enum ToRoot {
    /// The local backend is up; the probe payoffs show it built the same task. The
    /// host is where the rank runs, for messages that name it.
    Ready {
        probe: [f64; 2],
        dim: u64,
        host: String,
    },
    /// One piece's nodes.
    Done {
        batch: u64,
        index: u64,
        nodes: Vec<(NodeId, Vec<Cell>)>,
        steps: u64,
        compute_nanos: u64,
    },
    /// Still computing.
    Heartbeat,
    /// This rank cannot go on.
    Failed { message: String },
}

/// Bytes this process sent and received, for [`pegasus_core::BatchTiming::bytes`].
static BYTES: AtomicU64 = AtomicU64::new(0);

/// Bytes this process has sent and received so far.
pub(crate) fn bytes_moved() -> u64 {
    BYTES.load(Ordering::Relaxed)
}

/// Every message this process has sent and received (see [`messages_moved`]).
static MESSAGES: AtomicU64 = AtomicU64::new(0);

/// Messages this process has sent and received so far; a broadcast counts once per
/// receiving rank, as its bytes do.
pub(crate) fn messages_moved() -> u64 {
    MESSAGES.load(Ordering::Relaxed)
}

/// Held around every MPI call: a rank's heartbeat thread and its main thread take
/// turns (MPI_THREAD_SERIALIZED).
static MPI_CALLS: Mutex<()> = Mutex::new(());

pub(crate) fn serialized() -> MutexGuard<'static, ()> {
    MPI_CALLS.lock().unwrap_or_else(|e| e.into_inner())
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

pub(crate) fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    bincode::serde::encode_to_vec(value, config()).expect("messages always encode")
}

pub(crate) fn decode<T: DeserializeOwned>(bytes: &[u8], from: i32) -> Result<T, MpiError> {
    match bincode::serde::decode_from_slice(bytes, config()) {
        Ok((value, used)) if used == bytes.len() => Ok(value),
        Ok(_) => Err(MpiError::Wire {
            rank: from,
            detail: "a message with trailing bytes".into(),
        }),
        Err(e) => Err(MpiError::Wire {
            rank: from,
            detail: e.to_string(),
        }),
    }
}

/// Rank 0 sends `command` to every rank; every other rank (`command` = `None`)
/// waits for it. The wait is a non-blocking broadcast tested in a loop: it spins for
/// a while, then naps between tests, so that a rank between batches leaves its core
/// to the processes of its host (a blocking MPI call would busy-poll it). After each
/// test that finds it pending, `between` runs (rank 0 reads the other ranks'
/// messages, a rank sends a heartbeat); its error ends the wait, and the job.
pub(crate) fn broadcast(
    world: &SimpleCommunicator,
    command: Option<&Command>,
    between: &mut dyn FnMut() -> Result<(), MpiError>,
) -> Result<Command, MpiError> {
    let bytes = command.map(encode).unwrap_or_default();
    if command.is_some() {
        let receivers = world.size().max(1) as u64 - 1;
        BYTES.fetch_add((bytes.len() as u64 + 8) * receivers, Ordering::Relaxed);
        // Its length, then its bytes.
        MESSAGES.fetch_add(2 * receivers, Ordering::Relaxed);
    }
    let len = broadcast_buffer(world, vec![bytes.len() as u64], between)?;
    let len = usize::try_from(len[0]).unwrap_or(0);
    let mut bytes = bytes;
    bytes.resize(len, 0);
    let bytes = broadcast_buffer(world, bytes, between)?;
    match command {
        Some(command) => Ok(command.clone()),
        None => decode(&bytes, 0),
    }
}

/// One non-blocking broadcast of `data` from rank 0, tested until it completes. Its
/// buffer is on the heap and the request in the static scope, so that when
/// `between` gives up (a rank that never takes part), both can be left to MPI: the
/// job is about to be aborted, and MPI may still write into the buffer.
fn broadcast_buffer<T: Equivalence + 'static>(
    world: &SimpleCommunicator,
    data: Vec<T>,
    between: &mut dyn FnMut() -> Result<(), MpiError>,
) -> Result<Vec<T>, MpiError> {
    let buffer: &'static mut [T] = Box::leak(data.into_boxed_slice());
    let place: *mut [T] = buffer;
    let request = {
        let _serial = serialized();
        world
            .process_at_rank(0)
            .immediate_broadcast_into(StaticScope, buffer)
    };
    complete(request, between)?;
    // SAFETY: `place` is the leaked box, and the completed request no longer uses it.
    Ok(unsafe { Box::from_raw(place) }.into_vec())
}

/// Waits, testing a non-blocking barrier, until every rank has reached it; `between`
/// runs after each test that finds it pending, and its error ends the wait.
pub(crate) fn barrier(
    world: &SimpleCommunicator,
    between: &mut dyn FnMut() -> Result<(), MpiError>,
) -> Result<(), MpiError> {
    let request = {
        let _serial = serialized();
        world.immediate_barrier()
    };
    complete(request, between)
}

/// Tests `request` until it completes, running `between` after each test that finds
/// it pending. When `between` gives up, the request is left to MPI (the job is about
/// to be aborted), and its error returned.
fn complete<D: ?Sized>(
    mut request: Request<'static, D, StaticScope>,
    between: &mut dyn FnMut() -> Result<(), MpiError>,
) -> Result<(), MpiError> {
    let mut idle = Idle::between_batches();
    loop {
        let tested = {
            let _serial = serialized();
            request.test()
        };
        match tested {
            Ok(_) => return Ok(()),
            Err(pending) => request = pending,
        }
        if let Err(e) = between() {
            std::mem::forget(request);
            return Err(e);
        }
        idle.wait();
    }
}

/// Sends `message` to `rank`.
pub(crate) fn send<T: Serialize>(world: &SimpleCommunicator, rank: i32, message: &T) {
    let bytes = encode(message);
    BYTES.fetch_add(bytes.len() as u64, Ordering::Relaxed);
    MESSAGES.fetch_add(1, Ordering::Relaxed);
    let _serial = serialized();
    world.process_at_rank(rank).send(&bytes[..]);
}

/// The next message from `source` (any rank when `None`) if one has arrived, with
/// its sender.
pub(crate) fn try_receive<T: DeserializeOwned>(
    world: &SimpleCommunicator,
    source: Option<i32>,
) -> Result<Option<(T, i32)>, MpiError> {
    let _serial = serialized();
    let probed = match source {
        Some(rank) => world.process_at_rank(rank).immediate_matched_probe(),
        None => world.any_process().immediate_matched_probe(),
    };
    let Some(probed) = probed else {
        return Ok(None);
    };
    let (bytes, status) = probed.matched_receive_vec::<u8>();
    BYTES.fetch_add(bytes.len() as u64, Ordering::Relaxed);
    MESSAGES.fetch_add(1, Ordering::Relaxed);
    let from = status.source_rank();
    Ok(Some((decode(&bytes, from)?, from)))
}

/// Waiting for a message: yields at first (an answer often comes within
/// microseconds), then naps, leaving the cores to the processes that compute.
#[derive(Debug)]
pub(crate) struct Idle {
    since: Option<Instant>,
    spin: Duration,
    nap: Duration,
}

impl Idle {
    /// Within a batch, where answers come soon.
    pub fn in_batch() -> Idle {
        Idle::new(Duration::from_micros(200), Duration::from_micros(50))
    }

    /// Between batches, which may be far apart.
    pub fn between_batches() -> Idle {
        Idle::new(Duration::from_millis(1), Duration::from_micros(100))
    }

    fn new(spin: Duration, nap: Duration) -> Idle {
        Idle {
            since: None,
            spin,
            nap,
        }
    }

    /// One wait, after nothing arrived.
    pub fn wait(&mut self) {
        let since = *self.since.get_or_insert_with(Instant::now);
        if since.elapsed() < self.spin {
            std::thread::yield_now();
        } else {
            std::thread::sleep(self.nap);
        }
    }

    /// Something arrived: the next wait spins again.
    pub fn reset(&mut self) {
        self.since = None;
    }
}
