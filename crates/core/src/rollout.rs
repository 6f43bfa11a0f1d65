//! One episode of one policy on one scenario: the only place a payoff is computed.

use crate::policy::{PolicyClass, StepView};
use crate::scenario::ScenarioNoise;
use crate::simulator::Simulator;

/// What an episode produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// The scenario's payoff, `Σ γ^t r_t` (or its average over the steps taken).
    pub payoff: f64,
    /// Steps simulated before termination or the horizon.
    pub steps: usize,
    /// Whether the simulator ended the episode (rather than the horizon).
    pub terminated: bool,
    /// The reward of the last step (a crash penalty, a goal bonus, ...).
    pub final_reward: f64,
}

/// Scratch buffers for rollouts, reused across episodes so the hot loop never
/// allocates.
#[derive(Clone, Debug)]
pub struct Workspace {
    state: Vec<f64>,
    observation: Vec<f64>,
    outputs: Vec<f64>,
    action: Vec<f64>,
}

impl Workspace {
    /// Buffers sized for `sim` and `policy`.
    pub fn new(sim: &(impl Simulator + ?Sized), policy: &PolicyClass) -> Workspace {
        Workspace {
            state: vec![0.0; sim.state_dim()],
            observation: vec![0.0; sim.observation_dim()],
            outputs: vec![0.0; policy.scratch_len()],
            action: vec![0.0; sim.action_space().dim()],
        }
    }
}

/// How long an episode runs and how its rewards are weighted.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Horizon {
    /// Maximum steps.
    pub steps: usize,
    /// The discount γ in `(0, 1]`.
    pub discount: f64,
}

/// Runs one episode: reset from the scenario's reset draws, then observe → act →
/// step until termination or the horizon. Rewards are added in step order with
/// weights `γ^t` computed by repeated multiplication (exactly 1 when γ = 1).
#[inline]
pub fn rollout<S: Simulator + ?Sized>(
    sim: &S,
    policy: &PolicyClass,
    theta: &[f64],
    noise: &mut ScenarioNoise,
    horizon: Horizon,
    workspace: &mut Workspace,
) -> Episode {
    rollout_observed(sim, policy, theta, noise, horizon, workspace, &mut |_| {})
}

/// [`rollout`], showing every step to `on_step` (statistics of the states visited,
/// score functions); with a no-op closure it compiles to the same loop.
#[inline]
pub fn rollout_observed<S: Simulator + ?Sized, F: FnMut(&StepView<'_>)>(
    sim: &S,
    policy: &PolicyClass,
    theta: &[f64],
    noise: &mut ScenarioNoise,
    horizon: Horizon,
    workspace: &mut Workspace,
    on_step: &mut F,
) -> Episode {
    let Workspace {
        state,
        observation,
        outputs,
        action,
    } = workspace;
    sim.reset(noise.reset(), state);
    let (env_noise, policy_noise) = noise.tapes();
    let mut total = 0.0;
    let mut weight = 1.0;
    let mut steps = 0;
    let mut terminated = false;
    let mut final_reward = f64::NAN;
    while steps < horizon.steps {
        sim.observe(state, observation);
        let drawn = policy_noise.step(steps);
        policy.act(theta, observation, drawn, outputs, action);
        on_step(&StepView {
            observation,
            outputs: &outputs[..policy.output_dim()],
            policy_noise: drawn,
            action,
        });
        let transition = sim.step(state, action, env_noise.step(steps));
        total += weight * transition.reward;
        final_reward = transition.reward;
        weight *= horizon.discount;
        steps += 1;
        if transition.terminated {
            terminated = true;
            break;
        }
    }
    let payoff = sim.payoff().of(total, steps as f64);
    Episode {
        payoff,
        steps,
        terminated,
        final_reward,
    }
}
