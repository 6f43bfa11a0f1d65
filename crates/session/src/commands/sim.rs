//! `sim step`: noiseless transitions of a simulator, JSON lines in and out.

use std::io::{BufRead, Write};

use pegasus_core::{Environment, validate_action};
use serde::Deserialize;

use crate::process::error::SessionError;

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

/// Reads `{"state", "action"}` lines from `input` and writes one
/// `{"next_state", "reward", "terminated"}` line each to `output`, with every draw
/// neutral (all disturbances zero). Blank lines are skipped; a bad line stops with its
/// number.
pub fn step_lines(
    env: &dyn Environment,
    input: impl BufRead,
    mut output: impl Write,
) -> Result<(), SessionError> {
    let sim = env.simulator();
    let actions = sim.action_space();
    let neutral = sim.step_draws().neutral();
    let stdout = std::path::Path::new("standard output");
    let bad = |number: usize, problem: String| SessionError::Line { number, problem };
    for (index, line) in input.lines().enumerate() {
        let number = index + 1;
        let line = line.map_err(SessionError::io(
            "read",
            std::path::Path::new("standard input"),
        ))?;
        if line.trim().is_empty() {
            continue;
        }
        let input: StepInput = serde_json::from_str(&line).map_err(|e| {
            bad(
                number,
                format!(" is not a {{\"state\", \"action\"}} object: {e}"),
            )
        })?;
        let mut state = input.state;
        let action = match input.action {
            ActionInput::Scalar(a) => vec![a],
            ActionInput::Vector(a) => a,
        };
        sim.validate_state(&state)
            .map_err(|e| bad(number, format!(": {e}")))?;
        validate_action(&actions, &action).map_err(|e| bad(number, format!(": {e}")))?;
        let transition = sim.step(&mut state, &action, &neutral);
        if state.iter().any(|x| !x.is_finite()) || !transition.reward.is_finite() {
            return Err(bad(
                number,
                ": the step produced a non-finite state or reward".into(),
            ));
        }
        let record = serde_json::json!({
            "next_state": state,
            "reward": transition.reward,
            "terminated": transition.terminated,
        });
        writeln!(output, "{record}")
            .and_then(|()| output.flush())
            .map_err(SessionError::io("write", stdout))?;
    }
    Ok(())
}
