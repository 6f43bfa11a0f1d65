//! `pegasus worker`: one farm worker, started by the coordinator with the address of
//! its run and its slot; the task arrives through shared memory.

use anyhow::{Context, Result};
use pegasus_farm::{WorkerOptions, protocol::PROTOCOL_VERSION};

use crate::args::WorkerArgs;

/// Test hook: a worker announcing another protocol version, to check the refusal.
const ANNOUNCE_VERSION_VAR: &str = "PEGASUS_FARM_ANNOUNCE_VERSION";

pub fn worker(args: &WorkerArgs) -> Result<()> {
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
        parent_pid: args.parent_pid,
        announce_version,
    };
    pegasus_farm::serve(&options).with_context(|| format!("worker {}", args.slot))
}
