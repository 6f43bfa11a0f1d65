//! `envs`: the environments and their dimensions.

use pegasus_core::ActionSpace;
use serde::Serialize;

use crate::process::error::SessionError;

/// One environment, as `pegasus envs` lists it.
#[derive(Clone, Debug, Serialize)]
pub struct EnvironmentRow {
    /// Its id.
    pub id: &'static str,
    /// What it is.
    pub summary: &'static str,
    /// Numbers in its state.
    pub state_dim: usize,
    /// Numbers a policy observes.
    pub observation_dim: usize,
    /// `discrete` or `continuous`.
    pub action_kind: &'static str,
    /// Discrete actions, or continuous action components.
    pub actions: usize,
    /// Steps per episode by default.
    pub default_horizon: usize,
    /// The draws of one step.
    pub step_draws: pegasus_core::Draws,
}

/// Every environment, in the registry's order.
pub fn environments() -> Result<Vec<EnvironmentRow>, SessionError> {
    pegasus_envs::ENVIRONMENTS
        .iter()
        .map(|info| {
            let env = pegasus_envs::build(info.id, None)?;
            let sim = env.simulator();
            let (action_kind, actions) = match sim.action_space() {
                ActionSpace::Discrete(n) => ("discrete", n),
                ActionSpace::Continuous { low, .. } => ("continuous", low.len()),
            };
            Ok(EnvironmentRow {
                id: info.id,
                summary: info.summary,
                state_dim: sim.state_dim(),
                observation_dim: sim.observation_dim(),
                action_kind,
                actions,
                default_horizon: sim.default_horizon(),
                step_draws: sim.step_draws(),
            })
        })
        .collect()
}

impl std::fmt::Display for EnvironmentRow {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let actions = format!("{} {}", self.actions, self.action_kind);
        write!(
            f,
            "{:<24} state {:>2}  observation {:>2}  actions {:<14} horizon {:>5}  {}",
            self.id,
            self.state_dim,
            self.observation_dim,
            actions,
            self.default_horizon,
            self.summary
        )
    }
}
