//! From flags to validated, built objects: files read, inputs checked, every error
//! naming the flag or file. Nothing downstream parses again.

use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use pegasus_core::{Environment, PolicyKind, PolicySpec, ScenarioSet, TaskSpec};
use pegasus_session::{BackendSpec, FarmSettings, Hyperparameters};

use crate::args::{EnvArgs, FarmArgs, ObjectiveArgs, SearchArgs};

/// The longest stall timeout accepted: a day.
const MAX_STALL_SECONDS: f64 = 86_400.0;
/// The longest spin accepted: a second.
const MAX_SPIN_US: u64 = 1_000_000;

/// The JSON of `--env-config`, if given.
pub fn env_config(args: &EnvArgs) -> Result<Option<serde_json::Value>> {
    match &args.env_config {
        Some(path) => Ok(Some(pegasus_session::read_json(
            path,
            "environment config",
        )?)),
        None => Ok(None),
    }
}

/// The environment the flags name, and the config it was built with.
pub struct EnvChoice {
    /// `--env` over `--env-config`.
    pub env: Arc<dyn Environment>,
    /// The JSON of `--env-config`.
    pub config: Option<serde_json::Value>,
}

/// The environment of `--env` with `--env-config` over its defaults.
pub fn environment(args: &EnvArgs) -> Result<EnvChoice> {
    let config = env_config(args)?;
    let env = pegasus_envs::build(&args.env, config.as_ref()).with_context(|| {
        match &args.env_config {
            Some(path) => format!("--env-config {}", path.display()),
            None => format!("--env {}", args.env),
        }
    })?;
    Ok(EnvChoice { env, config })
}

/// The spec of the flags and a policy: `--init`/`--policy`/`--from` FILE (its class
/// and θ), or `kind` with the bias flags from θ = 0.
pub fn objective(
    args: &ObjectiveArgs,
    policy_file: Option<&Path>,
    kind: PolicyKind,
    bias: Option<bool>,
) -> Result<(TaskSpec, Vec<f64>)> {
    let EnvChoice { env, config } = environment(&args.env)?;
    let (policy, theta) = match policy_file {
        Some(path) => {
            let (policy, theta) = pegasus_session::policy_from_file(path, env.as_ref())?;
            (policy, Some(theta))
        }
        None => (policy_spec(env.as_ref(), kind, bias)?, None),
    };
    let spec = task_spec(args, env.as_ref(), config, policy)?;
    let theta = match theta {
        Some(theta) => theta,
        None => vec![0.0; pegasus_session::build_task(&spec)?.dim()],
    };
    Ok((spec, theta))
}

/// The policy class of `--policy-kind` and the bias flags (or the environment's
/// default bias).
pub fn policy_spec(
    env: &dyn Environment,
    kind: PolicyKind,
    bias: Option<bool>,
) -> Result<PolicySpec> {
    let bias = match bias {
        Some(bias) => bias,
        None => pegasus_envs::info(env.simulator().id())?.default_bias,
    };
    Ok(PolicySpec { kind, bias })
}

/// `--bias` / `--no-bias` as a choice, `None` leaving it to the environment.
pub fn bias_choice(bias: bool, no_bias: bool) -> Option<bool> {
    match (bias, no_bias) {
        (true, _) => Some(true),
        (_, true) => Some(false),
        _ => None,
    }
}

/// The task spec of the flags, for `policy` on `env`, checked by building its task
/// (so a policy class that does not fit is named here).
pub fn task_spec(
    args: &ObjectiveArgs,
    env: &dyn Environment,
    env_config: Option<serde_json::Value>,
    policy: PolicySpec,
) -> Result<TaskSpec> {
    if !(args.discount > 0.0 && args.discount <= 1.0) {
        bail!(
            "--discount: the discount must lie in (0, 1], not {}",
            args.discount
        );
    }
    let spec = TaskSpec {
        env: args.env.env.clone(),
        env_config,
        policy,
        horizon: args
            .horizon
            .unwrap_or_else(|| env.simulator().default_horizon()),
        discount: args.discount,
        scenarios: ScenarioSet::training(args.seed, args.scenarios),
    };
    pegasus_envs::build_task(&spec)
        .with_context(|| format!("--policy-kind {} for --env {}", spec.policy.kind, spec.env))?;
    Ok(spec)
}

/// The farm's settings of the flags, for workers of this executable.
pub fn farm_settings(args: &FarmArgs) -> Result<FarmSettings> {
    if !(args.stall_timeout.is_finite()
        && args.stall_timeout > 0.0
        && args.stall_timeout <= MAX_STALL_SECONDS)
    {
        bail!(
            "--stall-timeout must be a positive number of seconds up to {MAX_STALL_SECONDS}, not {}",
            args.stall_timeout
        );
    }
    if args.spin_us > MAX_SPIN_US {
        bail!(
            "--spin-us must be at most {MAX_SPIN_US}, not {}",
            args.spin_us
        );
    }
    let program =
        std::env::current_exe().context("cannot find the pegasus executable for workers")?;
    Ok(FarmSettings {
        program,
        stall_timeout: Duration::from_secs_f64(args.stall_timeout),
        spin: Duration::from_micros(args.spin_us),
    })
}

/// The backend of `--backend`, `--workers` and `--noise-memory`.
pub fn backend(args: &ObjectiveArgs) -> Result<BackendSpec> {
    let noise_memory = args
        .noise_memory
        .checked_mul(1 << 20)
        .context("--noise-memory is too large")?;
    Ok(BackendSpec {
        kind: args.backend,
        workers: args.workers,
        noise_memory,
        farm: farm_settings(&args.farm)?,
    })
}

/// The optimizers' hyperparameters of the flags.
pub fn hyperparameters(search: &SearchArgs) -> Hyperparameters {
    Hyperparameters {
        step: search.step,
        fd_step: search.fd_step,
        fd_forward: search.fd_forward,
        fd_steepest: search.fd_steepest,
        nm_adaptive: search.nm_adaptive,
        nm_restarts: search.nm_restarts,
        cmaes_population: search.cmaes_population,
        ars_step_size: search.ars_step_size,
        ars_directions: search.ars_directions,
        ars_top: search.ars_top,
        ars_v2: search.ars_v2,
        spsa_initial_step: search.spsa_initial_step,
        learning_rate: search.learning_rate,
        reinforce_batch: search.reinforce_batch,
        reinforce_std: search.reinforce_std,
    }
}
