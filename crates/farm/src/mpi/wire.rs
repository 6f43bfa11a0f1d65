//! What rank 0 and the other ranks say to each other, encoded with bincode 2.
//!
//! Rank 0 broadcasts [`Command`]s (a run's task spec once, then each batch's θ);
//! within a batch it deals pieces to each rank point to point ([`ToRank`]), and each
//! rank answers with one piece's tree nodes at a time ([`ToRoot`]): a fixed-size
//! partial result per piece, whatever the number of scenarios in it.

use mpi::point_to_point::{Destination, MatchedReceiveVec, Source};
use mpi::topology::{Communicator, SimpleCommunicator};
use std::time::{Duration, Instant};

use mpi::traits::Root;
use pegasus_core::{Cell, NodeId, ScenarioSet};
use serde::{Deserialize, Serialize};
use serde::de::DeserializeOwned;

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
    /// The local backend is up; the probe payoffs show it built the same task.
    Ready { probe: [f64; 2], dim: u64 },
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

/// Rank 0 sends `command` to every rank; every other rank waits for it. The wait
/// is a non-blocking broadcast tested in a loop that sleeps once it has spun for a
/// while: a rank between batches leaves its core to the other processes of its host
/// (a blocking MPI call would busy-poll it).
pub(crate) fn broadcast(world: &SimpleCommunicator, command: Option<&Command>) -> Result<Command, MpiError> {
    let root = world.process_at_rank(0);
    let mut bytes = command.map(encode).unwrap_or_default();
    let mut len = bytes.len() as u64;
    mpi::request::scope(|scope| {
        let mut request = root.immediate_broadcast_into(scope, &mut len);
        let started = Instant::now();
        loop {
            match request.test() {
                Ok(_) => break,
                Err(pending) => request = pending,
            }
            if started.elapsed() < SPIN {
                std::thread::yield_now();
            } else {
                std::thread::sleep(NAP);
            }
        }
    });
    bytes.resize(usize::try_from(len).unwrap_or(0), 0);
    mpi::request::scope(|scope| {
        root.immediate_broadcast_into(scope, &mut bytes[..]).wait();
    });
    match command {
        Some(command) => Ok(command.clone()),
        None => decode(&bytes, 0),
    }
}

/// How long a waiting rank spins before it naps between tests.
const SPIN: Duration = Duration::from_millis(1);
/// One nap.
const NAP: Duration = Duration::from_micros(100);

/// Sends `message` to `rank`.
pub(crate) fn send<T: Serialize>(world: &SimpleCommunicator, rank: i32, message: &T) {
    world.process_at_rank(rank).send(&encode(message)[..]);
}

/// The next message from `source` (any rank when `None`) if one has arrived, with
/// its sender.
pub(crate) fn try_receive<T: DeserializeOwned>(
    world: &SimpleCommunicator,
    source: Option<i32>,
) -> Result<Option<(T, i32)>, MpiError> {
    let probed = match source {
        Some(rank) => world.process_at_rank(rank).immediate_matched_probe(),
        None => world.any_process().immediate_matched_probe(),
    };
    let Some(probed) = probed else {
        return Ok(None);
    };
    let (bytes, status) = probed.matched_receive_vec::<u8>();
    let from = status.source_rank();
    Ok(Some((decode(&bytes, from)?, from)))
}
