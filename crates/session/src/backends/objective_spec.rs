//! From the choices a user makes (environment, config, policy, horizon, scenarios) to
//! a validated task spec and a starting θ: what the command line and the Python module
//! both build first.

use std::path::Path;
use std::sync::Arc;

use pegasus_core::{Environment, PolicyKind, PolicySpec, ScenarioSet, TaskSpec};

use crate::artifacts::input_files::policy_from_file;
use crate::process::error::SessionError;

/// Where the policy comes from.
#[derive(Clone, Copy, Debug)]
pub enum PolicyChoice<'a> {
    /// A policy file: its class and its θ.
    File(&'a Path),
    /// A class, from θ = 0 (an mlp from seeded hidden weights); `bias: None` takes
    /// the environment's default.
    Class {
        /// The family.
        kind: PolicyKind,
        /// With an offset `b`?
        bias: Option<bool>,
        /// Hidden layer widths (mlp).
        hidden: &'a [usize],
    },
}

/// What a user chooses for an objective.
#[derive(Clone, Debug)]
pub struct ObjectiveChoice<'a> {
    /// The environment id.
    pub env: &'a str,
    /// Its parameters over the defaults (a JSON object).
    pub env_config: Option<serde_json::Value>,
    /// Where the config came from, for messages (`--env-config FILE`).
    pub env_config_source: &'a str,
    /// The policy.
    pub policy: PolicyChoice<'a>,
    /// Steps per episode (the environment's default if `None`).
    pub horizon: Option<usize>,
    /// The discount γ.
    pub discount: f64,
    /// The scenarios' seed.
    pub seed: u64,
    /// How many scenarios.
    pub scenarios: usize,
    /// The interpreter that describes a `gym:` environment.
    pub python: &'a Path,
}

/// The task spec of `choice`, checked by building its task, and the starting θ.
pub fn build_spec(choice: &ObjectiveChoice<'_>) -> Result<(TaskSpec, Vec<f64>), SessionError> {
    check_scenario_count("--scenarios", choice.scenarios)?;
    if !(choice.discount > 0.0 && choice.discount <= 1.0) {
        return Err(SessionError::setting(
            "--discount",
            format!("the discount must lie in (0, 1], not {}", choice.discount),
        ));
    }
    let spaces = if pegasus_core::is_foreign(choice.env) {
        Some(crate::backends::python_workers::describe(
            choice.python,
            choice.env,
            choice.env_config.as_ref(),
        )?)
    } else {
        None
    };
    let env: Arc<dyn Environment> = match &spaces {
        Some(spaces) => Arc::new(pegasus_envs::Gym::new(choice.env, spaces.clone())),
        None => pegasus_envs::build(choice.env, choice.env_config.as_ref()).map_err(|source| {
            SessionError::EnvConfig {
                source_name: choice.env_config_source.to_string(),
                source,
            }
        })?,
    };
    let (policy, theta) = match choice.policy {
        PolicyChoice::File(path) => {
            let (policy, theta) = policy_from_file(path, env.as_ref())?;
            (policy, Some(theta))
        }
        PolicyChoice::Class { kind, bias, hidden } => {
            let bias = match bias {
                Some(bias) => bias,
                None => pegasus_envs::info(choice.env)?.default_bias,
            };
            let hidden = hidden.to_vec();
            (PolicySpec { kind, bias, hidden }, None)
        }
    };
    if spaces.is_some() && !matches!(policy.kind, PolicyKind::Linear | PolicyKind::Mlp) {
        return Err(SessionError::setting(
            "--policy-kind",
            format!(
                "{}: Python workers drive {} with linear and mlp policies only (a stochastic \
                 policy draws from pegasus's policy stream, which they do not have)",
                policy.kind, choice.env
            ),
        ));
    }
    let spec = TaskSpec {
        env: choice.env.to_string(),
        env_config: choice.env_config.clone(),
        policy,
        horizon: choice
            .horizon
            .unwrap_or_else(|| env.simulator().default_horizon()),
        discount: choice.discount,
        scenarios: ScenarioSet::training(choice.seed, choice.scenarios),
        spaces,
    };
    let task = pegasus_envs::build_task(&spec)?;
    let theta = theta.unwrap_or_else(|| {
        let scale = task.simulator().observation_scale();
        task.policy().initial_params(choice.seed, &scale)
    });
    Ok((spec, theta))
}

/// Refuses more scenarios than the reduction can index exactly
/// ([`pegasus_core::MAX_SCENARIOS`]), naming the flag.
pub fn check_scenario_count(flag: &'static str, count: usize) -> Result<(), SessionError> {
    if count > pegasus_core::MAX_SCENARIOS {
        return Err(SessionError::setting(
            flag,
            format!(
                "{count} is more than the {} scenarios (2⁵³) a run can index",
                pegasus_core::MAX_SCENARIOS
            ),
        ));
    }
    Ok(())
}
