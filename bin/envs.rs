//! `pegasus envs`: the environments and their dimensions.

use anyhow::Result;
use pegasus_core::ActionSpace;
use serde_json::json;

pub fn list(as_json: bool) -> Result<()> {
    for info in pegasus_envs::ENVIRONMENTS {
        let env = pegasus_envs::build(info.id, None)?;
        let sim = env.simulator();
        let actions = match sim.action_space() {
            ActionSpace::Discrete(n) => format!("{n} discrete"),
            ActionSpace::Continuous { low, .. } => format!("{} continuous", low.len()),
        };
        if as_json {
            let (kind, count) = match sim.action_space() {
                ActionSpace::Discrete(n) => ("discrete", n),
                ActionSpace::Continuous { low, .. } => ("continuous", low.len()),
            };
            let line = json!({
                "id": info.id,
                "summary": info.summary,
                "state_dim": sim.state_dim(),
                "observation_dim": sim.observation_dim(),
                "action_kind": kind,
                "actions": count,
                "default_horizon": sim.default_horizon(),
                "step_draws": sim.step_draws(),
            });
            println!("{line}");
        } else {
            println!(
                "{:<24} state {:>2}  observation {:>2}  actions {:<14} horizon {:>5}  {}",
                info.id,
                sim.state_dim(),
                sim.observation_dim(),
                actions,
                sim.default_horizon(),
                info.summary
            );
        }
    }
    Ok(())
}
