//! `bench`: one workload on every backend, timed round by round, with the farm's
//! overhead and its empty-batch round trip; every backend must give the same bits.

use std::time::{Duration, Instant};

use pegasus_core::{Evaluator, ScenarioSet, TaskSpec};
use serde::Serialize;

use crate::backends::builder::{BackendKind, BackendSpec, FarmSettings, build_evaluator};
use crate::process::error::SessionError;
use crate::run::progress_view::ProgressView;

/// Noise kept between batches by every contender.
const NOISE_BUDGET: usize = 512 << 20;

/// What to measure.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// The workload: task and scenario count.
    pub spec: TaskSpec,
    /// The K candidates, flat.
    pub thetas: Vec<f64>,
    /// Farm worker counts to measure.
    pub farm_workers: Vec<usize>,
    /// The in-process thread count to compare with [default: the cores there are].
    pub threads: Option<usize>,
    /// Timed batches per backend.
    pub repeats: usize,
    /// Round trips timed for the empty-batch figure.
    pub round_trips: usize,
    /// How the farms run.
    pub farm: FarmSettings,
    /// The MPI ranks to measure too (under mpirun): each rank's local backend and
    /// its threads or processes.
    pub mpi: Option<(BackendKind, usize)>,
    /// How progress is shown: a batch is a step.
    pub progress: crate::run::progress_view::ProgressMode,
}

/// One backend's figures.
#[derive(Clone, Debug, Serialize)]
pub struct BackendFigures {
    /// Backend name.
    pub backend: &'static str,
    /// Threads or processes.
    pub workers: usize,
    /// Steps per second (median batch).
    pub steps_per_second: f64,
    /// Against the serial backend.
    pub speedup_over_serial: f64,
    /// Against the threaded backend.
    pub ratio_to_threads: f64,
    /// Median batch time.
    pub seconds_per_batch: f64,
    /// Median wall time minus the longest compute (farm, mpi).
    pub overhead_seconds: Option<f64>,
    /// Bytes the coordinator sent and received per batch (farm, mpi).
    pub bytes_per_batch: Option<u64>,
    /// Messages the coordinator sent and received per batch (farm and MPI).
    pub messages_per_batch: Option<u64>,
    /// Every value equal to the serial backend's, bit for bit.
    pub identical_to_serial: bool,
}

/// The median empty-batch round trip of a farm or of the MPI ranks.
#[derive(Clone, Debug, Serialize)]
pub struct RoundTrip {
    /// `farm` or `mpi`.
    pub backend: &'static str,
    /// Worker processes, or ranks.
    pub workers: usize,
    /// The spin before blocking, in µs.
    pub spin_us: u64,
    /// Median µs, spinning first.
    pub median_us: f64,
    /// Median µs, blocking at once (farm).
    pub no_spin_median_us: Option<f64>,
}

/// All the figures of a run, as `bench --json` prints them.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The environment id.
    pub env: String,
    /// Scenarios per batch.
    pub scenarios: usize,
    /// Candidates per batch.
    pub candidates: usize,
    /// Steps per episode.
    pub horizon: usize,
    /// Timed batches per backend.
    pub repeats: usize,
    /// Steps one batch simulates.
    pub steps_per_batch: u64,
    /// One row per backend.
    pub results: Vec<BackendFigures>,
    /// The farm's (and the MPI ranks') round trips.
    pub empty_batch_round_trip: Vec<RoundTrip>,
}

impl BenchConfig {
    /// The workload: `candidates` copies of the policy of `policy_file` (or, without
    /// one, a linear policy: cartpole's balancing one, the helicopter's hovering one,
    /// zeros elsewhere), each scaled a little differently, on `scenarios` scenarios of
    /// seed 1 and `horizon` steps.
    pub fn workload(
        env: &str,
        policy_file: Option<&std::path::Path>,
        horizon: Option<usize>,
        scenarios: usize,
        candidates: usize,
    ) -> Result<(TaskSpec, Vec<f64>), SessionError> {
        if pegasus_core::is_foreign(env) {
            return Err(SessionError::setting(
                "--env",
                format!(
                    "{env}: pegasus bench measures the Rust simulators against each other; \
                     `cargo bench --bench gym_workers_speed` measures Python workers"
                ),
            ));
        }
        let what = format!("--scenarios {scenarios} × --candidates {candidates}");
        // A piece's numbers are what a thread or worker holds at a time.
        let held = scenarios.min(1 << pegasus_core::reduction::MAX_PIECE_LEVEL);
        crate::backends::guard::check_table_fits(candidates, held, &what)?;
        let python = FarmSettings::default_python();
        let (spec, theta) = crate::backends::objective_spec::build_spec(
            &crate::backends::objective_spec::ObjectiveChoice {
                env,
                env_config: None,
                env_config_source: env,
                policy: match policy_file {
                    Some(path) => crate::backends::objective_spec::PolicyChoice::File(path),
                    None => crate::backends::objective_spec::PolicyChoice::Class {
                        kind: pegasus_core::PolicyKind::Linear,
                        bias: None,
                        hidden: &[],
                    },
                },
                horizon,
                discount: 1.0,
                seed: 1,
                scenarios,
                python: &python,
            },
        )?;
        let base = match policy_file {
            None if env == "cartpole" => pegasus_envs::BALANCING_POLICY.to_vec(),
            None if env == "helicopter-hover" => pegasus_envs::HOVERING_POLICY.to_vec(),
            _ => theta,
        };
        let thetas = (0..candidates)
            .flat_map(|c| base.iter().map(move |w| w * (1.0 + 0.001 * c as f64)))
            .collect();
        Ok((spec, thetas))
    }
}

/// A backend under measurement.
struct Contender {
    evaluator: Box<dyn Evaluator>,
    times: Vec<f64>,
    overheads: Vec<f64>,
    bytes: Option<u64>,
    messages: Option<u64>,
}

pub(crate) fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

pub(crate) fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// The MPI backend `bench --backend mpi` measures: ranks over `local` backends of
/// `workers` threads or processes each, with the bench's noise budget.
pub fn mpi_backend(local: BackendKind, workers: usize, farm: &FarmSettings) -> BackendSpec {
    BackendSpec {
        local,
        ..backend(BackendKind::Mpi, workers, farm)
    }
}

fn backend(kind: BackendKind, workers: usize, farm: &FarmSettings) -> BackendSpec {
    BackendSpec {
        kind,
        local: BackendKind::Inproc,
        workers,
        noise_memory: NOISE_BUDGET,
        farm: farm.clone(),
    }
}

/// Measures serial, threads and each farm size on the same batch, round by round (so
/// that drift of the machine's speed hits all of them alike), after a warm-up batch
/// each; refuses to report if any backend's values differ from serial's.
pub fn bench(config: &BenchConfig) -> Result<BenchReport, SessionError> {
    let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
    let threads = config.threads.unwrap_or(cores);
    check_counts(config, threads)?;
    let mpi = config
        .mpi
        .map(|(local, workers)| mpi_backend(local, workers, &config.farm));
    let mut contenders = contenders(config, threads, mpi.as_ref())?;
    let dim = contenders[0].evaluator.task().dim().max(1);
    let steps_per_batch = time_rounds(config, &mut contenders, dim)?;
    let results = figures(&mut contenders, steps_per_batch);
    drop(contenders);
    let empty_batch_round_trip = round_trips(config, mpi.as_ref())?;
    Ok(BenchReport {
        env: config.spec.env.clone(),
        scenarios: config.spec.scenarios.count,
        candidates: config.thetas.len() / dim,
        horizon: config.spec.horizon,
        repeats: config.repeats,
        steps_per_batch,
        results,
        empty_batch_round_trip,
    })
}

/// Refuses counts beyond what a bench can mean, naming the flag.
fn check_counts(config: &BenchConfig, threads: usize) -> Result<(), SessionError> {
    for (flag, count, most) in [
        ("--repeats", config.repeats, 100_000),
        ("--round-trips", config.round_trips, 10_000_000),
        ("--threads", threads, 4096),
    ] {
        if count > most {
            return Err(SessionError::setting(
                flag,
                format!("must be at most {most}, not {count}"),
            ));
        }
    }
    let most = pegasus_farm::protocol::MAX_ASSIGNMENTS;
    if let Some(&workers) = config.farm_workers.iter().find(|&&w| w > most) {
        return Err(SessionError::setting(
            "--farm-workers",
            format!("must be at most {most} each, not {workers}"),
        ));
    }
    Ok(())
}

/// Serial first, then `threads` threads, each farm size, and the ranks if asked.
fn contenders(
    config: &BenchConfig,
    threads: usize,
    mpi: Option<&BackendSpec>,
) -> Result<Vec<Contender>, SessionError> {
    let mut specs = vec![
        backend(BackendKind::Inproc, 1, &config.farm),
        backend(BackendKind::Inproc, threads, &config.farm),
    ];
    specs.extend(
        config
            .farm_workers
            .iter()
            .map(|&w| backend(BackendKind::Farm, w, &config.farm)),
    );
    specs.extend(mpi.cloned());
    specs
        .iter()
        .map(|b| {
            Ok(Contender {
                evaluator: build_evaluator(&config.spec, b)?,
                times: Vec::new(),
                overheads: Vec::new(),
                bytes: None,
                messages: None,
            })
        })
        .collect()
}

/// A warm-up batch on each contender, then `repeats` timed rounds, each contender in
/// turn; returns the steps of one batch. Every batch must give serial's bits.
fn time_rounds(
    config: &BenchConfig,
    contenders: &mut [Contender],
    dim: usize,
) -> Result<u64, SessionError> {
    let scenarios = config.spec.scenarios;
    let batches = contenders.len() * (config.repeats + 1);
    let rollouts = (scenarios.count * config.thetas.len() / dim) as u64;
    let mut view = ProgressView::new(config.progress, batches as u64, "batches", rollouts);
    if config.thetas.len() > dim && config.thetas.iter().all(|w| *w == 0.0) {
        view.warn(format_args!(
            "note: a zero policy makes every candidate the same"
        ));
    }
    let mut done = 0;
    let mut tick = |view: &mut ProgressView, evaluator: &dyn Evaluator, seconds: f64| {
        done += 1;
        let info = evaluator.backend();
        let (name, workers) = (info.name, info.workers);
        view.advance(
            done,
            format_args!("batch {done:>4}/{batches}  {name} ×{workers}  {seconds:.4} s"),
            |rate| format!("{name} ×{workers}  {rate} rollouts/s"),
        );
    };
    let warm = contenders[0]
        .evaluator
        .evaluate(&scenarios, &config.thetas)?;
    let reference = warm.values().map_err(SessionError::Undefined)?.to_vec();
    let mut identical = true;
    for (c, contender) in contenders.iter_mut().enumerate() {
        let started = Instant::now();
        if c > 0 {
            let values = contender.evaluator.evaluate(&scenarios, &config.thetas)?;
            identical &= values.values().is_ok_and(|v| same_bits(v, &reference));
        }
        tick(
            &mut view,
            contender.evaluator.as_ref(),
            started.elapsed().as_secs_f64(),
        );
    }
    for _ in 0..config.repeats {
        for contender in contenders.iter_mut() {
            let started = Instant::now();
            let evaluation = contender.evaluator.evaluate(&scenarios, &config.thetas)?;
            let seconds = started.elapsed().as_secs_f64();
            contender.times.push(seconds);
            tick(&mut view, contender.evaluator.as_ref(), seconds);
            identical &= evaluation.values().is_ok_and(|v| same_bits(v, &reference));
            if let Some(timing) = contender.evaluator.last_timing() {
                let overhead = timing.wall.saturating_sub(timing.compute);
                contender.overheads.push(overhead.as_secs_f64());
                contender.bytes = Some(timing.bytes);
                contender.messages = Some(timing.messages);
            }
        }
    }
    drop(view);
    if !identical {
        return Err(SessionError::setting(
            "bench",
            "found a backend that gave other values than the serial one: the invariant is broken",
        ));
    }
    Ok(warm.steps())
}

/// Each contender's medians, and its speed against serial (the first) and threads.
fn figures(contenders: &mut [Contender], steps_per_batch: u64) -> Vec<BackendFigures> {
    let mut rows: Vec<BackendFigures> = contenders
        .iter_mut()
        .map(|c| {
            let info = c.evaluator.backend();
            let seconds = median(&mut c.times);
            BackendFigures {
                backend: info.name,
                workers: info.workers,
                steps_per_second: steps_per_batch as f64 / seconds,
                speedup_over_serial: 0.0,
                ratio_to_threads: 0.0,
                seconds_per_batch: seconds,
                overhead_seconds: (!c.overheads.is_empty()).then(|| median(&mut c.overheads)),
                bytes_per_batch: c.bytes,
                messages_per_batch: c.messages,
                identical_to_serial: true,
            }
        })
        .collect();
    let (serial, threads) = (rows[0].steps_per_second, rows[1].steps_per_second);
    for row in &mut rows {
        row.speedup_over_serial = row.steps_per_second / serial;
        row.ratio_to_threads = row.steps_per_second / threads;
    }
    rows
}

/// The empty batch's round trip: one-step episodes on farms of 1 and 2 workers,
/// spinning and blocking, and on the ranks if asked.
fn round_trips(
    config: &BenchConfig,
    mpi: Option<&BackendSpec>,
) -> Result<Vec<RoundTrip>, SessionError> {
    let one_step = TaskSpec {
        horizon: 1,
        ..config.spec.clone()
    };
    let spin_us = u64::try_from(config.farm.spin.as_micros()).unwrap_or(u64::MAX);
    let mut trips = Vec::new();
    for workers in [1, 2] {
        let farm = |settings: &FarmSettings| BackendSpec {
            noise_memory: 0,
            ..backend(BackendKind::Farm, workers, settings)
        };
        let median_us = round_trip(&one_step, workers, &farm(&config.farm), config.round_trips)?;
        let blocking = FarmSettings {
            spin: Duration::ZERO,
            ..config.farm.clone()
        };
        let no_spin = round_trip(&one_step, workers, &farm(&blocking), config.round_trips)?;
        trips.push(RoundTrip {
            backend: "farm",
            workers,
            spin_us,
            median_us,
            no_spin_median_us: Some(no_spin),
        });
    }
    if let Some(mpi) = mpi {
        let ranks = crate::process::launch::launched_rank().map_or(1, |(_, size)| size);
        let median_us = round_trip(&one_step, ranks, mpi, config.round_trips)?;
        trips.push(RoundTrip {
            backend: "mpi",
            workers: ranks,
            spin_us,
            median_us,
            no_spin_median_us: None,
        });
    }
    Ok(trips)
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{}: {} scenarios × {} candidates, horizon {} ({} M steps per batch), {} timed batches each",
            self.env,
            self.scenarios,
            self.candidates,
            self.horizon,
            crate::process::human::significant(self.steps_per_batch as f64 / 1e6, 3),
            self.repeats
        )?;
        write!(
            f,
            "backend  workers   M steps/s   × serial   × threads   s/batch   overhead/batch   bytes/batch   messages/batch   same bits"
        )?;
        for r in &self.results {
            let overhead = r
                .overhead_seconds
                .map_or("-".to_string(), |o| format!("{:.2} ms", o * 1e3));
            let bytes = r.bytes_per_batch.map_or("-".to_string(), |b| b.to_string());
            let messages = r
                .messages_per_batch
                .map_or("-".to_string(), |m| m.to_string());
            write!(
                f,
                "\n{:<8} {:>7}   {:>9.2}   {:>8.2}   {:>9.2}   {:>7.3}   {:>14}   {:>11}   {:>14}   yes",
                r.backend,
                r.workers,
                r.steps_per_second / 1e6,
                r.speedup_over_serial,
                r.ratio_to_threads,
                r.seconds_per_batch,
                overhead,
                bytes,
                messages,
            )?;
        }
        for t in &self.empty_batch_round_trip {
            write!(
                f,
                "\nempty-batch round trip, {} {}={}: {:.1} µs median",
                t.backend,
                if t.backend == "mpi" { "np" } else { "W" },
                t.workers,
                t.median_us
            )?;
            if let Some(blocking) = t.no_spin_median_us {
                write!(
                    f,
                    " spinning {} µs, {blocking:.1} µs blocking at once",
                    t.spin_us
                )?;
            }
        }
        Ok(())
    }
}

/// Median µs of `n` round trips of a batch that computes nothing worth timing: one
/// candidate, one scenario per worker, one step.
fn round_trip(
    spec: &TaskSpec,
    workers: usize,
    backend: &BackendSpec,
    n: usize,
) -> Result<f64, SessionError> {
    let spec = TaskSpec {
        scenarios: ScenarioSet::training(1, workers),
        ..spec.clone()
    };
    let mut evaluator = build_evaluator(&spec, backend)?;
    let theta = vec![0.0; evaluator.task().dim()];
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let started = Instant::now();
        evaluator.evaluate(&spec.scenarios, &theta)?;
        times.push(started.elapsed().as_secs_f64() * 1e6);
    }
    Ok(median(&mut times))
}
