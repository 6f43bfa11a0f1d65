//! A worker process: evaluates the scenario ranges it is assigned, until told to stop
//! or until its coordinator is gone.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use pegasus_core::{NoiseCache, ScenarioSet, Split, Task};

use crate::error::FarmError;
use crate::protocol::{
    PROTOCOL_VERSION, RequestHeader, RequestKind, ResultHeader, ResultKind, probe_payoffs,
};
use crate::run_space::RunSpace;
use crate::services::{Services, spin_then_block};

/// How often a computing worker says it is alive.
const HEARTBEAT: Duration = Duration::from_millis(100);
/// How often an idle worker checks that its coordinator still exists.
const IDLE_TICK: Duration = Duration::from_millis(100);
/// How long a send may wait for room in the coordinator's buffer.
const SEND_TIMEOUT: Duration = Duration::from_secs(5);

/// What a worker is told on its command line by the coordinator that starts it.
#[derive(Clone, Debug)]
pub struct WorkerOptions {
    /// The run's shared-memory prefix.
    pub prefix: String,
    /// The run's iceoryx2 root directory.
    pub root: PathBuf,
    /// The run's id, echoed in every message.
    pub run_id: u64,
    /// This worker's slot.
    pub slot: u32,
    /// Worker nodes the run's services hold at most.
    pub capacity: usize,
    /// The coordinator's pid: the worker exits when it is no longer its parent.
    pub parent_pid: u32,
    /// How long to busy-poll for the next request before blocking.
    pub spin: Duration,
    /// Bytes of scenario noise to keep between batches.
    pub noise_budget: usize,
    /// The protocol version to announce (tests set another to check the refusal).
    pub announce_version: u32,
}

type ResultPublisher = Publisher<ipc::Service, [f64], ResultHeader>;

/// Runs a worker for `task` until the coordinator sends stop (`Ok`) or disappears.
pub fn serve(task: &Task, options: &WorkerOptions) -> Result<(), FarmError> {
    die_with_parent(options.parent_pid)?;
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Fatal);

    let space = RunSpace::join(&options.prefix, &options.root);
    let config = space.config()?;
    let name = NodeName::new(&format!("pegasus-worker-{}", options.slot))
        .map_err(|e| FarmError::ipc("name the worker node", e))?;
    let node = NodeBuilder::new()
        .config(&config)
        .name(&name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| FarmError::ipc("create the worker node", e))?;
    let services = Services::new(&node, options.capacity, false)?;
    let requests = services
        .requests
        .subscriber_builder()
        .create()
        .map_err(|e| FarmError::ipc("subscribe to requests", e))?;
    let results = services
        .results
        .publisher_builder()
        .initial_max_slice_len(1)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(4)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(|info: &iceoryx2::port::BackpressureInfo| {
            if info.elapsed_time > SEND_TIMEOUT {
                BackpressureAction::DiscardDataAndFail
            } else {
                BackpressureAction::Retry
            }
        })
        .create()
        .map_err(|e| FarmError::ipc("publish results", e))?;
    let wake_coordinator = services
        .wake_coordinator
        .notifier_builder()
        .create()
        .map_err(|e| FarmError::ipc("notify the coordinator", e))?;
    let woken = services
        .wake_workers
        .listener_builder()
        .create()
        .map_err(|e| FarmError::ipc("listen for requests", e))?;

    let outbox = Outbox {
        results: &results,
        wake: &wake_coordinator,
        options,
    };
    let mut ready = outbox.header(ResultKind::Ready);
    ready.version = options.announce_version;
    ready.dim = task.dim() as u64;
    ready.probe = probe_payoffs(task);
    ready.node_id = node.id().value();
    outbox.send_header(ready)?;

    let mut cache = NoiseCache::new(options.noise_budget);
    loop {
        let received = requests
            .receive()
            .map_err(|e| FarmError::ipc("receive a request", e))?;
        let Some(sample) = received else {
            let arrived = || requests.has_samples().unwrap_or(true);
            if !spin_then_block(&woken, options.spin, IDLE_TICK, arrived)? {
                parent_alive(options.parent_pid)?;
            }
            continue;
        };
        let header = *sample.user_header();
        if header.run_id != options.run_id {
            continue;
        }
        if header.version != PROTOCOL_VERSION {
            let message = format!(
                "the coordinator speaks farm protocol {}, this worker {PROTOCOL_VERSION}",
                header.version
            );
            outbox.send_error(&message)?;
            return Err(FarmError::Worker {
                slot: options.slot,
                message,
            });
        }
        if header.kind == RequestKind::Stop as u32 {
            return Ok(());
        }
        if let Err(message) = check_request(&header, sample.payload().len(), task.dim()) {
            outbox.send_error(&message)?;
            continue;
        }
        let scenarios = ScenarioSet {
            seed: header.seed,
            split: if header.split == 1 {
                Split::Heldout
            } else {
                Split::Training
            },
            count: header.scenario_count as usize,
        };
        for assignment in header
            .assignments()
            .iter()
            .filter(|a| a.slot == options.slot)
        {
            outbox.send_payoffs(
                task,
                &header,
                sample.payload(),
                &scenarios,
                assignment,
                &mut cache,
            )?;
        }
    }
}

/// What is wrong with a request, if anything.
fn check_request(header: &RequestHeader, payload_len: usize, dim: usize) -> Result<(), String> {
    if header.dim as usize != dim {
        return Err(format!(
            "the request has {} parameters per candidate, the task {dim}",
            header.dim
        ));
    }
    if header.candidates == 0 || header.candidates * header.dim != payload_len as u64 {
        return Err(format!(
            "the request carries {payload_len} numbers, not {} candidates of {}",
            header.candidates, header.dim
        ));
    }
    for a in header.assignments() {
        if a.start >= a.end || a.end > header.scenario_count {
            return Err(format!(
                "assignment {}..{} does not fit {} scenarios",
                a.start, a.end, header.scenario_count
            ));
        }
    }
    Ok(())
}

/// The worker's sending side.
struct Outbox<'a> {
    results: &'a ResultPublisher,
    wake: &'a Notifier<ipc::Service>,
    options: &'a WorkerOptions,
}

impl Outbox<'_> {
    fn header(&self, kind: ResultKind) -> ResultHeader {
        ResultHeader {
            kind: kind as u32,
            run_id: self.options.run_id,
            slot: self.options.slot,
            pid: std::process::id(),
            ..ResultHeader::default()
        }
    }

    fn notify(&self) -> Result<(), FarmError> {
        self.wake
            .notify()
            .map(|_| ())
            .map_err(|e| FarmError::ipc("notify the coordinator", e))
    }

    /// Sends a header-only sample.
    fn send_header(&self, header: ResultHeader) -> Result<(), FarmError> {
        let mut sample = self
            .results
            .loan_slice(0)
            .map_err(|e| FarmError::ipc("loan a sample", e))?;
        *sample.user_header_mut() = header;
        sample
            .send()
            .map_err(|e| FarmError::ipc("send to the coordinator", e))?;
        self.notify()
    }

    fn send_error(&self, message: &str) -> Result<(), FarmError> {
        let mut header = self.header(ResultKind::Error);
        header.set_message(message);
        self.send_header(header)
    }

    /// Computes one assignment's payoffs straight into a loaned sample and sends it,
    /// with heartbeats while it computes.
    fn send_payoffs(
        &self,
        task: &Task,
        request: &RequestHeader,
        thetas: &[f64],
        scenarios: &ScenarioSet,
        assignment: &crate::protocol::Assignment,
        cache: &mut NoiseCache,
    ) -> Result<(), FarmError> {
        let range = assignment.start as usize..assignment.end as usize;
        let candidates = request.candidates as usize;
        let mut sample = self
            .results
            .loan_slice(candidates * range.len())
            .map_err(|e| FarmError::ipc("loan a result sample", e))?;
        let started = Instant::now();
        let mut last_beat = started;
        let mut beat_error = None;
        let mut heartbeat = || {
            if last_beat.elapsed() >= HEARTBEAT {
                last_beat = Instant::now();
                if let Err(e) = self.send_header(self.header(ResultKind::Heartbeat)) {
                    beat_error.get_or_insert(e);
                }
            }
        };
        let steps = task.payoffs_reporting(
            scenarios,
            thetas,
            range.clone(),
            cache,
            sample.payload_mut(),
            &mut heartbeat,
        );
        if let Some(e) = beat_error {
            return Err(e);
        }
        *sample.user_header_mut() = ResultHeader {
            request_id: request.request_id,
            batch_id: request.batch_id,
            start: assignment.start,
            end: assignment.end,
            candidates: request.candidates,
            steps,
            compute_nanos: started.elapsed().as_nanos() as u64,
            ..self.header(ResultKind::Payoffs)
        };
        sample
            .send()
            .map_err(|e| FarmError::ipc("send payoffs to the coordinator", e))?;
        self.notify()
    }
}

/// Asks the kernel to kill this process when its parent dies, then checks that the
/// parent is still the coordinator (it may have died before the request).
fn die_with_parent(parent_pid: u32) -> Result<(), FarmError> {
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
        // Ctrl-C reaches the whole process group: only the coordinator decides.
        libc::signal(libc::SIGINT, libc::SIG_IGN);
    }
    parent_alive(parent_pid)
}

fn parent_alive(parent_pid: u32) -> Result<(), FarmError> {
    if unsafe { libc::getppid() } as u32 == parent_pid {
        Ok(())
    } else {
        Err(FarmError::CoordinatorGone)
    }
}
