//! `pegasus worker`: one farm worker, started by the coordinator with the task it
//! evaluates and the run it belongs to.

use std::time::Duration;

use anyhow::{Context, Result};
use pegasus_core::{Horizon, Task};
use pegasus_farm::{WorkerOptions, protocol::PROTOCOL_VERSION};

use crate::args::WorkerArgs;
use crate::setup;

/// Test hook: a worker announcing another protocol version, to check the refusal.
const ANNOUNCE_VERSION_VAR: &str = "PEGASUS_FARM_ANNOUNCE_VERSION";

pub fn worker(args: &WorkerArgs) -> Result<()> {
    let config: Option<serde_json::Value> = args
        .env_config_json
        .as_deref()
        .map(serde_json::from_str)
        .transpose()
        .context("--env-config-json")?;
    let env = pegasus_envs::build(&args.env, config.as_ref())?;
    let class = setup::policy_class(env.as_ref(), args.policy_kind, Some(args.bias))?;
    let horizon = Horizon {
        steps: args.horizon,
        discount: args.discount,
    };
    let task = Task::new(env, class, horizon)?;
    let announce_version = match std::env::var(ANNOUNCE_VERSION_VAR) {
        Ok(text) => text
            .parse()
            .with_context(|| format!("{ANNOUNCE_VERSION_VAR}={text}"))?,
        Err(_) => PROTOCOL_VERSION,
    };
    let options = WorkerOptions {
        prefix: args.prefix.clone(),
        root: args.root.clone(),
        run_id: args.run_id,
        slot: args.slot,
        capacity: args.capacity,
        parent_pid: args.parent_pid,
        spin: Duration::from_micros(args.spin_us),
        noise_budget: args.noise_memory_bytes,
        announce_version,
    };
    pegasus_farm::serve(&task, &options).with_context(|| format!("worker {}", args.slot))
}
