//! From flags to built objects: files read, inputs validated, errors naming the input.

use std::ffi::OsString;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use pegasus_core::{
    Environment, Evaluator, Horizon, PolicyClass, PolicyFile, PolicyKind, ScenarioSet, Task,
};
use pegasus_farm::{Farm, FarmOptions, InProcess};

use crate::args::{Backend, EnvArgs, FarmArgs, ObjectiveArgs, PolicyKindArg};

/// Reads and parses a JSON file, naming it in every error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{what} {} is malformed", path.display()))
}

/// The JSON of `--env-config`, if given.
pub fn env_config(args: &EnvArgs) -> Result<Option<serde_json::Value>> {
    match &args.env_config {
        Some(path) => Ok(Some(read_json(path, "environment config")?)),
        None => Ok(None),
    }
}

/// The environment of `--env` with `--env-config` over its defaults.
pub fn environment(args: &EnvArgs) -> Result<Arc<dyn Environment>> {
    let config = env_config(args)?;
    let env = pegasus_envs::build(&args.env, config.as_ref()).with_context(|| {
        match &args.env_config {
            Some(path) => format!("--env-config {}", path.display()),
            None => format!("--env {}", args.env),
        }
    })?;
    Ok(env)
}

/// The horizon of the flags, or the environment's own.
pub fn horizon(args: &ObjectiveArgs, env: &dyn Environment) -> Horizon {
    Horizon {
        steps: args
            .horizon
            .unwrap_or_else(|| env.simulator().default_horizon()),
        discount: args.discount,
    }
}

/// A policy file and the class and θ it describes for `env`.
pub fn policy_from_file(path: &Path, env: &dyn Environment) -> Result<(PolicyClass, Vec<f64>)> {
    let file: PolicyFile = read_json(path, "policy file")?;
    let sim = env.simulator();
    let context = || format!("policy file {}", path.display());
    if let Some(trained_on) = &file.env
        && trained_on != sim.id()
    {
        bail!(
            "policy file {} was made for env `{trained_on}`, not `{}`",
            path.display(),
            sim.id()
        );
    }
    let class = PolicyClass::new(
        file.kind,
        sim.observation_dim(),
        sim.action_space(),
        file.bias.is_some(),
    )
    .with_context(context)?;
    let theta = class.params_from_file(&file).with_context(context)?;
    Ok((class, theta))
}

/// `--bias` / `--no-bias` as a choice, `None` leaving it to the environment.
pub fn bias_choice(bias: bool, no_bias: bool) -> Option<bool> {
    match (bias, no_bias) {
        (true, _) => Some(true),
        (_, true) => Some(false),
        _ => None,
    }
}

/// The policy class of `--policy-kind` and the bias flags for `env`.
pub fn policy_class(
    env: &dyn Environment,
    kind: PolicyKindArg,
    bias: Option<bool>,
) -> Result<PolicyClass> {
    let sim = env.simulator();
    let kind = match kind {
        PolicyKindArg::Linear => PolicyKind::Linear,
        PolicyKindArg::Logistic => PolicyKind::Logistic,
        PolicyKindArg::Softmax => PolicyKind::Softmax,
        PolicyKindArg::Gaussian => PolicyKind::Gaussian,
    };
    let bias = bias.unwrap_or(pegasus_envs::info(sim.id())?.default_bias);
    PolicyClass::new(kind, sim.observation_dim(), sim.action_space(), bias)
        .with_context(|| format!("--policy-kind {kind} for --env {}", sim.id()))
}

/// The evaluator of `--backend` and `--workers` for `task`.
pub fn evaluator(args: &ObjectiveArgs, task: Task) -> Result<Box<dyn Evaluator>> {
    let budget = args
        .noise_memory
        .checked_mul(1 << 20)
        .context("--noise-memory is too large")?;
    Ok(match args.backend {
        Backend::Inproc => Box::new(InProcess::new(task, args.workers, budget)),
        Backend::Farm => {
            let config = env_config(&args.env)?;
            Box::new(farm(
                task,
                config.as_ref(),
                args.workers,
                budget,
                &args.farm,
            )?)
        }
    })
}

/// A farm of `workers` processes for `task`, each keeping its share of `noise_budget`.
pub fn farm(
    task: Task,
    env_config: Option<&serde_json::Value>,
    workers: usize,
    noise_budget: usize,
    settings: &FarmArgs,
) -> Result<Farm> {
    if !(settings.stall_timeout.is_finite() && settings.stall_timeout > 0.0) {
        bail!(
            "--stall-timeout must be a positive number of seconds, not {}",
            settings.stall_timeout
        );
    }
    let program =
        std::env::current_exe().context("cannot find the pegasus executable for workers")?;
    let policy = task.policy();
    let horizon = task.horizon();
    let mut args: Vec<OsString> = vec![
        "worker".into(),
        "--env".into(),
        task.simulator().id().into(),
    ];
    if let Some(config) = env_config {
        args.extend(["--env-config-json".into(), config.to_string().into()]);
    }
    args.extend(
        [
            "--policy-kind".to_string(),
            policy.kind().name().to_string(),
            "--bias".to_string(),
            policy.has_bias().to_string(),
            "--horizon".to_string(),
            horizon.steps.to_string(),
            "--discount".to_string(),
            horizon.discount.to_string(),
            "--noise-memory-bytes".to_string(),
            (noise_budget / workers.max(1)).to_string(),
        ]
        .map(OsString::from),
    );
    let options = FarmOptions {
        spin: Duration::from_micros(settings.spin_us),
        stall_timeout: Duration::from_secs_f64(settings.stall_timeout),
        ..FarmOptions::new(workers, program, args)
    };
    Farm::start(task, options).context("cannot start the farm")
}

/// The task for a policy class, with the flags' horizon.
pub fn task(args: &ObjectiveArgs, env: Arc<dyn Environment>, class: PolicyClass) -> Result<Task> {
    let horizon = horizon(args, env.as_ref());
    Task::new(env, class, horizon).context("--horizon / --discount")
}

/// The training scenarios of the flags.
pub fn training_scenarios(args: &ObjectiveArgs) -> ScenarioSet {
    ScenarioSet::training(args.seed, args.scenarios)
}
