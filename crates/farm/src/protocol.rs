//! The messages coordinator and workers exchange through iceoryx2, in one place so
//! both sides agree on layout and type names.
//!
//! Four services live under each run's prefix:
//! - `requests` (publish-subscribe, `[f64]` with a [`RequestHeader`]): the coordinator
//!   publishes one sample per request, carrying the K × dim candidate parameters;
//! - `results` (publish-subscribe, `[f64]` with a [`ResultHeader`]): each worker loans
//!   one sample per assigned range, computes its K × len payoffs straight into it and
//!   sends it; readiness, heartbeats and errors travel here too, with no payload;
//! - `wake-workers` and `wake-coordinator` (events): a notification after every send,
//!   since a subscriber cannot be waited on directly.
//!
//! Safe overflow is off on both data services: a result is never overwritten unread.

use iceoryx2::prelude::ZeroCopySend;

/// Bumped whenever a header or the meaning of a field changes. A worker that speaks
/// another version is refused at startup.
pub const PROTOCOL_VERSION: u32 = 1;

/// Most ranges one request can assign.
pub const MAX_ASSIGNMENTS: usize = 64;

/// Longest error message a worker can send, in bytes.
pub const MAX_MESSAGE: usize = 240;

/// Service names, under the run's prefix.
pub const REQUESTS: &str = "pegasus-farm/requests";
/// See [`REQUESTS`].
pub const RESULTS: &str = "pegasus-farm/results";
/// See [`REQUESTS`].
pub const WAKE_WORKERS: &str = "pegasus-farm/wake-workers";
/// See [`REQUESTS`].
pub const WAKE_COORDINATOR: &str = "pegasus-farm/wake-coordinator";

/// What a request asks for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum RequestKind {
    /// Compute the payoffs of the assigned ranges.
    Evaluate = 1,
    /// Exit.
    Stop = 2,
}

/// What a result sample carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum ResultKind {
    /// The worker is up; `probe` holds its payoffs of the probe scenarios.
    Ready = 1,
    /// Payoffs of `start..end`, K × (end − start), candidate-major.
    Payoffs = 2,
    /// Still computing.
    Heartbeat = 3,
    /// The worker cannot go on; `message` says why.
    Error = 4,
}

/// One range of scenarios for one worker slot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("pegasus_farm::Assignment")]
#[repr(C)]
pub struct Assignment {
    /// The worker slot (slots are never reused within a run).
    pub slot: u32,
    /// Padding, zero.
    pub reserved: u32,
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
            assignments: [Assignment::default(); MAX_ASSIGNMENTS],
        }
    }
}

impl RequestHeader {
    /// The valid assignments.
    pub fn assignments(&self) -> &[Assignment] {
        &self.assignments[..(self.assignment_count as usize).min(MAX_ASSIGNMENTS)]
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
    /// K.
    pub candidates: u64,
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
            candidates: 0,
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

/// The payoffs of `θᵢ = (i + 1)/100` on two fixed scenarios: a worker sends them when
/// it is ready and the coordinator compares their bits with its own, so both sides
/// provably built the same task (environment, its configuration, policy, horizon).
pub fn probe_payoffs(task: &pegasus_core::Task) -> [f64; 2] {
    let scenarios = pegasus_core::ScenarioSet::training(0x5eed_cafe, 2);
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

#[cfg(test)]
mod tests {
    use super::*;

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
