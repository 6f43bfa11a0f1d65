//! The optimizer suite: a table of tasks, every row on the optimizers' defaults.
//!
//! `cargo bench --bench suite` trains each row (LQG from a zero gain on the double
//! integrator and the three unstable systems of `tests/fixtures/lqg`, with fd,
//! nelder-mead and cmaes; the classic-control tasks with fd; pendulum with an mlp and
//! cmaes) on 2 threads, and prints per row: held-out V̂ ± s.e., the evaluations it
//! took to come within 1% of its final best (from `history.jsonl`), the evaluations
//! spent, the wall time, and for LQG the exact cost over J*. The bars the tests assert
//! are in the last column. `--workers W` as the only argument changes the threads.

use std::path::{Path, PathBuf};
use std::time::Instant;

use pegasus_core::PolicyKind;
use pegasus_session::{
    BackendKind, BackendSpec, FarmSettings, Hyperparameters, ObjectiveChoice, OptimizerName,
    PolicyChoice, TrainConfig, build_spec, estimate, lqg_optimum, read_json, train,
};

/// One row: the task, its training flags, and the bar it is held to.
struct Row {
    env: &'static str,
    env_config: Option<&'static str>,
    optimizer: OptimizerName,
    hidden: &'static [usize],
    scenarios: usize,
    seed: u64,
    budget: usize,
    bar: &'static str,
}

fn rows() -> Vec<Row> {
    let lqg = |config, optimizer| Row {
        env: "lqg",
        env_config: config,
        optimizer,
        hidden: &[],
        scenarios: 100,
        seed: 11,
        budget: 4000,
        bar: "cost ≤ 1.01 J*",
    };
    let mut rows = Vec::new();
    for config in [
        None,
        Some("unstable_four_state"),
        Some("random_three_state"),
        Some("random_five_state"),
    ] {
        for optimizer in [
            OptimizerName::Fd,
            OptimizerName::NelderMead,
            OptimizerName::Cmaes,
        ] {
            rows.push(lqg(config, optimizer));
        }
    }
    let classic = |env, scenarios, budget, bar| Row {
        env,
        env_config: None,
        optimizer: OptimizerName::Fd,
        hidden: &[],
        scenarios,
        seed: 1,
        budget,
        bar,
    };
    rows.push(classic("cartpole", 16, 500, "≥ 475"));
    rows.push(classic("acrobot", 32, 1000, "≥ −100"));
    rows.push(classic("mountaincar-continuous", 32, 1000, "≥ 90"));
    rows.push(Row {
        optimizer: OptimizerName::Cmaes,
        hidden: &[16],
        ..classic("pendulum", 32, 3000, "≥ −200")
    });
    rows
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("tests/fixtures/lqg/{name}.json"))
}

/// Evaluations until the run's best came within 1% of its final best.
fn evaluations_to_99_percent(history: &Path) -> usize {
    let text = std::fs::read_to_string(history).expect("the run's history");
    let points: Vec<(usize, f64)> = text
        .lines()
        .filter_map(|line| serde_json::from_str::<serde_json::Value>(line).ok())
        .filter_map(|v| Some((v["evaluations"].as_u64()? as usize, v["best"].as_f64()?)))
        .collect();
    let last = points.last().map_or(f64::NAN, |p| p.1);
    let within = last - 0.01 * last.abs();
    points
        .iter()
        .find(|(_, best)| *best >= within)
        .map_or(0, |p| p.0)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let workers = match args.iter().position(|a| a == "--workers") {
        Some(i) => args[i + 1].parse().expect("--workers W"),
        None => 2,
    };
    let scratch = std::env::temp_dir().join(format!("pegasus-suite-{}", std::process::id()));
    println!(
        "{:<34} {:<12} {:>22} {:>8} {:>7} {:>8} {:>10}  bar",
        "task", "optimizer", "held-out V̂ ± s.e.", "to 99%", "evals", "seconds", "J / J*"
    );
    for (i, row) in rows().into_iter().enumerate() {
        let config_path = row.env_config.map(fixture);
        let env_config = config_path
            .as_ref()
            .map(|p| read_json(p, "environment config").expect("a fixture"));
        let (spec, start) = build_spec(&ObjectiveChoice {
            env: row.env,
            env_config,
            env_config_source: row.env,
            policy: PolicyChoice::Class {
                kind: match row.hidden {
                    [] => PolicyKind::Linear,
                    _ => PolicyKind::Mlp,
                },
                bias: None,
                hidden: row.hidden,
            },
            horizon: None,
            discount: 1.0,
            seed: row.seed,
            scenarios: row.scenarios,
            python: std::path::Path::new(pegasus_session::DEFAULT_PYTHON),
        })
        .expect("the row's task");
        let out = scratch.join(i.to_string());
        let started = Instant::now();
        let summary = train(&TrainConfig {
            spec,
            backend: BackendSpec {
                kind: BackendKind::Inproc,
                local: BackendKind::Inproc,
                workers,
                noise_memory: 512 << 20,
                farm: FarmSettings::new(env!("CARGO_BIN_EXE_pegasus").into()),
            },
            optimizer: row.optimizer,
            settings: Hyperparameters::default(),
            start,
            budget: row.budget,
            heldout: 200,
            heldout_every: 0,
            out: out.clone(),
            resume: false,
            overwrite: true,
            progress: pegasus_session::ProgressMode::Quiet,
            flags: Vec::new(),
        })
        .expect("a run");
        let seconds = started.elapsed().as_secs_f64();
        let ratio = match row.env {
            "lqg" => {
                let policy = out.join("policy.json");
                let report = lqg_optimum(config_path.as_deref(), Some(&policy)).expect("J");
                let cost = report
                    .policy_average_cost
                    .flatten()
                    .unwrap_or(f64::INFINITY);
                format!("{:.5}", cost / report.optimal_average_cost)
            }
            _ => "-".into(),
        };
        let task = format!("{} {}", row.env, row.env_config.unwrap_or(""));
        println!(
            "{:<34} {:<12} {:>22} {:>8} {:>7} {:>8.1} {:>10}  {}",
            task.trim_end(),
            row.optimizer.name(),
            estimate(summary.heldout_objective, summary.heldout_standard_error),
            evaluations_to_99_percent(&out.join("history.jsonl")),
            summary.evaluations,
            seconds,
            ratio,
            row.bar
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
