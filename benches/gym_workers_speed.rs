//! Python workers: the farm's gym throughput against gymnasium's own ways of using
//! several processes, on the same episodes, in one run.
//!
//! `cargo bench --bench gym_workers_speed` (needs `target/py`, which `scripts/test` makes, or
//! `PEGASUS_PYTHON`) evaluates K = 4 copies of a balancing linear policy (perturbed a
//! little) on m = 64 scenarios of InvertedPendulum-v5, 1000 steps each, on a farm of
//! W = 1 and W = 2 Python workers, then runs the same 256 episodes (the same reset
//! seeds) through a `multiprocessing.Pool` of 2 processes and `AsyncVectorEnv` with 2
//! and 8 sub-environments (`benches/gym_peers.py`; the vector env once, it is slow),
//! and prints steps per second for each.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use pegasus_session::{
    BackendKind, BackendSpec, FarmSettings, ObjectiveChoice, PolicyChoice, build_evaluator,
    build_spec,
};

const ENV: &str = "gym:InvertedPendulum-v5";
const BALANCING: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1,
    "weights": [[-0.0064, 1.6295, 0.4758, 2.5485]], "bias": [0.0029]}"#;
const SCENARIOS: usize = 64;
const CANDIDATES: usize = 4;
const REPEATS: usize = 3;

fn python() -> PathBuf {
    std::env::var_os("PEGASUS_PYTHON").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("target/py/bin/python"),
        PathBuf::from,
    )
}

fn main() {
    let python = python();
    let dir = std::env::temp_dir().join(format!("pegasus-gym-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch directory");
    let policy = dir.join("balancing.json");
    std::fs::write(&policy, BALANCING).expect("write the policy");
    let (spec, theta) = build_spec(&ObjectiveChoice {
        env: ENV,
        env_config: None,
        env_config_source: ENV,
        policy: PolicyChoice::File(&policy),
        horizon: None,
        discount: 1.0,
        seed: 1,
        scenarios: SCENARIOS,
        python: &python,
    })
    .expect("the task (is target/py there? scripts/test makes it)");
    let thetas: Vec<Vec<f64>> = (0..CANDIDATES)
        .map(|c| theta.iter().map(|v| v * (1.0 + 0.01 * c as f64)).collect())
        .collect();
    let flat: Vec<f64> = thetas.concat();

    println!(
        "{ENV}: K = {CANDIDATES} balancing linear policies × m = {SCENARIOS} scenarios × {} steps, best of {REPEATS}",
        spec.horizon
    );
    println!(
        "{:<40} {:>10} {:>12} {:>10}",
        "", "steps", "seconds", "k steps/s"
    );
    let mut farm_rates = Vec::new();
    for workers in [1, 2] {
        let farm = FarmSettings {
            python: python.clone(),
            ..FarmSettings::new(env!("CARGO_BIN_EXE_pegasus").into())
        };
        let backend = BackendSpec::of_flags(BackendKind::Farm, None, workers, 0, farm)
            .expect("a farm backend");
        let mut evaluator = build_evaluator(&spec, &backend).expect("a farm of Python workers");
        evaluator.evaluate(&spec.scenarios, &flat).expect("warm-up");
        let mut best = f64::INFINITY;
        let mut steps = 0;
        for _ in 0..REPEATS {
            let started = Instant::now();
            let evaluation = evaluator.evaluate(&spec.scenarios, &flat).expect("a batch");
            best = best.min(started.elapsed().as_secs_f64());
            steps = evaluation.steps();
        }
        let rate = steps as f64 / best / 1e3;
        farm_rates.push(rate);
        println!(
            "{:<40} {steps:>10} {best:>12.3} {rate:>10.1}",
            format!("pegasus farm, W = {workers} Python workers")
        );
    }

    let seeds: Vec<u64> = (0..SCENARIOS)
        .map(|i| spec.scenarios.reset_seed(i))
        .collect();
    let work = serde_json::json!({
        "env": ENV.trim_start_matches("gym:"), "thetas": thetas, "seeds": seeds,
        "horizon": spec.horizon, "processes": 2, "repeats": REPEATS,
    });
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/gym_peers.py");
    let mut child = Command::new(&python)
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run the peers");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(work.to_string().as_bytes())
        .expect("send the work");
    let output = child.wait_with_output().expect("the peers' figures");
    let peers: serde_json::Value = serde_json::from_slice(&output.stdout).expect("peer JSON");
    let mut fastest_peer: f64 = 0.0;
    for (name, label) in [
        ("async_vector_env", "gymnasium AsyncVectorEnv, 2 processes"),
        (
            "async_vector_env_wide",
            "gymnasium AsyncVectorEnv, 8 processes",
        ),
        ("pool", "multiprocessing.Pool over episodes, 2"),
    ] {
        let runs = peers[name].as_array().expect("runs");
        let (best, steps) = runs
            .iter()
            .map(|r| {
                (
                    r[0].as_f64().unwrap_or(f64::NAN),
                    r[1].as_u64().unwrap_or(0),
                )
            })
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a });
        let rate = steps as f64 / best / 1e3;
        fastest_peer = fastest_peer.max(rate);
        println!("{label:<40} {steps:>10} {best:>12.3} {rate:>10.1}");
    }
    println!(
        "W = 2 / W = 1: {:.2}×; farm W = 2 / the faster peer: {:.2}×",
        farm_rates[1] / farm_rates[0],
        farm_rates[1] / fastest_peer
    );
    let _ = std::fs::remove_dir_all(&dir);
}
