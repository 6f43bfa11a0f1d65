//! The invariant, written once over every backend: the same task, θ and scenarios
//! give the same f64s, bit for bit, on serial, threads, the farm and MPI ranks,
//! whatever the scheduling, the noise cache, K, m, or a worker killed mid-batch, and
//! whatever lanes compute them: the reference is also computed by the scalar kernel,
//! and farm workers and MPI ranks run on other instruction sets (`PEGASUS_ISA`) than
//! the coordinator.

use std::sync::Mutex;
use std::time::{Duration, Instant};

use pegasus_core::{
    Evaluation, Evaluator, Isa, NoiseCache, PolicyKind, PolicySpec, ScenarioSet, TaskSpec,
};
use pegasus_session::{BackendKind, BackendSpec, FarmSettings, build_evaluator};

/// Every backend under test, in one place; the first is the reference. Farm `W`'s
/// workers step lanes of [`isa_for`]`(W)`.
fn backends() -> Vec<BackendSpec> {
    let threads = (1..=3).map(|t| backend(BackendKind::Inproc, t));
    let farms = (1..=4).map(|w| {
        let mut farm = backend(BackendKind::Farm, w);
        farm.farm.worker_env = vec![("PEGASUS_ISA".into(), isa_for(w).name().into())];
        farm
    });
    threads.chain(farms).collect()
}

/// The instruction set the processes of a layout of `n` workers or ranks run: each
/// this CPU has, in turn, scalar first.
fn isa_for(n: usize) -> Isa {
    let available = Isa::available();
    available[(n - 1) % available.len()]
}

fn backend(kind: BackendKind, workers: usize) -> BackendSpec {
    BackendSpec {
        kind,
        local: BackendKind::Inproc,
        workers,
        noise_memory: 64 << 20,
        farm: FarmSettings::new(env!("CARGO_BIN_EXE_pegasus").into()),
    }
}

fn name(b: &BackendSpec) -> String {
    let isa = b.farm.worker_env.iter().map(|(_, v)| v.to_string_lossy());
    let isa: String = isa.map(|v| format!(" on {v}")).collect();
    format!("{:?} {}{isa}", b.kind, b.workers)
}

fn spec(env: &str, m: usize) -> TaskSpec {
    TaskSpec {
        env: env.into(),
        env_config: None,
        policy: PolicySpec {
            kind: PolicyKind::Linear,
            bias: true,
            hidden: Vec::new(),
        },
        horizon: if env == "cartpole" { 500 } else { 200 },
        discount: 1.0,
        scenarios: ScenarioSet::training(5, m),
        spaces: None,
    }
}

/// K candidates whose scenarios pay differently: a wobbly cartpole balancer, a
/// pendulum policy that swings.
fn candidates(env: &str, k: usize) -> Vec<f64> {
    let base: &[f64] = match env {
        "cartpole" => &[0.0, 0.0, 1.0, 0.1, 0.01],
        _ => &[-1.3, 0.4, -0.7, 0.05],
    };
    (0..k)
        .flat_map(|c| base.iter().map(move |w| w * (1.0 + 0.05 * c as f64)))
        .collect()
}

fn bits(values: &[f64]) -> Vec<u64> {
    values.iter().map(|v| v.to_bits()).collect()
}

/// Values and standard errors of a batch, as bits.
fn batch_bits(evaluator: &mut dyn Evaluator, scenarios: &ScenarioSet, thetas: &[f64]) -> Vec<u64> {
    let evaluation = evaluator.evaluate(scenarios, thetas).expect("evaluate");
    let mut all = bits(evaluation.values().expect("finite"));
    for c in 0..evaluation.candidates() {
        all.push(evaluation.standard_error(c).map_or(0, f64::to_bits));
    }
    all
}

/// Runs `case` on every backend and asserts each result equals the reference's.
fn on_every_backend(
    what: &str,
    mut case: impl FnMut(&mut dyn Evaluator) -> Vec<u64>,
    spec: &TaskSpec,
    noise_memory: Option<usize>,
) {
    let _one_farm_at_a_time = FARMS.lock().unwrap_or_else(|e| e.into_inner());
    let mut reference: Option<Vec<u64>> = None;
    for mut b in backends() {
        if let Some(bytes) = noise_memory {
            b.noise_memory = bytes;
        }
        let mut evaluator = build_evaluator(spec, &b).expect("build the backend");
        let got = case(evaluator.as_mut());
        match &reference {
            None => reference = Some(got),
            Some(expected) => assert_eq!(&got, expected, "{what}: {}", name(&b)),
        }
    }
}

/// One batch every backend must agree on, bit for bit.
struct Case {
    name: &'static str,
    env: &'static str,
    scenarios: ScenarioSet,
    thetas: Vec<f64>,
    /// Observation statistics of the one candidate, rather than payoffs.
    statistics: bool,
}

/// The batches of the conformance test: m not a multiple of any piece size, m
/// smaller than the worker count, K = 1, a held-out set, many pieces, statistics.
fn cases() -> Vec<Case> {
    let case = |name, env, scenarios, k, statistics| Case {
        name,
        env,
        scenarios,
        thetas: candidates(env, k),
        statistics,
    };
    vec![
        case(
            "cartpole, m = 97, K = 3",
            "cartpole",
            ScenarioSet::training(5, 97),
            3,
            false,
        ),
        case(
            "pendulum, m = 97, K = 3",
            "pendulum",
            ScenarioSet::training(5, 97),
            3,
            false,
        ),
        case(
            "pendulum, m = 1000, K = 2",
            "pendulum",
            ScenarioSet::training(5, 1000),
            2,
            false,
        ),
        case(
            "cartpole, m = 1, K = 1",
            "cartpole",
            ScenarioSet::training(5, 1),
            1,
            false,
        ),
        case(
            "cartpole, m = 3, K = 1",
            "cartpole",
            ScenarioSet::training(5, 3),
            1,
            false,
        ),
        case(
            "pendulum held out, m = 13, K = 2",
            "pendulum",
            ScenarioSet::heldout(5, 13),
            2,
            false,
        ),
        case(
            "cartpole statistics, m = 23",
            "cartpole",
            ScenarioSet::training(5, 23),
            1,
            true,
        ),
    ]
}

/// Every case's bits on evaluators from `build`, one environment at a time.
fn all_case_bits(build: &mut dyn FnMut(&TaskSpec) -> Box<dyn Evaluator>) -> Vec<Vec<u64>> {
    let cases = cases();
    let mut bits = vec![Vec::new(); cases.len()];
    for env in ["cartpole", "pendulum"] {
        let mut evaluator = build(&spec(env, 64));
        for (case, out) in cases.iter().zip(&mut bits).filter(|(c, _)| c.env == env) {
            *out = case_bits(evaluator.as_mut(), case);
        }
    }
    bits
}

/// A payoff case's values and standard errors from the scalar kernel (one scenario
/// at a time, no lanes), reduced by [`Evaluation::from_payoffs`]; `None` for a
/// statistics case.
fn scalar_kernel_bits(case: &Case) -> Option<Vec<u64>> {
    if case.statistics {
        return None;
    }
    let task = pegasus_envs::build_task(&spec(case.env, 64))
        .expect("task")
        .with_isa(Isa::Scalar);
    let m = case.scenarios.count;
    let mut payoffs = vec![0.0; case.thetas.len() / task.dim() * m];
    let steps = task.payoffs(
        &case.scenarios,
        &case.thetas,
        0..m,
        &mut NoiseCache::new(0),
        &mut payoffs,
    );
    let evaluation = Evaluation::from_payoffs(m, payoffs, steps);
    let mut all = bits(evaluation.values().expect("finite"));
    for c in 0..evaluation.candidates() {
        all.push(evaluation.standard_error(c).map_or(0, f64::to_bits));
    }
    Some(all)
}

fn case_bits(evaluator: &mut dyn Evaluator, case: &Case) -> Vec<u64> {
    if !case.statistics {
        return batch_bits(evaluator, &case.scenarios, &case.thetas);
    }
    let s = evaluator
        .observation_statistics(&case.scenarios, &case.thetas)
        .expect("statistics");
    assert!(s.count > case.scenarios.count as f64);
    let mut all = vec![s.count.to_bits()];
    all.extend(bits(&s.sum));
    all.extend(bits(&s.sum_squares));
    all
}

/// The invariant, over every backend: serial, threads 1–3, farm W = 1–4 and (with
/// the `mpi` feature) mpi np = 1–4 over local threads and local farms, through
/// shared memory and TCP, give the serial bits on every case.
#[test]
fn every_backend_gives_the_same_bits_on_every_case() {
    let _one_farm_at_a_time = FARMS.lock().unwrap_or_else(|e| e.into_inner());
    let mut layouts = backends().into_iter();
    let reference_spec = layouts.next().expect("a reference backend");
    let reference =
        all_case_bits(&mut |spec| build_evaluator(spec, &reference_spec).expect("build"));
    for (case, expected) in cases().iter().zip(&reference) {
        if let Some(scalar) = scalar_kernel_bits(case) {
            assert_eq!(&scalar, expected, "the scalar kernel: {}", case.name);
        }
    }
    let compare = |what: &str, got: Vec<Vec<u64>>| {
        for (case, (got, expected)) in cases().iter().zip(got.iter().zip(&reference)) {
            assert_eq!(got, expected, "{what}: {}", case.name);
        }
    };
    for b in layouts {
        compare(
            &name(&b),
            all_case_bits(&mut |spec| build_evaluator(spec, &b).expect("build")),
        );
    }
    #[cfg(feature = "mpi")]
    for layout in mpi::layouts() {
        compare(&layout.to_string(), mpi::case_bits_under_mpirun(&layout));
    }
}

#[test]
fn the_noise_cache_changes_no_bits() {
    let spec = spec("pendulum", 41);
    let thetas = candidates("pendulum", 4);
    let mut per_budget = Vec::new();
    for budget in [0, 64 << 20] {
        let mut results = Vec::new();
        on_every_backend(
            "noise cache",
            |e| {
                // Three times: the second batch keeps noise where it fits, the
                // third replays it.
                let first = batch_bits(e, &spec.scenarios, &thetas);
                for _ in 0..2 {
                    assert_eq!(first, batch_bits(e, &spec.scenarios, &thetas));
                }
                results.push(first.clone());
                first
            },
            &spec,
            Some(budget),
        );
        per_budget.push(results[0].clone());
    }
    assert_eq!(
        per_budget[0], per_budget[1],
        "--noise-memory 0 against 64 MiB"
    );
}

#[test]
fn an_empty_batch_has_no_values() {
    let spec = spec("pendulum", 9);
    on_every_backend(
        "empty batch",
        |e| {
            let empty = e.evaluate(&spec.scenarios, &[]).expect("an empty batch");
            assert_eq!(empty.candidates(), 0);
            assert_eq!(empty.values().expect("no faults"), &[] as &[f64]);
            vec![]
        },
        &spec,
        None,
    );
}

/// Held while a test of this module runs farms, whose workers are this process's
/// children, so that the kill test can tell its own workers.
static FARMS: Mutex<()> = Mutex::new(());

/// Pids of this process's `pegasus worker` children.
fn worker_children() -> Vec<u32> {
    crate::common::children_of(std::process::id())
        .into_iter()
        .filter(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| c.split(|b| *b == 0).any(|arg| arg == b"worker"))
        })
        .collect()
}

#[test]
fn a_worker_killed_mid_batch_changes_no_bits() {
    let _one_farm_at_a_time = FARMS.lock().unwrap_or_else(|e| e.into_inner());
    let spec = spec("cartpole", 24_000);
    let thetas: Vec<f64> = (0..4)
        .flat_map(|c| pegasus_envs::BALANCING_POLICY.map(|w| w * (1.0 + 0.01 * c as f64)))
        .collect();
    let mut serial = build_evaluator(&spec, &backend(BackendKind::Inproc, 1)).unwrap();
    let expected = batch_bits(serial.as_mut(), &spec.scenarios, &thetas);
    for mut b in backends()
        .into_iter()
        .filter(|b| b.kind == BackendKind::Farm)
    {
        // The worker of slot 0 stops itself as it takes its first piece: the kill
        // lands mid-batch by construction, whatever the machine's speed.
        b.farm
            .worker_env
            .push(("PEGASUS_FARM_STOP_SLOT".into(), "0".into()));
        let before = worker_children();
        let mut farm = build_evaluator(&spec, &b).unwrap();
        let workers: Vec<u32> = worker_children()
            .into_iter()
            .filter(|p| !before.contains(p))
            .collect();
        assert_eq!(workers.len(), b.workers, "{}", name(&b));
        let killer = std::thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(60);
            while Instant::now() < deadline {
                if let Some(victim) = workers.iter().find(|&&p| crate::common::is_stopped(p)) {
                    unsafe { libc::kill(*victim as i32, libc::SIGKILL) };
                    return;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            panic!("no worker stopped at its first piece");
        });
        let got = batch_bits(farm.as_mut(), &spec.scenarios, &thetas);
        killer.join().unwrap();
        assert_eq!(
            farm.failures(),
            1,
            "{}: the kill landed mid-batch",
            name(&b)
        );
        assert_eq!(got, expected, "{}", name(&b));
    }
}

/// MPI layouts, each run by starting this test binary under `mpirun` with
/// [`mpi::rank_of_a_conformance_job`] as the entry point of every rank.
#[cfg(feature = "mpi")]
pub mod mpi {
    use super::*;

    /// One MPI job's shape.
    pub struct Layout {
        pub ranks: usize,
        pub local: BackendKind,
        pub workers: usize,
        pub tcp: bool,
    }

    impl std::fmt::Display for Layout {
        fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
            write!(
                f,
                "mpi np {} over local {:?} {} ({})",
                self.ranks,
                self.local,
                self.workers,
                if self.tcp { "tcp" } else { "shared memory" }
            )
        }
    }

    /// np 1–4 over local threads and local farms, through shared memory and TCP.
    pub fn layouts() -> Vec<Layout> {
        let mut all = Vec::new();
        for tcp in [false, true] {
            for ranks in 1..=4 {
                all.push(Layout {
                    ranks,
                    local: BackendKind::Inproc,
                    workers: 1 + ranks % 2,
                    tcp,
                });
                all.push(Layout {
                    ranks,
                    local: BackendKind::Farm,
                    workers: 2,
                    tcp,
                });
            }
        }
        all
    }

    const LAYOUT_VAR: &str = "PEGASUS_CONFORMANCE_LAYOUT";
    const OUT_VAR: &str = "PEGASUS_CONFORMANCE_OUT";

    /// Runs every case under `mpirun` in `layout` and returns rank 0's bits.
    pub fn case_bits_under_mpirun(layout: &Layout) -> Vec<Vec<u64>> {
        let dir = crate::common::Scratch::new("mpi-conformance");
        let out = dir.join("bits.json");
        let mut command = crate::common::mpirun(layout.ranks, layout.tcp);
        command
            .arg(std::env::current_exe().expect("this test binary"))
            .args([
                "conformance::mpi::rank_of_a_conformance_job",
                "--exact",
                "--include-ignored",
            ])
            .args(["--test-threads", "1", "--quiet", "--nocapture"])
            .env(LAYOUT_VAR, format!("{:?},{}", layout.local, layout.workers))
            .env("PEGASUS_ISA", super::isa_for(layout.ranks).name())
            .env(OUT_VAR, &out);
        let output = crate::common::finish(command.spawn().expect("mpirun"), 120);
        assert!(
            output.status.success(),
            "{layout}: {}{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        );
        let text = std::fs::read_to_string(&out).expect("rank 0 wrote its bits");
        serde_json::from_str(&text).expect("bits")
    }

    /// Every rank of a job that [`case_bits_under_mpirun`] starts: rank 0 evaluates
    /// every case on the mpi backend and writes the bits; the others serve it.
    #[test]
    #[ignore = "the entry point of the ranks of the MPI conformance jobs, run under mpirun"]
    fn rank_of_a_conformance_job() {
        let (Ok(layout), Ok(out)) = (std::env::var(LAYOUT_VAR), std::env::var(OUT_VAR)) else {
            panic!("run by every_backend_gives_the_same_bits_on_every_case under mpirun");
        };
        let (local, workers) = layout.split_once(',').expect("local,workers");
        let local = if local == "Farm" {
            BackendKind::Farm
        } else {
            BackendKind::Inproc
        };
        let mpi = BackendSpec {
            kind: BackendKind::Mpi,
            local,
            ..backend(BackendKind::Mpi, workers.parse().expect("workers"))
        };
        let code = pegasus_session::run_as_rank(&mpi, || {
            // A failure must still end the job, not leave the other ranks waiting.
            let run = std::panic::catch_unwind(|| {
                let bits = all_case_bits(&mut |spec| build_evaluator(spec, &mpi).expect("build"));
                std::fs::write(&out, serde_json::to_string(&bits).expect("json"))
                    .expect("write bits");
            });
            u8::from(run.is_err())
        });
        assert_eq!(code, 0);
    }
}
