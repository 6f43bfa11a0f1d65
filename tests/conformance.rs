//! The invariant, written once over every backend: the same task, θ and scenarios
//! give the same f64s, bit for bit, on serial, threads and the farm, whatever the
//! slicing, the noise cache, K, m, or a worker killed mid-batch.

use std::sync::Mutex;
use std::time::Duration;

use pegasus_core::{Evaluator, PolicyKind, PolicySpec, ScenarioSet, TaskSpec};
use pegasus_session::{BackendKind, BackendSpec, FarmSettings, build_evaluator};

/// Every backend under test, in one place; the first is the reference.
fn backends() -> Vec<BackendSpec> {
    let threads = (1..=3).map(|t| backend(BackendKind::Inproc, t));
    let farms = (1..=4).map(|w| backend(BackendKind::Farm, w));
    threads.chain(farms).collect()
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
    format!("{:?} {}", b.kind, b.workers)
}

fn spec(env: &str, m: usize) -> TaskSpec {
    TaskSpec {
        env: env.into(),
        env_config: None,
        policy: PolicySpec {
            kind: PolicyKind::Linear,
            bias: true,
        },
        horizon: if env == "cartpole" { 500 } else { 200 },
        discount: 1.0,
        scenarios: ScenarioSet::training(5, m),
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

#[test]
fn every_backend_gives_the_serial_bits_with_uneven_slices() {
    for env in ["cartpole", "pendulum"] {
        let spec = spec(env, 97);
        let thetas = candidates(env, 3);
        on_every_backend(
            env,
            |e| batch_bits(e, &spec.scenarios, &thetas),
            &spec,
            None,
        );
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
                // Twice: the second batch replays kept noise when it fits.
                let first = batch_bits(e, &spec.scenarios, &thetas);
                assert_eq!(first, batch_bits(e, &spec.scenarios, &thetas));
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
fn one_candidate_and_fewer_scenarios_than_workers() {
    for m in [1, 2] {
        let spec = spec("cartpole", m);
        let theta = candidates("cartpole", 1);
        on_every_backend(
            &format!("K = 1, m = {m}"),
            |e| batch_bits(e, &spec.scenarios, &theta),
            &spec,
            None,
        );
    }
}

#[test]
fn an_empty_batch_has_no_values_and_held_out_sets_work_alike() {
    let spec = spec("pendulum", 9);
    let heldout = ScenarioSet::heldout(5, 13);
    let thetas = candidates("pendulum", 2);
    on_every_backend(
        "empty batch",
        |e| {
            let empty = e.evaluate(&spec.scenarios, &[]).expect("an empty batch");
            assert_eq!(empty.candidates(), 0);
            assert_eq!(empty.values().expect("no faults"), &[] as &[f64]);
            batch_bits(e, &heldout, &thetas)
        },
        &spec,
        None,
    );
}

#[test]
fn observation_statistics_are_the_same_everywhere() {
    let spec = spec("cartpole", 23);
    let theta = candidates("cartpole", 1);
    on_every_backend(
        "observation statistics",
        |e| {
            let s = e
                .observation_statistics(&spec.scenarios, &theta)
                .expect("statistics");
            assert!(s.count > 23.0);
            let mut all = vec![s.count.to_bits()];
            all.extend(bits(&s.sum));
            all.extend(bits(&s.sum_squares));
            all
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
    let spec = spec("cartpole", 8000);
    let thetas: Vec<f64> = (0..4)
        .flat_map(|c| pegasus_envs::BALANCING_POLICY.map(|w| w * (1.0 + 0.01 * c as f64)))
        .collect();
    let mut serial = build_evaluator(&spec, &backend(BackendKind::Inproc, 1)).unwrap();
    let expected = batch_bits(serial.as_mut(), &spec.scenarios, &thetas);
    for b in backends()
        .into_iter()
        .filter(|b| b.kind == BackendKind::Farm)
    {
        let before = worker_children();
        let mut farm = build_evaluator(&spec, &b).unwrap();
        let workers: Vec<u32> = worker_children()
            .into_iter()
            .filter(|p| !before.contains(p))
            .collect();
        assert_eq!(workers.len(), b.workers, "{}", name(&b));
        let victim = workers[0];
        let killer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(150));
            unsafe { libc::kill(victim as i32, libc::SIGKILL) };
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
