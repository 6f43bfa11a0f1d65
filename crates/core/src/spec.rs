//! The task spec: everything that defines the objective, as one serde value.
//!
//! It is built once (from flags or a config file), kept in a run directory as
//! `task.json`, and sent to every farm worker and MPI rank as the same JSON bytes, so
//! that a worker in another language can read it too. A spec is validated when it is
//! made or read; building the [`Task`](crate::Task) it describes is the environment
//! registry's job (`pegasus_envs::build_task`).

use serde::{Deserialize, Serialize};

use crate::foreign::{ForeignSpaces, is_foreign};
use crate::policy::PolicyKind;
use crate::scenario::ScenarioSet;

/// The objective `V̂(θ)` as data: environment and its config, policy class, horizon
/// and discount, and the training scenario set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Environment id (`cartpole`, `lqg`, ...).
    pub env: String,
    /// The environment's parameters over its defaults: a JSON object, or absent.
    #[serde(default)]
    pub env_config: Option<serde_json::Value>,
    /// The policy class.
    pub policy: PolicySpec,
    /// Steps per episode, at least 1.
    pub horizon: usize,
    /// The discount γ in (0, 1].
    pub discount: f64,
    /// The scenarios the objective averages over.
    pub scenarios: ScenarioSet,
    /// A foreign (`gym:`) environment's interface, as its Python side described it;
    /// absent for the environments written in Rust.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spaces: Option<ForeignSpaces>,
}

/// A policy class as data; its dimensions come from the environment.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PolicySpec {
    /// The family.
    pub kind: PolicyKind,
    /// Whether the affine map has an offset `b`.
    pub bias: bool,
    /// Hidden layer widths (mlp only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub hidden: Vec<usize>,
}

/// Why bytes or values are not a valid task spec.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SpecError {
    /// Not JSON, or JSON of another shape (serde names the field and position).
    #[error("the task spec is malformed: {0}")]
    Malformed(#[from] serde_json::Error),
    /// A field holds a value outside its range.
    #[error("the task spec's `{field}` {problem}")]
    Invalid {
        /// The field.
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
}

impl TaskSpec {
    /// Checks every field's range (the environment checks its own config).
    pub fn validate(&self) -> Result<(), SpecError> {
        let invalid = |field, problem: String| Err(SpecError::Invalid { field, problem });
        if self.env.is_empty() {
            return invalid("env", "is empty".into());
        }
        if let Some(config) = &self.env_config
            && !config.is_object()
        {
            return invalid("env_config", format!("must be a JSON object, not {config}"));
        }
        match (&self.spaces, is_foreign(&self.env)) {
            (None, true) => {
                return invalid("spaces", format!("must describe {}'s interface", self.env));
            }
            (Some(_), false) => {
                return invalid(
                    "spaces",
                    format!("belongs to gym: environments only, not {}", self.env),
                );
            }
            (Some(spaces), true) => {
                if let Some(problem) = spaces.problem() {
                    return invalid("spaces", problem);
                }
            }
            (None, false) => {}
        }
        if self.horizon == 0 {
            return invalid("horizon", "must be at least 1 step".into());
        }
        if !(self.discount > 0.0 && self.discount <= 1.0) {
            return invalid(
                "discount",
                format!("must lie in (0, 1], not {}", self.discount),
            );
        }
        if self.scenarios.count == 0 {
            return invalid("scenarios", "must hold at least 1 scenario".into());
        }
        if self.scenarios.count > crate::MAX_SCENARIOS {
            return invalid(
                "scenarios",
                format!(
                    "must hold at most 2⁵³ scenarios, not {}",
                    self.scenarios.count
                ),
            );
        }
        Ok(())
    }

    /// The wire form: compact JSON, with f64s that parse back to the same bits.
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).expect("a task spec always serializes")
    }

    /// Reads and validates the wire form.
    pub fn from_json(bytes: &[u8]) -> Result<TaskSpec, SpecError> {
        let spec: TaskSpec = serde_json::from_slice(bytes)?;
        spec.validate()?;
        Ok(spec)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> TaskSpec {
        TaskSpec {
            env: "cartpole".into(),
            env_config: Some(serde_json::json!({"wind_std": 0.5})),
            policy: PolicySpec {
                kind: PolicyKind::Linear,
                bias: true,
                hidden: Vec::new(),
            },
            horizon: 200,
            discount: 0.99,
            scenarios: ScenarioSet::training(7, 64),
            spaces: None,
        }
    }

    #[test]
    fn the_wire_form_round_trips() {
        let spec = spec();
        assert_eq!(TaskSpec::from_json(&spec.to_json()).unwrap(), spec);
    }

    #[test]
    fn unknown_fields_and_bad_ranges_are_named() {
        let mut value = serde_json::to_value(spec()).unwrap();
        value["horizn"] = serde_json::json!(3);
        let err = TaskSpec::from_json(value.to_string().as_bytes()).unwrap_err();
        assert!(err.to_string().contains("unknown field `horizn`"), "{err}");

        let bad = TaskSpec {
            discount: 1.5,
            ..spec()
        };
        let err = TaskSpec::from_json(&bad.to_json()).unwrap_err();
        assert!(
            err.to_string().contains("`discount` must lie in (0, 1]"),
            "{err}"
        );

        let bad = TaskSpec {
            env_config: Some(serde_json::json!([1, 2])),
            ..spec()
        };
        let err = TaskSpec::from_json(&bad.to_json()).unwrap_err();
        assert!(
            err.to_string()
                .contains("`env_config` must be a JSON object"),
            "{err}"
        );
    }
}
