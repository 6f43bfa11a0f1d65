//! From flags to built objects: files read, inputs validated, errors naming the input.

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, bail};
use pegasus_core::{
    Environment, Evaluator, Horizon, PolicyClass, PolicyFile, PolicyKind, ScenarioSet, Task,
};
use pegasus_farm::InProcess;

use crate::args::{Backend, EnvArgs, ObjectiveArgs, PolicyKindArg};

/// Reads and parses a JSON file, naming it in every error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read {what} {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{what} {} is malformed", path.display()))
}

/// The environment of `--env` with `--env-config` over its defaults.
pub fn environment(args: &EnvArgs) -> Result<Arc<dyn Environment>> {
    let config: Option<serde_json::Value> = match &args.env_config {
        Some(path) => Some(read_json(path, "environment config")?),
        None => None,
    };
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
    })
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
