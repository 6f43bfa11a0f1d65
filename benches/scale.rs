//! Scale: a batch's coordinator memory and bytes moved do not grow with K × m.
//!
//! `cargo bench --bench scale` evaluates cartpole batches of 10⁶ and 10⁷ scenarios ×
//! 16 candidates and 10⁸ scenarios × 1 candidate, horizon 200, θ = 0 (the pole falls
//! within about ten steps, which keeps 10⁸ scenarios to a minute), on a farm of 2
//! workers, and prints for each: wall time, the coordinator's peak RSS (VmHWM) and
//! the bytes the coordinator sent and received for the batch.

use std::time::Instant;

use pegasus_core::{PolicyKind, PolicySpec, ScenarioSet, TaskSpec};
use pegasus_session::{BackendKind, BackendSpec, FarmSettings, build_evaluator};

fn peak_rss_mib() -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let kib: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN);
    kib / 1024.0
}

fn main() {
    let workers = 2;
    let backend = BackendSpec {
        kind: BackendKind::Farm,
        local: BackendKind::Inproc,
        workers,
        // No noise kept: at 10⁸ scenarios it would be the memory that grows.
        noise_memory: 0,
        farm: FarmSettings::new(env!("CARGO_BIN_EXE_pegasus").into()),
    };
    println!("cartpole, horizon 200, θ = 0, farm W = {workers}");
    println!("scenarios      K   wall s   M steps/s   coordinator peak RSS   bytes/batch");
    for (m, k) in [(1_000_000, 16), (10_000_000, 16), (100_000_000, 1)] {
        let spec = TaskSpec {
            env: "cartpole".into(),
            env_config: None,
            policy: PolicySpec {
                kind: PolicyKind::Linear,
                bias: true,
                hidden: Vec::new(),
            },
            horizon: 200,
            discount: 1.0,
            scenarios: ScenarioSet::training(1, m),
            spaces: None,
        };
        let mut evaluator = build_evaluator(&spec, &backend).expect("a farm");
        let thetas = vec![0.0; k * evaluator.task().dim()];
        let started = Instant::now();
        let evaluation = evaluator
            .evaluate(&spec.scenarios, &thetas)
            .expect("a batch");
        let wall = started.elapsed().as_secs_f64();
        let bytes = evaluator.last_timing().map_or(0, |t| t.bytes);
        println!(
            "{m:>11} {k:>4} {wall:>8.1} {:>11.1} {:>18.1} MiB {bytes:>13}",
            evaluation.steps() as f64 / wall / 1e6,
            peak_rss_mib()
        );
    }
}
