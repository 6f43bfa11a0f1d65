//! Environments simulated outside Rust: `gym:ID` is a gymnasium environment stepped
//! by Python farm workers. Rust never steps it; it knows only its interface (what the
//! policy class is built for), as the Python side described it, kept in the task spec
//! so that every worker can be checked against it.

use serde::{Deserialize, Serialize};

use crate::simulator::ActionSpace;

/// The start of every foreign environment id.
pub const GYM_PREFIX: &str = "gym:";

/// Whether `id` names an environment that only Python workers can step.
pub fn is_foreign(id: &str) -> bool {
    id.starts_with(GYM_PREFIX)
}

/// The interface of a foreign environment: its observation length, its actions and
/// the episode length its own time limit sets.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ForeignSpaces {
    /// Components of an observation (a flat `Box`).
    pub observation_dim: usize,
    /// The actions.
    pub actions: ForeignActions,
    /// Steps after which the environment truncates an episode (gymnasium's
    /// `max_episode_steps`), if it has such a limit: the default horizon.
    #[serde(default)]
    pub max_episode_steps: Option<usize>,
}

/// A foreign action space, as JSON: `{"discrete": n}` or `{"box": {"low": [..], "high": [..]}}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum ForeignActions {
    /// `n` actions, `0..n`.
    Discrete(usize),
    /// A box of finite bounds.
    Box {
        /// Lower bounds.
        low: Vec<f64>,
        /// Upper bounds.
        high: Vec<f64>,
    },
}

/// Episode length when the environment sets none.
pub const FOREIGN_DEFAULT_HORIZON: usize = 1000;

impl ForeignSpaces {
    /// What is wrong with these spaces, if anything.
    pub fn problem(&self) -> Option<String> {
        if self.observation_dim == 0 {
            return Some("the observation has no components".into());
        }
        match &self.actions {
            ForeignActions::Discrete(n) if *n < 2 => Some(format!(
                "a discrete space of {n} actions leaves nothing to choose"
            )),
            ForeignActions::Box { low, high } if low.is_empty() || low.len() != high.len() => {
                Some(format!(
                    "the action box has {} lower and {} upper bounds",
                    low.len(),
                    high.len()
                ))
            }
            ForeignActions::Box { low, high }
                if low
                    .iter()
                    .zip(high)
                    .any(|(l, h)| !(l.is_finite() && h.is_finite() && l <= h)) =>
            {
                Some("the action box must have finite bounds, low ≤ high".into())
            }
            _ if self.max_episode_steps == Some(0) => {
                Some("max_episode_steps must be at least 1".into())
            }
            _ => None,
        }
    }

    /// The action space the policy class is built for.
    pub fn action_space(&self) -> ActionSpace {
        match &self.actions {
            ForeignActions::Discrete(n) => ActionSpace::Discrete(*n),
            ForeignActions::Box { low, high } => ActionSpace::Continuous {
                low: low.clone(),
                high: high.clone(),
            },
        }
    }

    /// Steps per episode unless the user sets a horizon.
    pub fn default_horizon(&self) -> usize {
        self.max_episode_steps.unwrap_or(FOREIGN_DEFAULT_HORIZON)
    }
}

/// The interface as numbers, as a worker announces it in its ready message:
/// `[observation_dim, n (0 for a box), action components, low…, high…]`. The
/// coordinator compares them bit for bit with its own.
pub fn interface_numbers(observation_dim: usize, actions: &ActionSpace) -> Vec<f64> {
    let mut numbers = vec![observation_dim as f64];
    match actions {
        ActionSpace::Discrete(n) => numbers.extend([*n as f64, 1.0]),
        ActionSpace::Continuous { low, high } => {
            numbers.extend([0.0, low.len() as f64]);
            numbers.extend(low);
            numbers.extend(high);
        }
    }
    numbers
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spaces_read_from_json_and_bad_ones_are_named() {
        let spaces: ForeignSpaces = serde_json::from_str(
            r#"{"observation_dim": 4, "actions": {"box": {"low": [-3.0], "high": [3.0]}}, "max_episode_steps": 1000}"#,
        )
        .unwrap();
        assert_eq!(spaces.problem(), None);
        assert_eq!(spaces.default_horizon(), 1000);
        assert_eq!(
            interface_numbers(4, &spaces.action_space()),
            vec![4.0, 0.0, 1.0, -3.0, 3.0]
        );
        let discrete: ForeignSpaces =
            serde_json::from_str(r#"{"observation_dim": 4, "actions": {"discrete": 2}}"#).unwrap();
        assert_eq!(discrete.action_space(), ActionSpace::Discrete(2));
        assert_eq!(discrete.default_horizon(), FOREIGN_DEFAULT_HORIZON);
        let one = ForeignSpaces {
            actions: ForeignActions::Discrete(1),
            ..discrete.clone()
        };
        assert!(one.problem().unwrap().contains("1 actions"));
        let inverted = ForeignSpaces {
            actions: ForeignActions::Box {
                low: vec![1.0],
                high: vec![-1.0],
            },
            ..discrete
        };
        assert!(inverted.problem().unwrap().contains("low ≤ high"));
        assert!(is_foreign("gym:CartPole-v1") && !is_foreign("cartpole"));
    }
}
