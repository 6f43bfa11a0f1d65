//! `pegasus bench`: one workload on every backend, with the farm's overhead and its
//! empty-batch round trip.

use std::time::Instant;

use anyhow::{Result, bail};
use pegasus_core::{Evaluator, Horizon, PolicyClass, PolicyKind, ScenarioSet, Task};
use pegasus_farm::InProcess;
use serde_json::json;

use crate::args::{BenchArgs, FarmArgs};
use crate::setup;

const NOISE_BUDGET: usize = 512 << 20;

/// One backend's figures.
struct Measured {
    backend: &'static str,
    workers: usize,
    seconds_per_batch: f64,
    steps_per_batch: u64,
    overhead: Option<f64>,
    identical: bool,
}

/// A backend under measurement: its batch times and overheads.
struct Contender {
    evaluator: Box<dyn Evaluator>,
    times: Vec<f64>,
    overheads: Vec<f64>,
    steps: u64,
    identical: bool,
}

fn median(values: &mut [f64]) -> f64 {
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

/// Times every contender on the same batch, round by round (so that drift of the
/// machine's speed hits all of them alike), after a warm-up batch each, and checks
/// that every value equals the first contender's bit for bit.
fn measure(
    contenders: &mut [Contender],
    scenarios: &ScenarioSet,
    thetas: &[f64],
    repeats: usize,
) -> Result<Vec<Measured>> {
    let mut reference: Option<Vec<f64>> = None;
    for contender in contenders.iter_mut() {
        let warm = contender.evaluator.evaluate(scenarios, thetas)?;
        let values = warm.values().map_err(|f| anyhow::anyhow!("{f}"))?.to_vec();
        contender.identical = same_bits(reference.get_or_insert_with(|| values.clone()), &values);
        contender.steps = warm.steps();
    }
    let reference = reference.unwrap_or_default();
    for _ in 0..repeats {
        for contender in contenders.iter_mut() {
            let started = Instant::now();
            let evaluation = contender.evaluator.evaluate(scenarios, thetas)?;
            contender.times.push(started.elapsed().as_secs_f64());
            contender.identical &= evaluation.values().is_ok_and(|v| same_bits(v, &reference));
            contender
                .overheads
                .extend(overhead(contender.evaluator.as_ref()));
        }
    }
    Ok(contenders
        .iter_mut()
        .map(|c| {
            let info = c.evaluator.backend();
            Measured {
                backend: info.name,
                workers: info.workers,
                seconds_per_batch: median(&mut c.times),
                steps_per_batch: c.steps,
                overhead: (!c.overheads.is_empty()).then(|| median(&mut c.overheads)),
                identical: c.identical,
            }
        })
        .collect())
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// A backend's overhead in its last batch: wall time minus the longest compute.
fn overhead(evaluator: &dyn Evaluator) -> Option<f64> {
    let timing = evaluator.last_timing()?;
    Some(timing.wall.saturating_sub(timing.compute).as_secs_f64())
}

/// Median microseconds of `n` round trips of a batch that computes nothing worth
/// timing: one candidate, one scenario per worker, one step.
fn round_trip(task: &Task, workers: usize, spin_us: u64, n: usize) -> Result<f64> {
    let settings = FarmArgs {
        stall_timeout: 2.0,
        spin_us,
    };
    let mut farm = setup::farm(task.clone(), None, workers, 0, &settings)?;
    let scenarios = ScenarioSet::training(1, workers);
    let theta = vec![0.0; task.dim()];
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let started = Instant::now();
        farm.evaluate(&scenarios, &theta)?;
        times.push(started.elapsed().as_secs_f64() * 1e6);
    }
    times.sort_by(f64::total_cmp);
    Ok(times[n / 2])
}

pub fn bench(args: &BenchArgs) -> Result<()> {
    let env = pegasus_envs::build(&args.env, None)?;
    let sim = env.simulator();
    let horizon = Horizon {
        steps: args.horizon.unwrap_or_else(|| sim.default_horizon()),
        discount: 1.0,
    };
    let (class, base) = match &args.policy {
        Some(path) => setup::policy_from_file(path, env.as_ref())?,
        None => {
            let bias = pegasus_envs::info(sim.id())?.default_bias;
            let class = PolicyClass::new(
                PolicyKind::Linear,
                sim.observation_dim(),
                sim.action_space(),
                bias,
            )?;
            let base = if sim.id() == "cartpole" {
                pegasus_envs::BALANCING_POLICY.to_vec()
            } else {
                vec![0.0; class.param_count()]
            };
            (class, base)
        }
    };
    if args.candidates > 1 && base.iter().all(|w| *w == 0.0) {
        eprintln!("note: a zero policy makes every candidate the same");
    }
    let task = Task::new(env.clone(), class.clone(), horizon)?;
    let thetas: Vec<f64> = (0..args.candidates)
        .flat_map(|c| base.iter().map(move |w| w * (1.0 + 0.001 * c as f64)))
        .collect();
    let scenarios = ScenarioSet::training(1, args.scenarios);
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));

    let contender = |evaluator: Box<dyn Evaluator>| Contender {
        evaluator,
        times: Vec::new(),
        overheads: Vec::new(),
        steps: 0,
        identical: false,
    };
    let mut contenders = vec![
        contender(Box::new(InProcess::new(task.clone(), 1, NOISE_BUDGET))),
        contender(Box::new(InProcess::new(
            task.clone(),
            threads,
            NOISE_BUDGET,
        ))),
    ];
    let settings = FarmArgs {
        stall_timeout: 2.0,
        spin_us: 50,
    };
    for &workers in &args.farm_workers {
        let farm = setup::farm(task.clone(), None, workers, NOISE_BUDGET, &settings)?;
        contenders.push(contender(Box::new(farm)));
    }
    let rows = measure(&mut contenders, &scenarios, &thetas, args.repeats)?;
    drop(contenders);
    if rows.iter().any(|r| !r.identical) {
        bail!("a backend gave different values than the serial one: the invariant is broken");
    }

    let one_step = Task::new(
        env,
        class,
        Horizon {
            steps: 1,
            discount: 1.0,
        },
    )?;
    let trips: Vec<(usize, f64, f64)> = [1, 2]
        .into_iter()
        .map(|w| {
            Ok((
                w,
                round_trip(&one_step, w, 50, args.round_trips)?,
                round_trip(&one_step, w, 0, args.round_trips)?,
            ))
        })
        .collect::<Result<_>>()?;

    let serial_rate = rows[0].steps_per_batch as f64 / rows[0].seconds_per_batch;
    let threads_rate = rows[1].steps_per_batch as f64 / rows[1].seconds_per_batch;
    let rate = |r: &Measured| r.steps_per_batch as f64 / r.seconds_per_batch;
    if args.json {
        let results: Vec<_> = rows
            .iter()
            .map(|r| {
                json!({
                    "backend": r.backend,
                    "workers": r.workers,
                    "steps_per_second": rate(r),
                    "speedup_over_serial": rate(r) / serial_rate,
                    "ratio_to_threads": rate(r) / threads_rate,
                    "seconds_per_batch": r.seconds_per_batch,
                    "overhead_seconds": r.overhead,
                    "identical_to_serial": r.identical,
                })
            })
            .collect();
        let round_trips: Vec<_> = trips
            .iter()
            .map(|(w, spin, block)| json!({"workers": w, "spin_us": 50, "median_us": spin, "no_spin_median_us": block}))
            .collect();
        let report = json!({
            "env": args.env,
            "scenarios": args.scenarios,
            "candidates": args.candidates,
            "horizon": horizon.steps,
            "steps_per_batch": rows[0].steps_per_batch,
            "results": results,
            "empty_batch_round_trip": round_trips,
        });
        println!("{report}");
        return Ok(());
    }
    println!(
        "{}: {} scenarios × {} candidates, horizon {} ({:.1} M steps per batch), {} timed batches each",
        args.env,
        args.scenarios,
        args.candidates,
        horizon.steps,
        rows[0].steps_per_batch as f64 / 1e6,
        args.repeats
    );
    println!(
        "backend  workers   M steps/s   × serial   × threads   s/batch   overhead/batch   same bits"
    );
    for r in &rows {
        let overhead = r
            .overhead
            .map_or("-".to_string(), |o| format!("{:.2} ms", o * 1e3));
        println!(
            "{:<8} {:>7}   {:>9.2}   {:>8.2}   {:>9.2}   {:>7.3}   {:>14}   {}",
            r.backend,
            r.workers,
            rate(r) / 1e6,
            rate(r) / serial_rate,
            rate(r) / threads_rate,
            r.seconds_per_batch,
            overhead,
            if r.identical { "yes" } else { "NO" }
        );
    }
    for (w, spin, block) in trips {
        println!(
            "empty-batch round trip, farm W={w}: {spin:.1} µs median spinning 50 µs, {block:.1} µs blocking at once"
        );
    }
    Ok(())
}
