//! `pegasus sim step`: noiseless transitions of a simulator, JSON lines in and out.

use std::io::{BufRead, Write};

use anyhow::{Context, Result, anyhow};
use pegasus_core::validate_action;
use serde::Deserialize;

use crate::args::EnvArgs;
use crate::config;

#[derive(Deserialize)]
struct StepInput {
    state: Vec<f64>,
    action: ActionInput,
}

/// An action as a bare number (`1`) or a vector (`[1.57]`).
#[derive(Deserialize)]
#[serde(untagged)]
enum ActionInput {
    Scalar(f64),
    Vector(Vec<f64>),
}

/// Reads `{"state", "action"}` lines from stdin and writes one
/// `{"next_state", "reward", "terminated"}` line each, with every draw neutral (all
/// disturbances zero). Blank lines are skipped; a bad line stops with its number.
pub fn step(args: &EnvArgs) -> Result<()> {
    let env = config::environment(args)?.env;
    let sim = env.simulator();
    let actions = sim.action_space();
    let neutral = sim.step_draws().neutral();
    let mut out = std::io::BufWriter::new(std::io::stdout().lock());
    for (index, line) in std::io::stdin().lock().lines().enumerate() {
        let number = index + 1;
        let line = line.context("cannot read stdin")?;
        if line.trim().is_empty() {
            continue;
        }
        let input: StepInput = serde_json::from_str(&line).with_context(|| {
            format!("stdin line {number} is not a {{\"state\", \"action\"}} object")
        })?;
        let mut state = input.state;
        let action = match input.action {
            ActionInput::Scalar(a) => vec![a],
            ActionInput::Vector(a) => a,
        };
        sim.validate_state(&state)
            .map_err(|e| anyhow!("stdin line {number}: {e}"))?;
        validate_action(&actions, &action).map_err(|e| anyhow!("stdin line {number}: {e}"))?;
        let transition = sim.step(&mut state, &action, &neutral);
        if state.iter().any(|x| !x.is_finite()) || !transition.reward.is_finite() {
            return Err(anyhow!(
                "stdin line {number}: the step produced a non-finite state or reward"
            ));
        }
        let record = serde_json::json!({
            "next_state": state,
            "reward": transition.reward,
            "terminated": transition.terminated,
        });
        serde_json::to_writer(&mut out, &record)?;
        writeln!(out)?;
        out.flush()?;
    }
    Ok(())
}
