//! The coordinator: starts worker processes, hands each its task spec through shared
//! memory, deals out every batch's pieces (each worker its own share first, then
//! pieces taken over from the slowest), merges the tree nodes that come back, and
//! gives the pieces of workers that die or hang to the others.

use std::collections::HashMap;
use std::ffi::OsString;
use std::ops::Range;
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use iceoryx2::node::NodeView;
use iceoryx2::port::BackpressureAction;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use pegasus_core::reduction::{CELL_WIRE, reduce};
use pegasus_core::{
    BackendInfo, BatchTiming, Cell, EvalError, Evaluator, NodeId, PieceQueues, Quantity,
    ScenarioSet, Task, TaskSpec, TreeMerger, check_batch, piece_level, pieces, slices,
};

use crate::error::FarmError;
use crate::protocol::{
    Assignment, MAX_ASSIGNMENTS, PROTOCOL_VERSION, REVOKE, RequestHeader, RequestKind,
    ResultHeader, ResultKind, TaskHeader, interface, probe_payoffs,
};
use crate::run_space::RunSpace;
use crate::services::{Services, spin_then_block};

/// How the coordinator runs its workers.
#[derive(Clone, Debug)]
pub struct FarmOptions {
    /// Worker processes.
    pub workers: usize,
    /// The executable a worker runs.
    pub program: PathBuf,
    /// Its arguments (the subcommand), before those the farm adds: the run's address
    /// and the worker's slot.
    pub args: Vec<OsString>,
    /// Bytes of scenario noise the workers may keep between batches, in all.
    pub noise_budget: usize,
    /// Busy-poll time before blocking, on both sides (default 50 µs).
    pub spin: Duration,
    /// A worker with work that has not been heard from for this long is taken for
    /// hung, killed and replaced (default 2 s; computing workers send a heartbeat
    /// every 100 ms).
    pub stall_timeout: Duration,
    /// How long workers may take to start (default 30 s).
    pub startup_timeout: Duration,
    /// Worker failures tolerated in one run before giving up (default 16).
    pub max_failures: usize,
    /// Environment variables set for the workers (a Python worker's `PYTHONPATH`).
    pub env: Vec<(OsString, OsString)>,
    /// How the coordinator builds the task of a spec, to check the workers' probes
    /// against (the registry's `build_task`; a program with environments of its own
    /// passes its builder here and to its workers' [`crate::WorkerOptions`]).
    pub build_task: TaskBuilder,
}

/// Builds the task a spec describes.
pub type TaskBuilder = fn(&TaskSpec) -> Result<Task, pegasus_envs::EnvError>;

impl FarmOptions {
    /// Defaults for `workers` processes of `program args…`.
    pub fn new(workers: usize, program: PathBuf, args: Vec<OsString>) -> FarmOptions {
        FarmOptions {
            workers,
            program,
            args,
            noise_budget: 0,
            spin: Duration::from_micros(50),
            stall_timeout: Duration::from_secs(2),
            startup_timeout: Duration::from_secs(30),
            max_failures: 16,
            env: Vec::new(),
            build_task: pegasus_envs::build_task,
        }
    }
}

/// What happened in the run so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
struct FarmStats {
    /// Batches evaluated.
    batches: u64,
    /// Workers that died or hung and were replaced.
    failures: usize,
    /// Requests sent to re-run the slices of failed workers.
    recoveries: u64,
    /// Where the last batch's time went.
    last_timing: BatchTiming,
    /// Bytes published and received in the current batch.
    bytes: u64,
    /// Samples published and received in the current batch.
    messages: u64,
}

#[derive(Debug)]
struct WorkerProcess {
    slot: u32,
    child: Child,
    ready: bool,
    node_id: u128,
    last_heard: Instant,
}

/// The liveness poll of iceoryx2 nodes runs at most this often while waiting.
const NODE_POLL: Duration = Duration::from_millis(50);
/// The longest the coordinator blocks before checking on its workers.
const TICK: Duration = Duration::from_millis(10);
/// How long a stopping worker may take to exit before it is killed.
const STOP_GRACE: Duration = Duration::from_secs(2);
/// The same when a signal stopped the coordinator: mpirun sends a rank SIGKILL a
/// second after its SIGTERM, and a worker busy with a piece reads the stop only once
/// the piece is done; the coordinator removes the run's files itself before then.
const SIGNALLED_STOP_GRACE: Duration = Duration::from_millis(200);

/// The farm backend: an [`Evaluator`] over worker processes and iceoryx2 shared memory.
pub struct Farm {
    task: Task,
    options: FarmOptions,
    run_id: u64,
    /// The probe payoffs every worker must send: the coordinator's own, or for a
    /// foreign environment (which it cannot step) the first ready worker's.
    probe: Option<[f64; 2]>,
    /// The interface every worker must announce.
    interface: Vec<f64>,
    workers: Vec<WorkerProcess>,
    next_slot: u32,
    next_request: u64,
    stats: FarmStats,
    last_node_poll: Instant,
    /// When a batch last looked for dead or silent workers.
    last_reap: Instant,
    /// The task spec's JSON bytes, sent to every worker that joins.
    spec: Vec<u8>,
    // iceoryx2 ports, then the services and node, then the namespace: fields drop in
    // order, so the namespace is removed last.
    task_publisher: Publisher<ipc::Service, [u8], TaskHeader>,
    requests: Publisher<ipc::Service, [f64], RequestHeader>,
    results: Subscriber<ipc::Service, [f64], ResultHeader>,
    wake_workers: Notifier<ipc::Service>,
    woken: Listener<ipc::Service>,
    _services: Services,
    node: Node<ipc::Service>,
    config: Config,
    space: RunSpace,
    /// Dropped after the namespace: until then a second signal waits for the cleanup.
    _cleanup: pegasus_core::CleanupGuard,
}

impl std::fmt::Debug for Farm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Farm")
            .field("prefix", &self.space.prefix())
            .field("workers", &self.workers)
            .field("stats", &self.stats)
            .finish()
    }
}

/// Two payoffs equal as bits.
fn same_bits(a: [f64; 2], b: [f64; 2]) -> bool {
    a[0].to_bits() == b[0].to_bits() && a[1].to_bits() == b[1].to_bits()
}

impl Farm {
    /// Starts `options.workers` workers for the task of `spec` and waits until all are
    /// ready, each having built the same task (their probe payoffs equal ours).
    pub fn start(spec: &TaskSpec, options: FarmOptions) -> Result<Farm, FarmError> {
        iceoryx2::prelude::set_log_level_from_env_or(LogLevel::Fatal);
        let task = (options.build_task)(spec)?;
        let spec = spec.to_json();
        let workers = options.workers.max(1);
        if workers > MAX_ASSIGNMENTS {
            return Err(FarmError::Limits(format!(
                "at most {MAX_ASSIGNMENTS} farm workers, not {workers}"
            )));
        }
        let capacity = 2 * workers + 4;
        let space = RunSpace::create()?;
        let config = space.config()?;
        let node = NodeBuilder::new()
            .config(&config)
            .name(
                &NodeName::new("pegasus-coordinator")
                    .map_err(|e| FarmError::ipc("name the node", e))?,
            )
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|e| FarmError::ipc("create the coordinator node", e))?;
        let services = Services::new(&node, Some(capacity))?;
        let stall = options.stall_timeout;
        let task_publisher = services
            .task
            .publisher_builder()
            .initial_max_slice_len(spec.len().max(1))
            .create()
            .map_err(|e| FarmError::ipc("publish the task", e))?;
        let requests = services
            .requests
            .publisher_builder()
            .initial_max_slice_len(task.dim() * 16)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .set_backpressure_handler(move |info: &iceoryx2::port::BackpressureInfo| {
                if info.elapsed_time > stall {
                    BackpressureAction::DiscardData
                } else {
                    BackpressureAction::Retry
                }
            })
            .create()
            .map_err(|e| FarmError::ipc("publish requests", e))?;
        let results = services
            .results
            .subscriber_builder()
            .create()
            .map_err(|e| FarmError::ipc("subscribe to results", e))?;
        let wake_workers = services
            .wake_workers
            .notifier_builder()
            .create()
            .map_err(|e| FarmError::ipc("notify workers", e))?;
        let woken = services
            .wake_coordinator
            .listener_builder()
            .create()
            .map_err(|e| FarmError::ipc("listen for workers", e))?;

        let probe = (!task.simulator().is_foreign()).then(|| probe_payoffs(&task));
        let interface = interface(&task);
        let run_id = u64::from(std::process::id()) << 32
            | u64::from(
                std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map_or(0, |d| d.subsec_nanos()),
            );

        let mut farm = Farm {
            task,
            options,
            run_id,
            probe,
            interface,
            workers: Vec::new(),
            next_slot: 0,
            next_request: 0,
            stats: FarmStats::default(),
            last_node_poll: Instant::now(),
            last_reap: Instant::now(),
            spec,
            task_publisher,
            requests,
            results,
            wake_workers,
            woken,
            _services: services,
            node,
            config,
            space,
            _cleanup: pegasus_core::CleanupGuard::new(),
        };
        for _ in 0..workers {
            farm.spawn()?;
        }
        farm.wait_until_ready()?;
        Ok(farm)
    }

    fn spawn(&mut self) -> Result<(), FarmError> {
        let slot = self.next_slot;
        self.next_slot += 1;
        let mut command = Command::new(&self.options.program);
        command
            .args(&self.options.args)
            .arg("--prefix")
            .arg(self.space.prefix())
            .arg("--root")
            .arg(self.space.root())
            .args(["--run-id", &self.run_id.to_string()])
            .args(["--slot", &slot.to_string()])
            .args(["--parent-pid", &std::process::id().to_string()])
            .envs(self.options.env.iter().map(|(k, v)| (k, v)))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            // A group of its own: a signal meant for the coordinator's group (Ctrl-C,
            // mpirun ending a job) reaches the coordinator alone, which stops its
            // workers itself; a worker whose coordinator dies cleans up (PDEATHSIG).
            .process_group(0);
        let child = command.spawn().map_err(|source| FarmError::Spawn {
            slot,
            program: self.options.program.display().to_string(),
            source,
        })?;
        self.workers.push(WorkerProcess {
            slot,
            child,
            ready: false,
            node_id: 0,
            last_heard: Instant::now(),
        });
        Ok(())
    }

    /// Waits for every started worker to report ready.
    fn wait_until_ready(&mut self) -> Result<(), FarmError> {
        while self.workers.iter().any(|w| !w.ready) {
            self.drain(|_, _, _| Ok(()))?;
            // A worker that dies or stays silent while it starts is replaced like one
            // that fails later, within the run's failure allowance.
            self.reap(&[])?;
            if let Some(signal) = pegasus_core::stop_requested() {
                return Err(FarmError::Interrupted(signal));
            }
            let _ = self.woken.timed_wait(|_| {}, TICK);
        }
        Ok(())
    }

    /// Handles every result sample that has arrived; payoffs go to `deliver`.
    fn drain(
        &mut self,
        mut deliver: impl FnMut(ResultKind, &ResultHeader, &[f64]) -> Result<(), FarmError>,
    ) -> Result<(), FarmError> {
        loop {
            let sample = match self.results.receive() {
                Ok(Some(sample)) => sample,
                Ok(None) => return Ok(()),
                // A sample of a worker whose memory is already gone: nothing to read
                // now; the next tick tries again, and a lost range is re-run.
                Err(_) => return Ok(()),
            };
            let header = *sample.user_header();
            if header.run_id != self.run_id {
                continue;
            }
            self.stats.bytes += (size_of::<ResultHeader>() + size_of_val(sample.payload())) as u64;
            self.stats.messages += 1;
            let Some(worker) = self.workers.iter_mut().find(|w| w.slot == header.slot) else {
                continue; // a worker already declared dead
            };
            worker.last_heard = Instant::now();
            let kind = ResultKind::try_from(header.kind).map_err(|e| FarmError::Worker {
                slot: header.slot,
                message: format!("sent a message of {e}"),
            })?;
            match kind {
                ResultKind::Joined | ResultKind::Ready if header.version != PROTOCOL_VERSION => {
                    return Err(FarmError::VersionMismatch {
                        slot: header.slot,
                        theirs: header.version,
                        ours: PROTOCOL_VERSION,
                    });
                }
                ResultKind::Joined => {
                    worker.node_id = header.node_id;
                    self.send_task()?;
                }
                ResultKind::Ready => {
                    let interface = sample.payload();
                    let same_interface = interface.len() == self.interface.len()
                        && interface
                            .iter()
                            .zip(&self.interface)
                            .all(|(a, b)| a.to_bits() == b.to_bits());
                    if !same_interface {
                        return Err(FarmError::TaskMismatch {
                            slot: header.slot,
                            detail: format!(
                                "its environment has the interface {interface:?}, the task {:?} \
                                 ([observation components, actions (0: a box), action components, \
                                 low…, high…])",
                                self.interface
                            ),
                        });
                    }
                    let probe = *self.probe.get_or_insert(header.probe);
                    if header.dim as usize != self.task.dim() || !same_bits(header.probe, probe) {
                        let whose = if self.task.simulator().is_foreign() {
                            "the first worker's"
                        } else {
                            "the coordinator's"
                        };
                        return Err(FarmError::TaskMismatch {
                            slot: header.slot,
                            detail: format!(
                                "{} parameters and probe payoffs {:?}, {whose} {} and {:?}",
                                header.dim,
                                header.probe,
                                self.task.dim(),
                                probe
                            ),
                        });
                    }
                    worker.ready = true;
                    worker.node_id = header.node_id;
                }
                ResultKind::Error => {
                    return Err(FarmError::Worker {
                        slot: header.slot,
                        message: header.message(),
                    });
                }
                ResultKind::Payoffs
                | ResultKind::Statistics
                | ResultKind::RawPayoffs
                | ResultKind::RawStatistics => deliver(kind, &header, sample.payload())?,
                ResultKind::Heartbeat => {} // being heard from is all it says
            }
        }
    }

    /// Publishes the task spec to the workers that wait for it.
    fn send_task(&mut self) -> Result<(), FarmError> {
        let header = TaskHeader {
            version: PROTOCOL_VERSION,
            reserved: 0,
            run_id: self.run_id,
            spin_nanos: u64::try_from(self.options.spin.as_nanos()).unwrap_or(u64::MAX),
            noise_budget: (self.options.noise_budget / self.options.workers.max(1)) as u64,
        };
        let mut sample = self
            .task_publisher
            .loan_slice_uninit(self.spec.len())
            .map_err(|e| FarmError::ipc("loan the task sample", e))?;
        *sample.user_header_mut() = header;
        sample
            .write_from_slice(&self.spec)
            .send()
            .map_err(|e| FarmError::ipc("send the task", e))?;
        self.wake_workers
            .notify()
            .map_err(|e| FarmError::ipc("wake the workers", e))?;
        Ok(())
    }

    /// Publishes one request and wakes the workers.
    fn publish(
        &mut self,
        kind: RequestKind,
        batch_id: u64,
        piece_level: u32,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        assignments: &[Assignment],
    ) -> Result<(), FarmError> {
        if assignments.len() > MAX_ASSIGNMENTS {
            return Err(FarmError::Limits(format!(
                "a request holds at most {MAX_ASSIGNMENTS} assignments"
            )));
        }
        self.next_request += 1;
        let mut header = RequestHeader {
            kind: kind as u32,
            run_id: self.run_id,
            request_id: self.next_request,
            batch_id,
            assignment_count: assignments.len() as u32,
            candidates: (thetas.len() / self.task.dim().max(1)) as u64,
            dim: self.task.dim() as u64,
            piece_level,
            ..RequestHeader::default()
        };
        header.set_scenarios(scenarios);
        header.assignments[..assignments.len()].copy_from_slice(assignments);
        let mut sample = self
            .requests
            .loan_slice_uninit(thetas.len())
            .map_err(|e| FarmError::ipc("loan a request sample", e))?;
        *sample.user_header_mut() = header;
        self.stats.bytes += (size_of::<RequestHeader>() + size_of_val(thetas)) as u64;
        self.stats.messages += 1;
        let sample = sample.write_from_slice(thetas);
        sample
            .send()
            .map_err(|e| FarmError::ipc("send a request", e))?;
        self.wake_workers
            .notify()
            .map_err(|e| FarmError::ipc("wake the workers", e))?;
        Ok(())
    }

    /// Finds workers that died or hung, kills and replaces them, and returns the
    /// slots that failed.
    fn reap(&mut self, busy: &[u32]) -> Result<Vec<u32>, FarmError> {
        let mut failed: Vec<(usize, String)> = Vec::new();
        let dead_nodes = if self.last_node_poll.elapsed() >= NODE_POLL {
            self.last_node_poll = Instant::now();
            self.dead_nodes()
        } else {
            Vec::new()
        };
        for (i, worker) in self.workers.iter_mut().enumerate() {
            let reason = if let Ok(Some(status)) = worker.child.try_wait() {
                Some(format!("worker {} exited ({status})", worker.slot))
            } else if worker.ready && dead_nodes.contains(&worker.node_id) {
                Some(format!("worker {}'s node is dead", worker.slot))
            } else if busy.contains(&worker.slot)
                && worker.last_heard.elapsed() > self.options.stall_timeout
            {
                Some(format!(
                    "worker {} was silent for {:?} and was killed",
                    worker.slot, self.options.stall_timeout
                ))
            } else if !worker.ready && worker.last_heard.elapsed() > self.options.startup_timeout {
                Some(format!("worker {} did not start in time", worker.slot))
            } else {
                None
            };
            if let Some(reason) = reason {
                failed.push((i, reason));
            }
        }
        let mut slots = Vec::new();
        for (i, reason) in failed.into_iter().rev() {
            let mut worker = self.workers.remove(i);
            let _ = worker.child.kill();
            let _ = worker.child.wait();
            slots.push(worker.slot);
            self.stats.failures += 1;
            if self.stats.failures > self.options.max_failures {
                return Err(FarmError::TooManyFailures {
                    failures: self.stats.failures,
                    last: reason,
                });
            }
            self.spawn()?;
        }
        if !slots.is_empty() {
            let _ = self.node.try_cleanup_dead_nodes();
        }
        Ok(slots)
    }

    /// Ids of the run's iceoryx2 nodes whose process died.
    fn dead_nodes(&self) -> Vec<u128> {
        let mut dead = Vec::new();
        let _ = Node::<ipc::Service>::list(&self.config, |state| {
            if let NodeState::Dead(view) = &state {
                dead.push(view.id().value());
            }
            CallbackProgression::Continue
        });
        dead
    }

    /// One batch through the workers: the `rows` numbers of every scenario of `range`
    /// (a batch's payoffs, or one candidate's observation statistics), computed piece
    /// by piece and merged into `into`; returns the steps simulated. [`Round`] deals
    /// the pieces; this loop publishes, collects, finds the dead and waits.
    fn run_batch(
        &mut self,
        kind: RequestKind,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        rows: usize,
        range: Range<u64>,
        into: &mut TreeMerger,
    ) -> Result<u64, FarmError> {
        self.stats.batches += 1;
        let started = Instant::now();
        self.stats.bytes = 0;
        self.stats.messages = 0;
        let mut round = Round::deal(
            kind,
            self.stats.batches,
            rows,
            scenarios,
            &range,
            self.ready_slots(),
        );
        self.heard_now(&round.slots);
        loop {
            if !round.outgoing.is_empty() {
                let outgoing = std::mem::take(&mut round.outgoing);
                for chunk in outgoing.chunks(MAX_ASSIGNMENTS) {
                    let (batch_id, level) = (round.expected.batch_id, round.expected.grid.level);
                    self.publish(kind, batch_id, level, scenarios, thetas, chunk)?;
                }
            }
            let mut deliver = |kind: ResultKind, header: &ResultHeader, numbers: &[f64]| {
                round.deliver(kind, header, numbers, into)
            };
            self.drain(&mut deliver)?;
            if round.left == 0 {
                break;
            }
            // Workers that became ready during the batch join it.
            round.admit(&self.ready_slots());
            // A batch brings ~8 results per worker: looking for dead workers (a
            // waitpid each) after every one would cost O(W²) a batch; once a tick
            // finds a death just as soon as the loop would block for one.
            if self.last_reap.elapsed() >= TICK {
                self.last_reap = Instant::now();
                for slot in self.reap(&round.busy())? {
                    round.lose(slot);
                }
            }
            if round.redistribute(&mut self.stats.recoveries) {
                let given: Vec<u32> = round.outgoing.iter().map(|a| a.slot).collect();
                self.heard_now(&given);
            }
            if let Some(signal) = pegasus_core::stop_requested() {
                // A request of a batch of its own with nothing in it: every worker drops
                // what it still had of this one after its current piece, and waits.
                self.stats.batches += 1;
                let (cancel, level) = (self.stats.batches, round.expected.grid.level);
                let _ = self.publish(kind, cancel, level, scenarios, thetas, &[]);
                return Err(FarmError::Interrupted(signal));
            }
            if round.outgoing.is_empty() {
                let arrived = || self.results.has_samples().unwrap_or(true);
                spin_then_block(&self.woken, self.options.spin, TICK, arrived)?;
            }
        }
        self.stats.last_timing = BatchTiming {
            wall: started.elapsed(),
            compute: round.computing.values().copied().max().unwrap_or_default(),
            bytes: self.stats.bytes,
            messages: self.stats.messages,
        };
        Ok(round.steps)
    }

    /// Slots of the workers that are ready, in slot order.
    fn ready_slots(&self) -> Vec<u32> {
        self.workers
            .iter()
            .filter(|w| w.ready)
            .map(|w| w.slot)
            .collect()
    }

    /// Starts the silence clock of `slots` afresh: they were just given work.
    fn heard_now(&mut self, slots: &[u32]) {
        for worker in self.workers.iter_mut().filter(|w| slots.contains(&w.slot)) {
            worker.last_heard = Instant::now();
        }
    }
}

/// The piece grid of one batch.
struct Grid {
    level: u32,
    m: u64,
    /// Where the batch's range ends (`m`, or a multiple of the piece size).
    end: u64,
}

impl Grid {
    /// The scenarios of the pieces `pieces`.
    fn scenarios(&self, pieces: &Range<u64>) -> Range<u64> {
        pieces.start << self.level..(pieces.end << self.level).min(self.end).min(self.m)
    }

    fn assignment(&self, slot: u32, flags: u32, pieces: &Range<u64>) -> Assignment {
        let scenarios = self.scenarios(pieces);
        Assignment {
            slot,
            flags,
            start: scenarios.start,
            end: scenarios.end,
        }
    }
}

/// One batch on the workers: which pieces each worker holds, which are done, and
/// the assignments still to publish.
///
/// Every ready worker is dealt its share of the pieces; whenever one has none left,
/// it takes over the back half of the unstarted pieces of the one with the most (a
/// request that revokes them from that worker and gives them to it). The pieces of a
/// worker that dies or hangs go to the others.
struct Round {
    expected: Expected,
    /// The slot of each queue (`u32::MAX`: a lost worker's, or nobody's yet).
    slots: Vec<u32>,
    queues: PieceQueues,
    /// Pieces of lost workers, to deal again.
    orphaned: Vec<Range<u64>>,
    done: Vec<bool>,
    left: usize,
    steps: u64,
    computing: HashMap<u32, Duration>,
    outgoing: Vec<Assignment>,
}

impl Round {
    /// Deals the batch's pieces among the workers of `slots`.
    fn deal(
        kind: RequestKind,
        batch_id: u64,
        rows: usize,
        scenarios: &ScenarioSet,
        range: &Range<u64>,
        mut slots: Vec<u32>,
    ) -> Round {
        let m = scenarios.count as u64;
        let level = piece_level(range, m, slots.len());
        let all = pieces(range, level);
        let mut queues = PieceQueues::new(all.clone(), slots.len().max(1));
        let mut orphaned = Vec::new();
        if slots.is_empty() {
            slots.push(u32::MAX); // nobody: everything waits for a worker to be ready
            orphaned = queues.take_all(0);
        }
        let grid = Grid {
            level,
            m,
            end: range.end,
        };
        let outgoing: Vec<Assignment> = (0..slots.len())
            .filter(|&w| slots[w] != u32::MAX)
            .flat_map(|w| {
                let (slot, grid) = (slots[w], &grid);
                queues.queue(w).map(move |p| grid.assignment(slot, 0, p))
            })
            .collect();
        let done = vec![false; (all.end - all.start) as usize];
        Round {
            expected: Expected {
                kind: match kind {
                    RequestKind::Statistics => ResultKind::Statistics,
                    _ => ResultKind::Payoffs,
                },
                batch_id,
                rows,
                grid,
                all,
            },
            left: done.len(),
            done,
            slots,
            queues,
            orphaned,
            steps: 0,
            computing: HashMap::new(),
            outgoing,
        }
    }

    /// Takes in one result: a piece of this batch, merged into `into` once.
    fn deliver(
        &mut self,
        kind: ResultKind,
        header: &ResultHeader,
        numbers: &[f64],
        into: &mut TreeMerger,
    ) -> Result<(), FarmError> {
        let Some((piece, cells)) = accept(&self.expected, kind, header, numbers)? else {
            return Ok(()); // a stray result of another batch or kind
        };
        let seen = &mut self.done[(piece - self.expected.all.start) as usize];
        if *seen {
            return Ok(()); // computed twice (taken over as it finished)
        }
        *seen = true;
        self.left -= 1;
        let level = self.expected.grid.level;
        into.insert(
            NodeId {
                level,
                index: piece,
            },
            cells,
        )
        .map_err(|e| FarmError::Worker {
            slot: header.slot,
            message: e.to_string(),
        })?;
        self.queues.complete(piece);
        self.steps += header.steps;
        *self.computing.entry(header.slot).or_default() +=
            Duration::from_nanos(header.compute_nanos);
        Ok(())
    }

    /// Gives a queue to each of `ready` that has none yet.
    fn admit(&mut self, ready: &[u32]) {
        for &slot in ready {
            if !self.slots.contains(&slot) {
                self.slots.push(slot);
                self.queues.add_worker();
            }
        }
    }

    /// The slots that still hold pieces.
    fn busy(&self) -> Vec<u32> {
        (0..self.slots.len())
            .filter(|&w| self.queues.remaining(w) > 0)
            .map(|w| self.slots[w])
            .collect()
    }

    /// Takes the pieces of a worker that died, to deal again.
    fn lose(&mut self, slot: u32) {
        if let Some(w) = self.slots.iter().position(|&s| s == slot) {
            self.orphaned.extend(self.queues.take_all(w));
            self.slots[w] = u32::MAX;
        }
    }

    /// Deals the orphaned pieces among the live workers, and lets each idle one take
    /// over the back half of the busiest one's unstarted pieces. Returns whether any
    /// worker lives (and so whether the assignments went anywhere).
    fn redistribute(&mut self, recoveries: &mut u64) -> bool {
        let live: Vec<usize> = (0..self.slots.len())
            .filter(|&w| self.slots[w] != u32::MAX)
            .collect();
        if live.is_empty() {
            return false;
        }
        let grid = &self.expected.grid;
        for orphan in self.orphaned.drain(..) {
            let count = (orphan.end - orphan.start) as usize;
            for (&w, share) in live.iter().zip(slices(count, live.len())) {
                let share = orphan.start + share.start as u64..orphan.start + share.end as u64;
                self.outgoing
                    .push(grid.assignment(self.slots[w], 0, &share));
                self.queues.give(w, share);
            }
            *recoveries += 1;
        }
        for &thief in &live {
            if self.queues.remaining(thief) > 0 {
                continue;
            }
            let Some(steal) = self.queues.steal(thief, true) else {
                continue;
            };
            let (victim, thief) = (self.slots[steal.victim], self.slots[thief]);
            self.outgoing
                .push(grid.assignment(victim, REVOKE, &steal.pieces));
            self.outgoing.push(grid.assignment(thief, 0, &steal.pieces));
        }
        true
    }
}

/// What the results of one batch must be: their kind, the batch, their rows, and the
/// piece grid they fall on.
struct Expected {
    kind: ResultKind,
    batch_id: u64,
    rows: usize,
    grid: Grid,
    /// The batch's pieces.
    all: Range<u64>,
}

/// The piece and cells a result of `kind` carries: `None` for a stray one (another
/// batch or kind), an error for one of this batch that does not fit it (a piece off
/// the grid, the wrong number of rows or numbers, numbers that are no cells).
fn accept(
    expected: &Expected,
    kind: ResultKind,
    header: &ResultHeader,
    numbers: &[f64],
) -> Result<Option<(u64, Vec<Cell>)>, FarmError> {
    let Expected {
        kind: expected,
        batch_id,
        rows,
        ref grid,
        ref all,
    } = *expected;
    let raw = match (expected, kind) {
        (ResultKind::Payoffs, ResultKind::RawPayoffs)
        | (ResultKind::Statistics, ResultKind::RawStatistics) => true,
        _ if kind == expected => false,
        _ => return Ok(None),
    };
    if header.batch_id != batch_id {
        return Ok(None);
    }
    let bad = |message: String| FarmError::Worker {
        slot: header.slot,
        message,
    };
    let piece = header.start >> grid.level;
    if !all.contains(&piece)
        || header.start != piece << grid.level
        || grid.scenarios(&(piece..piece + 1)).end != header.end
    {
        return Err(bad(format!(
            "sent the scenarios {}..{}, which are no piece of the batch",
            header.start, header.end
        )));
    }
    if raw {
        let span = header.end - header.start;
        if header.rows != rows as u64 || Some(numbers.len() as u64) != span.checked_mul(rows as u64)
        {
            return Err(bad(format!(
                "sent {} numbers in {} rows for {rows} rows of {span} scenarios",
                numbers.len(),
                header.rows
            )));
        }
        let id = NodeId {
            level: grid.level,
            index: piece,
        };
        return Ok(Some((
            piece,
            reduce(numbers, rows, header.start, id, grid.m),
        )));
    }
    if header.rows != rows as u64 || Some(numbers.len()) != rows.checked_mul(CELL_WIRE) {
        return Err(bad(format!(
            "sent {} numbers in {} rows for {rows} rows",
            numbers.len(),
            header.rows
        )));
    }
    let cells: Option<Vec<Cell>> = numbers
        .chunks_exact(CELL_WIRE)
        .map(Cell::from_wire)
        .collect();
    let cells = cells.ok_or_else(|| bad("sent numbers that are no partial results".into()))?;
    Ok(Some((piece, cells)))
}

impl Evaluator for Farm {
    fn task(&self) -> &Task {
        &self.task
    }

    fn backend(&self) -> BackendInfo {
        BackendInfo {
            name: "farm",
            workers: self.options.workers,
        }
    }

    fn compute_range(
        &mut self,
        what: Quantity,
        scenarios: &ScenarioSet,
        thetas: &[f64],
        range: std::ops::Range<usize>,
        into: &mut TreeMerger,
    ) -> Result<u64, EvalError> {
        let candidates = check_batch(&self.task, scenarios, thetas)?;
        let rows = what.rows(&self.task, candidates);
        let kind = match what {
            Quantity::Payoffs => RequestKind::Evaluate,
            Quantity::ObservationStatistics => RequestKind::Statistics,
        };
        let range = range.start as u64..range.end as u64;
        self.run_batch(kind, scenarios, thetas, rows, range, into)
            .map_err(|e| EvalError::Backend(Box::new(e)))
    }

    fn last_timing(&self) -> Option<BatchTiming> {
        (self.stats.batches > 0).then_some(self.stats.last_timing)
    }

    fn failures(&self) -> usize {
        self.stats.failures
    }
}

impl Drop for Farm {
    fn drop(&mut self) {
        let stop = ScenarioSet::training(0, 0);
        let _ = self.publish(RequestKind::Stop, 0, 0, &stop, &[], &[]);
        let grace = match pegasus_core::stop_requested() {
            Some(_) => SIGNALLED_STOP_GRACE,
            None => STOP_GRACE,
        };
        let deadline = Instant::now() + grace;
        while Instant::now() < deadline
            && self
                .workers
                .iter_mut()
                .any(|w| matches!(w.child.try_wait(), Ok(None)))
        {
            std::thread::sleep(Duration::from_millis(2));
        }
        for worker in &mut self.workers {
            let _ = worker.child.kill();
            let _ = worker.child.wait();
        }
        // At once, not when the fields drop: a process told to stop (mpirun ending a
        // job) may be killed a moment later, and its workers are gone already.
        self.space.remove();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// Arbitrary result headers never panic the coordinator, and one it accepts
        /// is a piece of the batch with one cell per row.
        #[test]
        fn arbitrary_result_headers_are_accepted_only_where_they_fit(
            start in 0u64..40, end in 0u64..40, batch in 0u64..3,
            header_rows in 0u64..6, numbers in 0usize..40, kind in 1u32..9,
            rows in 1usize..5, m in 1u64..40, level in 0u32..4,
        ) {
            let grid = Grid { level, m, end: m };
            let all = pieces(&(0..m), level);
            let header = ResultHeader { start, end, batch_id: batch, rows: header_rows, ..ResultHeader::default() };
            let Ok(kind) = ResultKind::try_from(kind) else { return Ok(()) };
            let payload: Vec<f64> = (0..numbers).map(|i| if i % 4 == 2 { -1.0 } else { 0.5 }).collect();
            let expected = Expected { kind: ResultKind::Payoffs, batch_id: 1, rows, grid, all: all.clone() };
            if let Ok(Some((piece, cells))) = accept(&expected, kind, &header, &payload) {
                prop_assert!(all.contains(&piece));
                prop_assert_eq!(cells.len(), rows);
                let mut merger = TreeMerger::new(rows, m);
                let id = NodeId { level, index: piece };
                prop_assert!(merger.insert(id, cells).is_ok());
            }
        }
    }
}
