//! `pegasus bench`: one workload on every backend, with the farm's overhead and its
//! empty-batch round trip.

use anyhow::Result;
use pegasus_core::{PolicySpec, ScenarioSet, TaskSpec};
use pegasus_session::BenchConfig;
use serde_json::json;

use crate::args::{BenchArgs, FarmArgs};
use crate::config;

pub fn bench(args: &BenchArgs) -> Result<()> {
    let env = pegasus_envs::build(&args.env, None)?;
    let sim = env.simulator();
    let default_policy = PolicySpec {
        kind: pegasus_core::PolicyKind::Linear,
        bias: pegasus_envs::info(sim.id())?.default_bias,
    };
    let (policy, base) = match &args.policy {
        Some(path) => pegasus_session::policy_from_file(path, env.as_ref())?,
        None if sim.id() == "cartpole" => (default_policy, pegasus_envs::BALANCING_POLICY.to_vec()),
        None => (default_policy, Vec::new()),
    };
    let spec = TaskSpec {
        env: args.env.clone(),
        env_config: None,
        policy,
        horizon: args.horizon.unwrap_or_else(|| sim.default_horizon()),
        discount: 1.0,
        scenarios: ScenarioSet::training(1, args.scenarios),
    };
    let dim = pegasus_session::build_task(&spec)?.dim();
    let base = if base.is_empty() {
        vec![0.0; dim]
    } else {
        base
    };
    if args.candidates > 1 && base.iter().all(|w| *w == 0.0) {
        eprintln!("note: a zero policy makes every candidate the same");
    }
    let thetas: Vec<f64> = (0..args.candidates)
        .flat_map(|c| base.iter().map(move |w| w * (1.0 + 0.001 * c as f64)))
        .collect();
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
    let farm = config::farm_settings(&FarmArgs {
        stall_timeout: 2.0,
        spin_us: 50,
    })?;
    let report = pegasus_session::bench(&BenchConfig {
        spec: spec.clone(),
        thetas,
        farm_workers: args.farm_workers.clone(),
        threads,
        repeats: args.repeats,
        round_trips: args.round_trips,
        farm,
    })?;
    if args.json {
        let mut out = serde_json::to_value(&report)?;
        out["env"] = json!(args.env);
        out["scenarios"] = json!(args.scenarios);
        out["candidates"] = json!(args.candidates);
        out["horizon"] = json!(spec.horizon);
        println!("{out}");
        return Ok(());
    }
    println!(
        "{}: {} scenarios × {} candidates, horizon {} ({:.1} M steps per batch), {} timed batches each",
        args.env,
        args.scenarios,
        args.candidates,
        spec.horizon,
        report.steps_per_batch as f64 / 1e6,
        args.repeats
    );
    println!(
        "backend  workers   M steps/s   × serial   × threads   s/batch   overhead/batch   same bits"
    );
    for r in &report.results {
        let overhead = r
            .overhead_seconds
            .map_or("-".to_string(), |o| format!("{:.2} ms", o * 1e3));
        println!(
            "{:<8} {:>7}   {:>9.2}   {:>8.2}   {:>9.2}   {:>7.3}   {:>14}   yes",
            r.backend,
            r.workers,
            r.steps_per_second / 1e6,
            r.speedup_over_serial,
            r.ratio_to_threads,
            r.seconds_per_batch,
            overhead,
        );
    }
    for t in &report.empty_batch_round_trip {
        println!(
            "empty-batch round trip, farm W={}: {:.1} µs median spinning {} µs, {:.1} µs blocking at once",
            t.workers, t.median_us, t.spin_us, t.no_spin_median_us
        );
    }
    Ok(())
}
