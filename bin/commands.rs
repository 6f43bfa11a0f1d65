//! One function per command: the built config in, a library call, its report out
//! (`Display` for people, JSON with `--json`).

use anyhow::{Context, Result};
use pegasus_core::{PolicyKind, ScenarioSet, Split};
use pegasus_farm::WorkerOptions;
use pegasus_session::{BackendKind, BenchConfig, FlagValue, PolicyChoice, TrainConfig};

use crate::args::{
    BenchArgs, CompareArgs, EnvArgs, EvalArgs, LandscapeArgs, LqgOptimumArgs, PlotArgs, TrainArgs,
    WorkerArgs,
};
use crate::config;

/// A linear policy with the environment's offset: where a policy file is optional.
const LINEAR: PolicyChoice<'static> = PolicyChoice::Class {
    kind: PolicyKind::Linear,
    bias: None,
    hidden: &[],
};

/// Prints `report` as JSON or for people.
fn show<T: serde::Serialize + std::fmt::Display>(report: &T, as_json: bool) -> Result<()> {
    Ok(pegasus_session::show(report, as_json)?)
}

pub fn envs(as_json: bool) -> Result<()> {
    for row in pegasus_session::environments()? {
        show(&row, as_json)?;
    }
    Ok(())
}

pub fn sim_step(args: &EnvArgs) -> Result<()> {
    let env = config::environment(args)?;
    let stdout = std::io::BufWriter::new(std::io::stdout().lock());
    Ok(pegasus_session::step_lines(
        env.as_ref(),
        std::io::stdin().lock(),
        stdout,
    )?)
}

pub fn eval(args: &EvalArgs) -> Result<()> {
    let (spec, theta) = config::objective(&args.objective, Some(&args.policy), LINEAR)?;
    let split = Split::heldout_if(args.heldout);
    let scenarios = ScenarioSet {
        split,
        ..spec.scenarios
    };
    let backend = config::backend(&args.objective)?;
    let (payoffs, episodes) = (args.payoffs, args.episodes);
    let progress = args.show.mode();
    let report = pegasus_session::evaluate_policy(
        &spec, &backend, &theta, &scenarios, payoffs, episodes, progress,
    )?;
    Ok(args.show.print(&report)?)
}

/// `flags`: what `train` was given, for the run's `config.toml`.
pub fn train(args: &TrainArgs, flags: Vec<(String, FlagValue)>) -> Result<()> {
    let class = args.policy.choice();
    let (spec, start) = config::objective(&args.objective, args.init.as_deref(), class)?;
    let summary = pegasus_session::train(&TrainConfig {
        spec,
        backend: config::backend(&args.objective)?,
        optimizer: args.optimizer,
        settings: config::hyperparameters(&args.search),
        start,
        budget: args.budget,
        heldout: args.heldout_scenarios,
        heldout_every: args.heldout_every,
        out: args.out.clone(),
        resume: args.resume,
        overwrite: args.overwrite,
        progress: args.show.mode(),
        flags,
    })?;
    Ok(args.show.print(&summary)?)
}

pub fn compare(args: &CompareArgs) -> Result<()> {
    let (spec, start) = config::objective(&args.objective, None, args.policy.choice())?;
    let comparison = pegasus_session::compare(&pegasus_session::CompareConfig {
        spec: &spec,
        start: &start,
        backend: &config::backend(&args.objective)?,
        optimizers: &args.optimizers,
        settings: &config::hyperparameters(&args.search),
        rollouts: args.rollouts,
        heldout_scenarios: args.heldout_scenarios,
        progress: args.show.mode(),
        svg: args.svg.as_deref(),
    })?;
    Ok(args.show.print(&comparison)?)
}

pub fn plot(args: &PlotArgs) -> Result<()> {
    show(&pegasus_session::plot_run(&args.dir)?, args.json)
}

pub fn landscape(args: &LandscapeArgs) -> Result<()> {
    let objective = &args.objective;
    let (spec, center) = config::objective(objective, args.from.as_deref(), LINEAR)?;
    let backend = config::backend(objective)?;
    let direction = args.direction.as_deref();
    let (points, span) = (args.points, args.span);
    let line =
        pegasus_session::landscape(&spec, &backend, &center, direction, points, span, &args.svg)?;
    show(&line, args.json)
}

pub fn bench(args: &BenchArgs) -> Result<()> {
    if args.kernels {
        let report = pegasus_session::bench_kernels(&pegasus_session::KernelBenchConfig {
            envs: args.env.iter().cloned().collect(),
            scenarios: args.scenarios.unwrap_or(256),
            candidates: args.candidates,
            repeats: args.repeats,
        })?;
        return Ok(args.show.print(&report)?);
    }
    let (spec, thetas) = BenchConfig::workload(
        args.env.as_deref().unwrap_or("cartpole"),
        args.policy.as_deref(),
        args.horizon,
        args.scenarios.unwrap_or(4096),
        args.candidates,
    )?;
    let report = pegasus_session::bench(&BenchConfig {
        spec,
        thetas,
        farm_workers: args.farm_workers.clone(),
        threads: args.threads,
        repeats: args.repeats,
        round_trips: args.round_trips,
        farm: pegasus_session::FarmSettings::new(std::env::current_exe()?),
        mpi: (args.backend == BackendKind::Mpi).then_some((args.local, args.workers)),
        progress: args.show.mode(),
    })?;
    Ok(args.show.print(&report)?)
}

pub fn lqg_optimum(args: &LqgOptimumArgs) -> Result<()> {
    let (config, policy) = (args.env_config.as_deref(), args.policy.as_deref());
    show(&pegasus_session::lqg_optimum(config, policy)?, args.json)
}

pub fn worker(args: &WorkerArgs) -> Result<()> {
    let options = WorkerOptions::new(
        args.prefix.clone(),
        args.root.clone(),
        args.run_id,
        args.slot,
        args.parent_pid,
    );
    pegasus_farm::serve(&options).with_context(|| format!("worker {}", args.slot))
}
