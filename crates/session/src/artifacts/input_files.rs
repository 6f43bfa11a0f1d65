//! The files a user hands a command: JSON environment configs and policy files, read
//! with the file named in every error.

use std::path::Path;

use pegasus_core::{Environment, PolicyFile, PolicySpec};

use crate::process::error::SessionError;

/// The environment config of `--env-config FILE` (if given) and how messages name
/// it: the file, or `otherwise` (`--env cartpole`, `the default system`).
pub fn read_env_config(
    path: Option<&Path>,
    otherwise: String,
) -> Result<(Option<serde_json::Value>, String), SessionError> {
    Ok(match path {
        Some(path) => (
            Some(read_json(path, "environment config")?),
            format!("--env-config {}", path.display()),
        ),
        None => (None, otherwise),
    })
}

/// Reads and parses a JSON file, naming it in every error.
pub fn read_json<T: serde::de::DeserializeOwned>(
    path: &Path,
    what: &'static str,
) -> Result<T, SessionError> {
    let text = std::fs::read_to_string(path).map_err(|source| SessionError::Read {
        what,
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| SessionError::Malformed {
        what,
        path: path.to_path_buf(),
        source,
    })
}

/// The policy class and θ a policy file describes for `env`, checked against it.
pub fn policy_from_file(
    path: &Path,
    env: &dyn Environment,
) -> Result<(PolicySpec, Vec<f64>), SessionError> {
    policy_for_env(read_policy_file(path)?, path, env)
}

/// Reads a policy file: a JSON object of the file format's fields (an array would be
/// read as the fields in order, silently; unknown fields are refused).
pub fn read_policy_file(path: &Path) -> Result<PolicyFile, SessionError> {
    let value: serde_json::Value = read_json(path, "policy file")?;
    if !value.is_object() {
        return Err(SessionError::Policy {
            path: path.to_path_buf(),
            problem: "must be a JSON object of the policy's fields".into(),
        });
    }
    serde_json::from_value(value).map_err(|source| SessionError::Malformed {
        what: "policy file",
        path: path.to_path_buf(),
        source,
    })
}

/// The policy class and θ of `file` (read from `path`, named in errors) for `env`.
pub fn policy_for_env(
    file: PolicyFile,
    path: &Path,
    env: &dyn Environment,
) -> Result<(PolicySpec, Vec<f64>), SessionError> {
    let sim = env.simulator();
    let refuse = |problem: String| SessionError::Policy {
        path: path.to_path_buf(),
        problem,
    };
    if let Some(trained_on) = &file.env
        && trained_on != sim.id()
    {
        return Err(refuse(format!(
            "was made for env `{trained_on}`, not `{}`",
            sim.id()
        )));
    }
    let class = pegasus_core::PolicyClass::new(
        file.kind,
        sim.observation_dim(),
        sim.action_space(),
        file.bias.is_some(),
    )
    .and_then(|class| class.with_hidden(file.hidden.as_deref().unwrap_or_default()))
    .map_err(|e| refuse(e.to_string()))?;
    let theta = class
        .params_from_file(&file)
        .map_err(|e| refuse(e.to_string()))?;
    let spec = PolicySpec {
        kind: class.kind(),
        bias: class.has_bias(),
        hidden: class.hidden().to_vec(),
    };
    Ok((spec, theta))
}
