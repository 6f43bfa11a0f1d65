//! The messages coordinator and workers exchange through iceoryx2, in one place so
//! both sides agree on layout, type names and meaning.
//!
//! Five services live under each run's prefix:
//! - `task` (publish-subscribe, `[u8]` with a [`TaskHeader`]): the run's task spec as
//!   JSON bytes (`pegasus_core::TaskSpec`) and the worker's settings, published each
//!   time a worker announces itself; a worker reads it once, at startup;
//! - `requests` (publish-subscribe, `[f64]` with a [`RequestHeader`]): the coordinator
//!   publishes one sample per request, carrying the K × dim candidate parameters: a
//!   batch's first request deals every worker its share; later ones of the same batch
//!   move pieces from a worker that has many left to one that has none ([`REVOKE`]),
//!   or hand out the pieces of a worker that died;
//! - `results` (publish-subscribe, `[f64]` with a [`ResultHeader`]): each worker sends
//!   one sample per piece it computed: the piece's tree node, `rows` cells (see
//!   `pegasus_core::reduction`), so its size does not grow with the piece's;
//!   announcements, readiness, heartbeats and errors travel here too, with no payload;
//! - `wake-workers` and `wake-coordinator` (events): a notification after every send,
//!   since a subscriber cannot be waited on directly.
//!
//! A worker's life: subscribe → [`ResultKind::Joined`] → read the task →
//! [`ResultKind::Ready`] with its probe payoffs → answer requests until
//! [`RequestKind::Stop`]. Safe overflow is off on `requests` and `results` (a result is
//! never overwritten unread) and on for `task` (every copy is the same).

use iceoryx2::prelude::ZeroCopySend;
use pegasus_core::{ScenarioSet, Split};

/// Bumped whenever a header or the meaning of a field changes. A worker that speaks
/// another version is refused at startup.
pub const PROTOCOL_VERSION: u32 = 5;

/// Most ranges one request can assign, and so the most workers a farm can have: as
/// many as a large host has cores.
pub const MAX_ASSIGNMENTS: usize = 256;

/// Longest error message a worker can send, in bytes.
pub const MAX_MESSAGE: usize = 240;

/// Service names, under the run's prefix.
pub const TASK: &str = "pegasus-farm/task";
/// See [`TASK`].
pub const REQUESTS: &str = "pegasus-farm/requests";
/// See [`TASK`].
pub const RESULTS: &str = "pegasus-farm/results";
/// See [`TASK`].
pub const WAKE_WORKERS: &str = "pegasus-farm/wake-workers";
/// See [`TASK`].
pub const WAKE_COORDINATOR: &str = "pegasus-farm/wake-coordinator";

/// A header field that holds no known value.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown {field} {value}")]
pub struct UnknownValue {
    /// The field.
    pub field: &'static str,
    /// What it held.
    pub value: u64,
}

/// Ties a `#[repr(u32)]` message-kind enum to its wire values, both ways.
macro_rules! wire_kind {
    ($kind:ident, $field:literal, { $($variant:ident = $value:literal),+ $(,)? }) => {
        impl TryFrom<u32> for $kind {
            type Error = UnknownValue;
            fn try_from(value: u32) -> Result<$kind, UnknownValue> {
                match value {
                    $($value => Ok($kind::$variant),)+
                    _ => Err(UnknownValue { field: $field, value: u64::from(value) }),
                }
            }
        }
    };
}

/// What a request asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum RequestKind {
    /// Compute the payoffs of the assigned ranges, piece by piece: K rows.
    Evaluate = 1,
    /// Exit.
    Stop = 2,
    /// Compute the observation statistics of the one candidate on the assigned ranges:
    /// `ObservationStatistics::rows(n)` rows.
    Statistics = 3,
}
wire_kind!(RequestKind, "request kind", { Evaluate = 1, Stop = 2, Statistics = 3 });

/// What a result sample carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum ResultKind {
    /// The worker is up; `probe` holds its payoffs of the probe scenarios and the
    /// payload its environment's interface (`pegasus_core::interface_numbers`).
    Ready = 1,
    /// The payoffs of the piece `start..end` reduced to its tree node: K cells of
    /// [`pegasus_core::reduction::CELL_WIRE`] numbers.
    Payoffs = 2,
    /// Still computing.
    Heartbeat = 3,
    /// The worker cannot go on; `message` says why.
    Error = 4,
    /// The observation statistics of the piece `start..end` reduced to its tree node:
    /// one cell per statistic.
    Statistics = 5,
    /// The worker has joined and waits for the task.
    Joined = 6,
    /// The payoffs of the piece `start..end` unreduced: K rows of one number per
    /// scenario, row-major. What a foreign (Python) worker sends; the coordinator
    /// reduces them as a Rust worker would have.
    RawPayoffs = 7,
    /// The observation statistics of the piece `start..end` unreduced (see
    /// [`ResultKind::RawPayoffs`]).
    RawStatistics = 8,
}
wire_kind!(ResultKind, "result kind", {
    Ready = 1, Payoffs = 2, Heartbeat = 3, Error = 4, Statistics = 5, Joined = 6,
    RawPayoffs = 7, RawStatistics = 8,
});

/// The header of the task sample, whose payload is the task spec's JSON bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("pegasus_farm::TaskHeader")]
#[repr(C)]
pub struct TaskHeader {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// The run.
    pub run_id: u64,
    /// How long a worker busy-polls for the next request before blocking, in ns.
    pub spin_nanos: u64,
    /// Bytes of scenario noise a worker may keep between batches.
    pub noise_budget: u64,
}

/// [`Assignment::flags`]: the range is taken away from the slot (to be computed by
/// another) rather than given to it.
pub const REVOKE: u32 = 1;

/// One range of scenarios for one worker slot, on the grid of the request's pieces
/// (its ends are multiples of `2^piece_level`, or the scenario count).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("pegasus_farm::Assignment")]
#[repr(C)]
pub struct Assignment {
    /// The worker slot (slots are never reused within a run).
    pub slot: u32,
    /// 0, or [`REVOKE`].
    pub flags: u32,
    /// First scenario.
    pub start: u64,
    /// One past the last scenario.
    pub end: u64,
}

/// Header of a request sample.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("pegasus_farm::RequestHeader")]
#[repr(C)]
pub struct RequestHeader {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u32,
    /// A [`RequestKind`].
    pub kind: u32,
    /// Identifies this run; a stray sample from another run is ignored.
    pub run_id: u64,
    /// Unique per request within the run.
    pub request_id: u64,
    /// The batch the request belongs to (a recovery request shares its batch's id).
    pub batch_id: u64,
    /// The scenario set: seed.
    pub seed: u64,
    /// The scenario set: 0 training, 1 held-out.
    pub split: u32,
    /// Valid entries of `assignments`.
    pub assignment_count: u32,
    /// The scenario set: number of scenarios.
    pub scenario_count: u64,
    /// K, the candidates in the payload.
    pub candidates: u64,
    /// Parameters per candidate.
    pub dim: u64,
    /// The level of the reduction tree whose nodes are the pieces: a worker sends one
    /// result per piece of `2^piece_level` scenarios.
    pub piece_level: u32,
    /// Padding, zero.
    pub reserved: u32,
    /// Who computes which scenarios.
    pub assignments: [Assignment; MAX_ASSIGNMENTS],
}

impl Default for RequestHeader {
    fn default() -> Self {
        RequestHeader {
            version: PROTOCOL_VERSION,
            kind: RequestKind::Evaluate as u32,
            run_id: 0,
            request_id: 0,
            batch_id: 0,
            seed: 0,
            split: 0,
            assignment_count: 0,
            scenario_count: 0,
            candidates: 0,
            dim: 0,
            piece_level: 0,
            reserved: 0,
            assignments: [Assignment::default(); MAX_ASSIGNMENTS],
        }
    }
}

impl RequestHeader {
    /// The valid assignments.
    pub fn assignments(&self) -> &[Assignment] {
        &self.assignments[..(self.assignment_count as usize).min(MAX_ASSIGNMENTS)]
    }

    /// Writes the scenario set into `seed`, `split` and `scenario_count`.
    pub fn set_scenarios(&mut self, scenarios: &ScenarioSet) {
        self.seed = scenarios.seed;
        self.split = match scenarios.split {
            Split::Training => 0,
            Split::Heldout => 1,
        };
        self.scenario_count = scenarios.count as u64;
    }

    /// The scenario set of `seed`, `split` and `scenario_count`.
    pub fn scenarios(&self) -> Result<ScenarioSet, UnknownValue> {
        let split = match self.split {
            0 => Split::Training,
            1 => Split::Heldout,
            other => {
                return Err(UnknownValue {
                    field: "split",
                    value: u64::from(other),
                });
            }
        };
        let count = usize::try_from(self.scenario_count).map_err(|_| UnknownValue {
            field: "scenario count",
            value: self.scenario_count,
        })?;
        Ok(ScenarioSet {
            seed: self.seed,
            split,
            count,
        })
    }
}

/// Header of a result sample.
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("pegasus_farm::ResultHeader")]
#[repr(C)]
pub struct ResultHeader {
    /// [`PROTOCOL_VERSION`] of the sender.
    pub version: u32,
    /// A [`ResultKind`].
    pub kind: u32,
    /// The run, as in the request.
    pub run_id: u64,
    /// The sending worker's slot.
    pub slot: u32,
    /// The sending worker's process id.
    pub pid: u32,
    /// The request answered (payoffs).
    pub request_id: u64,
    /// The batch answered (payoffs).
    pub batch_id: u64,
    /// First scenario of the payoffs.
    pub start: u64,
    /// One past the last scenario of the payoffs.
    pub end: u64,
    /// Rows of the payload: K for payoffs, the statistics' rows for statistics.
    pub rows: u64,
    /// Steps simulated for these payoffs.
    pub steps: u64,
    /// Wall time the worker spent computing them, in nanoseconds.
    pub compute_nanos: u64,
    /// Parameters per candidate the worker's task takes (ready).
    pub dim: u64,
    /// Payoffs of the probe scenarios under the probe parameters (ready): the proof
    /// that both sides built the same task.
    pub probe: [f64; 2],
    /// The worker's iceoryx2 node id (ready), for liveness checks.
    pub node_id: u128,
    /// Bytes of `message` in use (error).
    pub message_len: u32,
    /// UTF-8 error text (error).
    pub message: [u8; MAX_MESSAGE],
}

impl Default for ResultHeader {
    fn default() -> Self {
        ResultHeader {
            version: PROTOCOL_VERSION,
            kind: ResultKind::Heartbeat as u32,
            run_id: 0,
            slot: 0,
            pid: 0,
            request_id: 0,
            batch_id: 0,
            start: 0,
            end: 0,
            rows: 0,
            steps: 0,
            compute_nanos: 0,
            dim: 0,
            probe: [0.0; 2],
            node_id: 0,
            message_len: 0,
            message: [0; MAX_MESSAGE],
        }
    }
}

impl ResultHeader {
    /// Stores `text` (cut at a character boundary to fit).
    pub fn set_message(&mut self, text: &str) {
        let mut end = text.len().min(MAX_MESSAGE);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.message[..end].copy_from_slice(&text.as_bytes()[..end]);
        self.message_len = end as u32;
    }

    /// The stored text.
    pub fn message(&self) -> String {
        let len = (self.message_len as usize).min(MAX_MESSAGE);
        String::from_utf8_lossy(&self.message[..len]).into_owned()
    }
}

/// The interface a worker announces in its ready message.
pub fn interface(task: &pegasus_core::Task) -> Vec<f64> {
    let sim = task.simulator();
    pegasus_core::interface_numbers(sim.observation_dim(), &sim.action_space())
}

/// The probe scenarios: two training scenarios of this seed.
pub const PROBE_SEED: u64 = 0x5eed_cafe;

/// The payoffs of `θᵢ = (i + 1)/100` on two fixed scenarios: a worker sends them when
/// it is ready and the coordinator compares their bits with its own, so both sides
/// provably built the same task (environment, its configuration, policy, horizon).
/// A foreign environment's coordinator cannot compute them; it compares every
/// worker's with the first one's.
pub fn probe_payoffs(task: &pegasus_core::Task) -> [f64; 2] {
    let scenarios = pegasus_core::ScenarioSet::training(PROBE_SEED, 2);
    let theta: Vec<f64> = (0..task.dim()).map(|i| (i + 1) as f64 / 100.0).collect();
    let mut payoffs = [0.0; 2];
    task.payoffs(
        &scenarios,
        &theta,
        0..scenarios.count,
        &mut pegasus_core::NoiseCache::new(0),
        &mut payoffs,
    );
    payoffs
}

/// The type name iceoryx2 checks when a port opens a service, for each header: what
/// a mirror in another language must declare (`python/pegasus/gym/protocol.py`).
pub fn type_names() -> [(&'static str, &'static str); 4] {
    // SAFETY: `type_name` returns the name its derive recorded, and nothing else.
    unsafe {
        [
            ("TaskHeader", <TaskHeader as ZeroCopySend>::type_name()),
            ("Assignment", <Assignment as ZeroCopySend>::type_name()),
            (
                "RequestHeader",
                <RequestHeader as ZeroCopySend>::type_name(),
            ),
            ("ResultHeader", <ResultHeader as ZeroCopySend>::type_name()),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kinds_and_scenario_sets_round_trip_and_unknown_values_are_refused() {
        for kind in [
            RequestKind::Evaluate,
            RequestKind::Stop,
            RequestKind::Statistics,
        ] {
            assert_eq!(RequestKind::try_from(kind as u32), Ok(kind));
        }
        for kind in [ResultKind::Ready, ResultKind::Payoffs, ResultKind::Joined] {
            assert_eq!(ResultKind::try_from(kind as u32), Ok(kind));
        }
        assert_eq!(
            RequestKind::try_from(9).unwrap_err().to_string(),
            "unknown request kind 9"
        );
        let mut header = RequestHeader::default();
        let set = ScenarioSet::heldout(11, 1000);
        header.set_scenarios(&set);
        assert_eq!(header.scenarios(), Ok(set));
        header.split = 7;
        assert_eq!(
            header.scenarios().unwrap_err().to_string(),
            "unknown split 7"
        );
    }

    /// The layouts a foreign (Python) worker mirrors: sizes, alignments and offsets.
    #[test]
    fn header_layouts_are_pinned() {
        use std::mem::{align_of, offset_of, size_of};
        assert_eq!((size_of::<TaskHeader>(), align_of::<TaskHeader>()), (32, 8));
        assert_eq!(size_of::<Assignment>(), 24);
        assert_eq!(
            (size_of::<RequestHeader>(), align_of::<RequestHeader>()),
            (80 + 24 * MAX_ASSIGNMENTS, 8)
        );
        assert_eq!(offset_of!(RequestHeader, piece_level), 72);
        assert_eq!(offset_of!(RequestHeader, assignments), 80);
        assert_eq!(align_of::<ResultHeader>(), 16);
        assert_eq!(offset_of!(ResultHeader, probe), 88);
        assert_eq!(offset_of!(ResultHeader, node_id), 112);
        assert_eq!(offset_of!(ResultHeader, message), 132);
        assert_eq!(size_of::<ResultHeader>(), 384);
    }

    #[test]
    fn messages_are_cut_at_character_boundaries() {
        let mut header = ResultHeader::default();
        header.set_message("short");
        assert_eq!(header.message(), "short");
        let long = "é".repeat(MAX_MESSAGE);
        header.set_message(&long);
        assert_eq!(header.message().len(), MAX_MESSAGE);
        assert!(header.message().chars().all(|c| c == 'é'));
    }
}
