//! A worker process: joins a run, reads its task spec from shared memory, then
//! computes the pieces it is assigned, one tree node each, until told to stop or
//! until its coordinator is gone. Between pieces it reads new requests: pieces taken
//! over from a slower worker, or pieces of its own taken away.

use std::collections::VecDeque;
use std::ops::Range;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::port::BackpressureAction;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use pegasus_core::reduction::{CELL_WIRE, MAX_PIECE_LEVEL, reduce};
use pegasus_core::{NodeId, NoiseCache, Quantity, ScenarioSet, Task, TaskSpec};

use crate::error::FarmError;
use crate::protocol::{
    PROTOCOL_VERSION, REVOKE, RequestHeader, RequestKind, ResultHeader, ResultKind, TaskHeader,
    interface, probe_payoffs,
};
use crate::run_space::RunSpace;
use crate::services::{Services, spin_then_block};

/// How often a computing worker says it is alive.
const HEARTBEAT: Duration = Duration::from_millis(100);
/// How often an idle worker checks that its coordinator still exists.
const IDLE_TICK: Duration = Duration::from_millis(100);
/// How long a send may wait for room in the coordinator's buffer.
const SEND_TIMEOUT: Duration = Duration::from_secs(5);
/// How long a worker told to stop waits for its coordinator's process to end.
const DYING_COORDINATOR: Duration = Duration::from_secs(2);
/// How long a worker waits for the task after it joined.
const TASK_TIMEOUT: Duration = Duration::from_secs(30);

/// The run a worker joins and its place in it: all a worker's command line carries.
/// The task itself comes through shared memory.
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
    /// The coordinator's pid: the worker exits when it is no longer its parent.
    pub parent_pid: u32,
    /// The protocol version to announce (tests set another to check the refusal).
    pub announce_version: u32,
    /// How the task of the coordinator's spec is built (the registry's by default).
    pub build_task: crate::coordinator::TaskBuilder,
}

/// Test hook: a worker announcing another protocol version, to check the refusal.
const ANNOUNCE_VERSION_VAR: &str = "PEGASUS_FARM_ANNOUNCE_VERSION";
/// Benchmark hook: the worker of this slot runs at half speed (it rests as long as
/// it computed after every piece), for the load-imbalance bench.
const HALF_SPEED_SLOT_VAR: &str = "PEGASUS_FARM_HALF_SPEED_SLOT";
/// Test hook: the worker of this slot stops itself (SIGSTOP) as it takes its first
/// piece, so that a test can kill it mid-batch by construction.
const STOP_SLOT_VAR: &str = "PEGASUS_FARM_STOP_SLOT";

impl WorkerOptions {
    /// The options of worker `slot` of the run at (`prefix`, `root`, `run_id`), whose
    /// coordinator is `parent_pid`. It announces [`PROTOCOL_VERSION`], unless the test
    /// hook `PEGASUS_FARM_ANNOUNCE_VERSION` holds another number.
    pub fn new(prefix: String, root: PathBuf, run_id: u64, slot: u32, parent_pid: u32) -> Self {
        let announce_version = std::env::var(ANNOUNCE_VERSION_VAR)
            .ok()
            .and_then(|text| text.parse().ok())
            .unwrap_or(PROTOCOL_VERSION);
        WorkerOptions {
            prefix,
            root,
            run_id,
            slot,
            parent_pid,
            announce_version,
            build_task: pegasus_envs::build_task,
        }
    }

    /// Reads the options the coordinator passes a worker (`--prefix P --root R
    /// --run-id N --slot N --parent-pid N`, after the program's own arguments), for a
    /// program that serves as its own farm's worker.
    pub fn from_args(args: &[String]) -> Result<WorkerOptions, FarmError> {
        let value = |flag: &str| {
            let at = args.iter().position(|a| a == flag);
            at.and_then(|i| args.get(i + 1)).ok_or_else(|| {
                FarmError::WorkerArguments(format!("{flag} and its value are missing"))
            })
        };
        let number = |flag: &str| {
            value(flag)?
                .parse::<u64>()
                .map_err(|e| FarmError::WorkerArguments(format!("{flag}: {e}")))
        };
        let narrow = |flag: &str| {
            u32::try_from(number(flag)?)
                .map_err(|e| FarmError::WorkerArguments(format!("{flag}: {e}")))
        };
        Ok(WorkerOptions::new(
            value("--prefix")?.clone(),
            PathBuf::from(value("--root")?),
            number("--run-id")?,
            narrow("--slot")?,
            narrow("--parent-pid")?,
        ))
    }
}

type ResultPublisher = Publisher<ipc::Service, [f64], ResultHeader>;

/// Runs a worker until the coordinator sends stop (`Ok`) or disappears.
///
/// A worker whose coordinator died without cleaning up (killed, or its host rank
/// lost) removes the run's shared memory and files on its way out.
pub fn serve(options: &WorkerOptions) -> Result<(), FarmError> {
    let result = serve_run(options);
    if coordinator_gone(options) {
        remove_orphaned(options);
    }
    result
}

fn serve_run(options: &WorkerOptions) -> Result<(), FarmError> {
    die_with_parent(options.parent_pid)?;
    iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Fatal);
    let (ports, task_subscriber) = Ports::open(options)?;
    let outbox = Outbox {
        results: &ports.results,
        wake: &ports.wake_coordinator,
        options,
    };
    let (task, settings) = join(&ports, task_subscriber, &outbox)?;
    serve_requests(&ports, &outbox, &task, &settings)
}

/// A worker's iceoryx2 ports in its coordinator's namespace. Fields drop in order:
/// the ports before the services and the node they belong to.
struct Ports {
    requests: Subscriber<ipc::Service, [f64], RequestHeader>,
    results: ResultPublisher,
    wake_coordinator: Notifier<ipc::Service>,
    woken: Listener<ipc::Service>,
    _services: Services,
    node: Node<ipc::Service>,
}

type TaskSubscriber = Subscriber<ipc::Service, [u8], TaskHeader>;

impl Ports {
    /// Opens the node and every port; the task's subscriber apart, as it is dropped
    /// once the task has arrived.
    fn open(options: &WorkerOptions) -> Result<(Ports, TaskSubscriber), FarmError> {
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
        let services = Services::new(&node, None)?;
        let task_subscriber = services
            .task
            .subscriber_builder()
            .create()
            .map_err(|e| FarmError::ipc("subscribe to the task", e))?;
        let requests = services
            .requests
            .subscriber_builder()
            .create()
            .map_err(|e| FarmError::ipc("subscribe to requests", e))?;
        let results = results_publisher(&services)?;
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
        let ports = Ports {
            requests,
            results,
            wake_coordinator,
            woken,
            _services: services,
            node,
        };
        Ok((ports, task_subscriber))
    }
}

/// The results' publisher: slices that grow by powers of two, and sends that retry
/// until delivered, but give up when the coordinator cannot be reached.
fn results_publisher(services: &Services) -> Result<ResultPublisher, FarmError> {
    services
        .results
        .publisher_builder()
        .initial_max_slice_len(1)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(4)
        .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
        .set_backpressure_handler(|info: &iceoryx2::port::BackpressureInfo| {
            // A full buffer of a coordinator that is gone never empties: a worker
            // told to stop gives up at once.
            if info.elapsed_time > SEND_TIMEOUT || pegasus_core::stop_requested().is_some() {
                BackpressureAction::DiscardDataAndFail
            } else {
                BackpressureAction::Retry
            }
        })
        .create()
        .map_err(|e| FarmError::ipc("publish results", e))
}

/// Joins the run: announces the worker, receives the task (a task it cannot build
/// is reported to the coordinator), and reports ready with its probe payoffs.
fn join(
    ports: &Ports,
    task_subscriber: TaskSubscriber,
    outbox: &Outbox<'_>,
) -> Result<(Task, TaskHeader), FarmError> {
    let options = outbox.options;
    let mut joined = outbox.header(ResultKind::Joined);
    joined.version = options.announce_version;
    joined.node_id = ports.node.id().value();
    outbox.send_header(joined)?;

    let (task, settings) = match receive_task(&task_subscriber, &ports.woken, options) {
        Ok(received) => received,
        Err(FarmError::Worker { message, .. }) => {
            outbox.send_error(&message)?;
            return Err(FarmError::Worker {
                slot: options.slot,
                message,
            });
        }
        Err(e) => return Err(e),
    };
    drop(task_subscriber);

    let mut ready = outbox.header(ResultKind::Ready);
    ready.version = options.announce_version;
    ready.dim = task.dim() as u64;
    ready.probe = probe_payoffs(&task);
    ready.node_id = ports.node.id().value();
    outbox.send_numbers(ready, &interface(&task))?;
    Ok((task, settings))
}

/// Serves requests until told to stop: takes every request that has arrived, then
/// computes the next piece of the current batch, or waits.
fn serve_requests(
    ports: &Ports,
    outbox: &Outbox<'_>,
    task: &Task,
    settings: &TaskHeader,
) -> Result<(), FarmError> {
    let options = outbox.options;
    let spin = Duration::from_nanos(settings.spin_nanos);
    let mut cache = NoiseCache::new(usize::try_from(settings.noise_budget).unwrap_or(usize::MAX));
    let mut batch: Option<Batch> = None;
    let mut values = Vec::new();
    let half_speed =
        std::env::var(HALF_SPEED_SLOT_VAR).is_ok_and(|s| s == options.slot.to_string());
    let mut stop_at_first_piece =
        std::env::var(STOP_SLOT_VAR).is_ok_and(|s| s == options.slot.to_string());
    loop {
        if take_requests(&ports.requests, outbox, task, &mut batch)? == Told::Stop {
            return Ok(());
        }
        let Some(current) = batch.as_mut().filter(|b| !b.queue.is_empty()) else {
            let arrived = || ports.requests.has_samples().unwrap_or(true);
            if !spin_then_block(&ports.woken, spin, IDLE_TICK, arrived)? {
                exit_if_told(options);
                parent_alive(options.parent_pid)?;
            }
            continue;
        };
        let piece = current.next_piece();
        if std::mem::take(&mut stop_at_first_piece) {
            // SAFETY: raising a signal at oneself has no memory effects.
            unsafe { libc::raise(libc::SIGSTOP) };
        }
        let started = Instant::now();
        outbox.send(current, piece, task, &mut cache, &mut values)?;
        if half_speed {
            std::thread::sleep(started.elapsed());
        }
    }
}

/// Whether the coordinator said stop.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Told {
    Stop,
    GoOn,
}

/// Takes every request that has arrived: a new batch, pieces taken over from others,
/// or pieces taken away to be computed elsewhere. A request that does not fit is
/// answered with an error and skipped; one of another protocol ends the worker.
fn take_requests(
    requests: &Subscriber<ipc::Service, [f64], RequestHeader>,
    outbox: &Outbox<'_>,
    task: &Task,
    batch: &mut Option<Batch>,
) -> Result<Told, FarmError> {
    let options = outbox.options;
    while let Some(sample) = requests
        .receive()
        .map_err(|e| FarmError::ipc("receive a request", e))?
    {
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
        let checked = RequestKind::try_from(header.kind)
            .map_err(|e| e.to_string())
            .and_then(|kind| {
                let scenarios = header.scenarios().map_err(|e| e.to_string())?;
                check_request(kind, &header, sample.payload().len(), task.dim())?;
                Ok((kind, scenarios))
            });
        let (kind, scenarios) = match checked {
            Ok(checked) => checked,
            Err(message) => {
                outbox.send_error(&message)?;
                continue;
            }
        };
        if kind == RequestKind::Stop {
            return Ok(Told::Stop);
        }
        let what = match kind {
            RequestKind::Statistics => Quantity::ObservationStatistics,
            _ => Quantity::Payoffs,
        };
        let same_batch = batch
            .as_ref()
            .is_some_and(|b| b.header.batch_id == header.batch_id);
        let mut queue = match batch.take() {
            Some(b) if same_batch => b.queue,
            _ => VecDeque::new(),
        };
        for a in header
            .assignments()
            .iter()
            .filter(|a| a.slot == options.slot)
        {
            if a.flags & REVOKE != 0 {
                queue = without(queue, a.start..a.end);
            } else {
                queue.push_back(a.start..a.end);
            }
        }
        *batch = Some(Batch {
            what,
            scenarios,
            header,
            sample,
            queue,
        });
    }
    Ok(Told::GoOn)
}

/// The batch a worker is computing: its request (the candidates) and the scenario
/// ranges it still has to compute, in order.
struct Batch {
    what: Quantity,
    scenarios: ScenarioSet,
    header: RequestHeader,
    sample: Sample<ipc::Service, [f64], RequestHeader>,
    queue: VecDeque<Range<u64>>,
}

impl Batch {
    /// Takes the next piece off the queue: from the front range's start to the next
    /// boundary of the batch's piece grid (or the range's end).
    fn next_piece(&mut self) -> Range<u64> {
        let size = 1u64 << self.header.piece_level.min(63);
        let front = &mut self.queue[0];
        let end = (front.start / size + 1).saturating_mul(size).min(front.end);
        let piece = front.start..end;
        front.start = end;
        if front.start == front.end {
            self.queue.pop_front();
        }
        piece
    }
}

/// `queue` with the scenarios `cut` taken out.
fn without(queue: VecDeque<Range<u64>>, cut: Range<u64>) -> VecDeque<Range<u64>> {
    let mut kept = VecDeque::new();
    for range in queue {
        let before = range.start..range.end.min(cut.start);
        let after = range.start.max(cut.end)..range.end;
        for part in [before, after] {
            if part.start < part.end {
                kept.push_back(part);
            }
        }
    }
    kept
}

/// Waits for the run's task sample and builds the task it describes. A spec that
/// cannot be read or built comes back as [`FarmError::Worker`] with the reason.
fn receive_task(
    subscriber: &Subscriber<ipc::Service, [u8], TaskHeader>,
    woken: &Listener<ipc::Service>,
    options: &WorkerOptions,
) -> Result<(Task, TaskHeader), FarmError> {
    let deadline = Instant::now() + TASK_TIMEOUT;
    loop {
        let received = subscriber
            .receive()
            .map_err(|e| FarmError::ipc("receive the task", e))?;
        if let Some(sample) = received {
            let header = *sample.user_header();
            if header.run_id != options.run_id {
                continue;
            }
            let refuse = |message: String| FarmError::Worker {
                slot: options.slot,
                message,
            };
            if header.version != PROTOCOL_VERSION {
                return Err(refuse(format!(
                    "the coordinator speaks farm protocol {}, this worker {PROTOCOL_VERSION}",
                    header.version
                )));
            }
            let spec = TaskSpec::from_json(sample.payload()).map_err(|e| refuse(e.to_string()))?;
            let task = (options.build_task)(&spec).map_err(|e| refuse(e.to_string()))?;
            if task.simulator().is_foreign() {
                return Err(refuse(format!(
                    "{} is stepped by Python workers (python -m pegasus.gym), not by pegasus",
                    spec.env
                )));
            }
            return Ok((task, header));
        }
        if Instant::now() > deadline {
            return Err(FarmError::CoordinatorGone);
        }
        let arrived = || subscriber.has_samples().unwrap_or(true);
        if !spin_then_block(woken, Duration::ZERO, IDLE_TICK, arrived)? {
            parent_alive(options.parent_pid)?;
        }
    }
}

/// What is wrong with a request of `kind`, if anything.
fn check_request(
    kind: RequestKind,
    header: &RequestHeader,
    payload_len: usize,
    dim: usize,
) -> Result<(), String> {
    if kind == RequestKind::Stop {
        return Ok(());
    }
    if header.dim != dim as u64 {
        return Err(format!(
            "the request has {} parameters per candidate, the task {dim}",
            header.dim
        ));
    }
    let one_candidate = kind != RequestKind::Statistics || header.candidates == 1;
    if header.candidates == 0
        || !one_candidate
        || header.candidates.checked_mul(header.dim) != Some(payload_len as u64)
    {
        return Err(format!(
            "the request carries {payload_len} numbers, not {} candidates of {}",
            header.candidates, header.dim
        ));
    }
    if header.piece_level > MAX_PIECE_LEVEL {
        return Err(format!(
            "pieces of level {} are coarser than the largest, {MAX_PIECE_LEVEL}",
            header.piece_level
        ));
    }
    let grid = (1u64 << header.piece_level) - 1;
    for a in header.assignments() {
        let aligned = a.start & grid == 0 && (a.end & grid == 0 || a.end == header.scenario_count);
        if a.start >= a.end || a.end > header.scenario_count || !aligned {
            return Err(format!(
                "assignment {}..{} does not fit {} scenarios in pieces of {}",
                a.start,
                a.end,
                header.scenario_count,
                grid + 1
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
        self.send_numbers(header, &[])
    }

    /// Sends `header` with `numbers` as the payload.
    fn send_numbers(&self, header: ResultHeader, numbers: &[f64]) -> Result<(), FarmError> {
        let mut sample = self
            .results
            .loan_slice(numbers.len())
            .map_err(|e| FarmError::ipc("loan a sample", e))?;
        sample.payload_mut().copy_from_slice(numbers);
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

    /// Computes one piece of `batch` (`rows` numbers per scenario, into `values`,
    /// reused from piece to piece), reduces it to its tree node and sends that
    /// node's cells, heartbeats going out meanwhile.
    fn send(
        &self,
        batch: &Batch,
        piece: Range<u64>,
        task: &Task,
        cache: &mut NoiseCache,
        values: &mut Vec<f64>,
    ) -> Result<(), FarmError> {
        let request = &batch.header;
        let rows = batch.what.rows(task, request.candidates as usize);
        let span = piece.start as usize..piece.end as usize;
        values.clear();
        values.resize(rows * span.len(), 0.0);
        let started = Instant::now();
        let mut last_beat = started;
        let mut beat_error = None;
        let mut heartbeat = || {
            if last_beat.elapsed() >= HEARTBEAT {
                last_beat = Instant::now();
                exit_if_told(self.options);
                if let Err(e) = self.send_header(self.header(ResultKind::Heartbeat)) {
                    beat_error.get_or_insert(e);
                }
            }
        };
        let steps = batch.what.compute(pegasus_core::BatchRange {
            task,
            scenarios: &batch.scenarios,
            thetas: batch.sample.payload(),
            range: span,
            cache,
            out: values,
            after_scenario: &mut heartbeat,
        });
        if let Some(e) = beat_error {
            return Err(e);
        }
        let id = NodeId {
            level: request.piece_level,
            index: piece.start >> request.piece_level,
        };
        let cells = reduce(values, rows, piece.start, id, request.scenario_count);
        let mut sample = self
            .results
            .loan_slice(rows * CELL_WIRE)
            .map_err(|e| FarmError::ipc("loan a result sample", e))?;
        for (cell, wire) in cells
            .iter()
            .zip(sample.payload_mut().chunks_exact_mut(CELL_WIRE))
        {
            cell.to_wire(wire);
        }
        let kind = match batch.what {
            Quantity::Payoffs => ResultKind::Payoffs,
            Quantity::ObservationStatistics => ResultKind::Statistics,
        };
        *sample.user_header_mut() = ResultHeader {
            request_id: request.request_id,
            batch_id: request.batch_id,
            start: piece.start,
            end: piece.end,
            rows: rows as u64,
            steps,
            compute_nanos: started.elapsed().as_nanos() as u64,
            ..self.header(kind)
        };
        sample
            .send()
            .map_err(|e| FarmError::ipc("send results to the coordinator", e))?;
        self.notify()
    }
}

/// Asks the kernel for a SIGTERM when the parent dies, then checks that the parent
/// is still the coordinator (it may have died before the request). SIGTERM only
/// sets the stop flag: a computing worker sees it within a heartbeat period and
/// leaves through [`exit_if_told`], an idle one within a tick.
fn die_with_parent(parent_pid: u32) -> Result<(), FarmError> {
    extern "C" fn on_term(signal: libc::c_int) {
        pegasus_core::request_stop(signal);
    }
    // SAFETY: the handler does one atomic store, which is async-signal-safe.
    unsafe {
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_term as *const () as libc::sighandler_t;
        libc::sigemptyset(&mut action.sa_mask);
        libc::sigaction(libc::SIGTERM, &action, std::ptr::null_mut());
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
        // Ctrl-C reaches the whole process group: only the coordinator decides.
        libc::signal(libc::SIGINT, libc::SIG_IGN);
    }
    parent_alive(parent_pid)
}

/// Exits at once after a SIGTERM: removing the run's files first if the coordinator
/// is gone (no one else will), exiting as SIGTERM's default would otherwise.
fn exit_if_told(options: &WorkerOptions) {
    if pegasus_core::stop_requested().is_some() {
        if coordinator_gone(options) {
            remove_orphaned(options);
        }
        std::process::exit(128 + libc::SIGTERM);
    }
}

/// Whether the coordinator is gone. A worker told to stop first gives a killed
/// coordinator a moment to finish dying: PDEATHSIG fires when the *thread* that
/// spawned the worker ends, and the worker is handed to one of the coordinator's
/// other threads, still alive for a few more instants, so its pid looks alive.
fn coordinator_gone(options: &WorkerOptions) -> bool {
    if pegasus_core::stop_requested().is_some() {
        let deadline = Instant::now() + DYING_COORDINATOR;
        while parent_alive(options.parent_pid).is_ok() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    parent_alive(options.parent_pid).is_err()
}

/// Removes the namespace of a run whose coordinator is gone.
fn remove_orphaned(options: &WorkerOptions) {
    crate::run_space::remove_namespace(&options.prefix, &options.root);
}

fn parent_alive(parent_pid: u32) -> Result<(), FarmError> {
    if unsafe { libc::getppid() } as u32 == parent_pid {
        Ok(())
    } else {
        Err(FarmError::CoordinatorGone)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Arbitrary request headers never panic a worker, and one it accepts has
        /// assignments inside the scenario set and a payload of whole candidates.
        #[test]
        fn arbitrary_request_headers_are_refused_or_fit(
            kind in any::<u32>(), split in 0u32..4, count in any::<u64>(), candidates in any::<u64>(),
            dim in 0u64..8, payload in 0usize..64, assignment_count in any::<u32>(),
            ranges in proptest::collection::vec((any::<u64>(), any::<u64>()), 0..4),
        ) {
            let mut header = RequestHeader {
                kind, split, scenario_count: count, candidates, dim, assignment_count,
                ..RequestHeader::default()
            };
            for (i, (start, end)) in ranges.iter().enumerate() {
                header.assignments[i] = crate::protocol::Assignment { slot: 0, flags: 0, start: *start, end: *end };
            }
            let Ok(kind) = RequestKind::try_from(header.kind) else { return Ok(()) };
            let Ok(scenarios) = header.scenarios() else { return Ok(()) };
            if check_request(kind, &header, payload, 3).is_ok() && kind != RequestKind::Stop {
                prop_assert_eq!(header.candidates * header.dim, payload as u64);
                for a in header.assignments() {
                    prop_assert!(a.start < a.end && a.end as usize <= scenarios.count);
                }
            }
        }
    }
}
