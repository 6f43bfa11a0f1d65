//! The deterministic simulative model PEGASUS needs: `s' = g(s, a, p)`.

use crate::scenario::Draws;

/// The actions a simulator accepts. Actions are always passed as `&[f64]`; a discrete
/// action is one component holding the action's index.
#[derive(Clone, Debug, PartialEq)]
pub enum ActionSpace {
    /// `n` actions, numbered `0..n`.
    Discrete(usize),
    /// A box: component `j` lies in `[low[j], high[j]]`.
    Continuous {
        /// Lower bounds, one per component.
        low: Vec<f64>,
        /// Upper bounds, one per component.
        high: Vec<f64>,
    },
}

impl ActionSpace {
    /// Components of an action vector.
    pub fn dim(&self) -> usize {
        match self {
            ActionSpace::Discrete(_) => 1,
            ActionSpace::Continuous { low, .. } => low.len(),
        }
    }
}

/// How a scenario's rewards add up to its payoff.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Payoff {
    /// `Σ_t γ^t r_t`.
    Total,
    /// `(1/T) Σ_t γ^t r_t` over the `T` steps taken (an average-reward task).
    Average,
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The step's reward.
    pub reward: f64,
    /// Whether the episode ended in this step.
    pub terminated: bool,
}

/// A simulator written as a pure function of (state, action, random numbers).
///
/// A simulator holds parameters only, never a generator: every random number it uses
/// comes from the scenario, passed in as `noise`, so the same inputs always give the
/// same output. The internal state is a flat `[f64]` of [`Simulator::state_dim`]
/// numbers (what `pegasus sim step` reads and writes); the policy sees only the
/// observation, which may be less (a POMDP).
pub trait Simulator: Send + Sync {
    /// The environment id, as on the command line.
    fn id(&self) -> &'static str;
    /// Length of the internal state.
    fn state_dim(&self) -> usize;
    /// Length of the observation the policy sees.
    fn observation_dim(&self) -> usize;
    /// The actions it accepts.
    fn action_space(&self) -> ActionSpace;
    /// Steps in an episode unless the user sets a horizon.
    fn default_horizon(&self) -> usize;
    /// How rewards combine into a scenario's payoff.
    fn payoff(&self) -> Payoff {
        Payoff::Total
    }
    /// Numbers drawn to pick the initial state.
    fn reset_draws(&self) -> Draws;
    /// Numbers drawn by one step.
    fn step_draws(&self) -> Draws;
    /// Writes the initial state chosen by the reset draws into `state`.
    fn reset(&self, noise: &[f64], state: &mut [f64]);
    /// Writes what the policy sees of `state` into `observation`.
    fn observe(&self, state: &[f64], observation: &mut [f64]);
    /// Advances `state` in place under `action` and the step's draws.
    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition;
    /// Checks a state given from outside (`pegasus sim step`): finite and of the right
    /// length, plus any invariant the simulator relies on. The message names the problem.
    fn validate_state(&self, state: &[f64]) -> Result<(), String> {
        if state.len() != self.state_dim() {
            return Err(format!(
                "state has {} numbers, {} expects {}",
                state.len(),
                self.id(),
                self.state_dim()
            ));
        }
        if let Some(bad) = state.iter().find(|x| !x.is_finite()) {
            return Err(format!("state holds the non-finite number {bad}"));
        }
        Ok(())
    }
}

/// Checks an action given from outside against a space: right length, finite, and
/// for discrete spaces an integer index in range.
pub fn validate_action(space: &ActionSpace, action: &[f64]) -> Result<(), String> {
    if action.len() != space.dim() {
        return Err(format!(
            "action has {} numbers, expected {}",
            action.len(),
            space.dim()
        ));
    }
    if let Some(bad) = action.iter().find(|x| !x.is_finite()) {
        return Err(format!("action holds the non-finite number {bad}"));
    }
    if let ActionSpace::Discrete(n) = space {
        let a = action[0];
        if a.fract() != 0.0 || a < 0.0 || a >= *n as f64 {
            return Err(format!(
                "action {a} is not one of the {n} discrete actions 0..{n}"
            ));
        }
    }
    Ok(())
}
