//! The lane kernel's workspace: the rollouts stepped together, structure of arrays,
//! and the chunk of noise each block's lanes read. Both of the kernel's feeds
//! ([`crate::lane_rollout`]'s groups and [`crate::lane_refill`]) work on it.

use std::ops::Range;

use pegasus_lanes::{Lane, Mask};

use crate::policy::PolicyClass;
use crate::scenario::ScenarioNoise;
use crate::simulator::Simulator;

/// Independent rollouts stepped together, so that the core overlaps their latency
/// chains: a step of one rollout is a long chain of dependent operations (a sine, two
/// divisions), and one chain leaves most of the core idle.
pub(crate) const CHAINS: usize = 4;

/// Steps whose noise is moved from the scenarios' tapes into lanes at a time: one
/// pass over the tapes, then each step of every candidate loads its noise whole.
pub(crate) const NOISE_CHUNK: usize = 16;

/// The last step to draw when a chunk needs `steps` and its tapes lack them: a
/// quarter of the steps already taken ahead, in whole chunks, so that a long episode
/// draws its tapes in few passes while one that ends early wastes little.
pub(crate) fn draw_through(steps: &Range<usize>, horizon: usize) -> usize {
    let ahead = steps.start / 4 / NOISE_CHUNK * NOISE_CHUNK;
    (steps.end + ahead).min(horizon) - 1
}

/// Buffers for the rollouts stepped together, structure of arrays: one rollout (a
/// *slot*) per block × candidate, and each block's noise of the current chunk.
pub(crate) struct Rollouts<L: Lane> {
    pub candidates: usize,
    pub state: Vec<L>,
    /// Lanes whose episode goes on.
    pub running: Vec<<L as Lane>::Mask>,
    /// Lanes that hold a scenario whose payoff is still to be written (refill).
    pub occupied: Vec<<L as Lane>::Mask>,
    pub total: Vec<L>,
    /// Steps taken, which is also each lane's next step.
    pub taken: Vec<L>,
    /// The discount weight of each lane's next step.
    pub weight: Vec<L>,
    /// Lane `slot · L + i`'s scenario and its noise (refill).
    pub scenario: Vec<Option<(usize, ScenarioNoise)>>,
    pub observation: Vec<L>,
    pub outputs: Vec<L>,
    pub action: Vec<L>,
    /// Each block's noise for the steps of the current chunk, lane-major: step `s`
    /// of the chunk, draw `d` of block `b` at `(b · NOISE_CHUNK + s) · draws + d`.
    pub env_noise: Vec<L>,
    pub policy_noise: Vec<L>,
    pub env_draws: usize,
    pub policy_draws: usize,
    pub reset_state: Vec<f64>,
}

impl<L: Lane> Rollouts<L> {
    /// Inlined into the kernel, so its one lane operation is compiled for the kernel's
    /// instruction set (an out-of-line intrinsic is a call per operation).
    #[inline(always)]
    pub fn new<S: Simulator>(
        sim: &S,
        policy: &PolicyClass,
        blocks: usize,
        candidates: usize,
    ) -> Rollouts<L> {
        let zero = L::splat(0.0);
        let zeros = |n: usize| vec![zero; n];
        let slots = blocks * candidates;
        let (env_draws, policy_draws) = (sim.step_draws().total(), policy.step_draws().total());
        Rollouts {
            candidates,
            state: zeros(slots * sim.state_dim()),
            running: vec![L::Mask::splat(false); slots],
            occupied: vec![L::Mask::splat(false); slots],
            total: zeros(slots),
            taken: zeros(slots),
            weight: zeros(slots),
            scenario: (0..slots * L::WIDTH).map(|_| None).collect(),
            observation: zeros(sim.observation_dim()),
            outputs: zeros(policy.scratch_len()),
            action: zeros(sim.action_space().dim()),
            env_noise: zeros(blocks * NOISE_CHUNK * env_draws),
            policy_noise: zeros(blocks * NOISE_CHUNK * policy_draws),
            env_draws,
            policy_draws,
            reset_state: vec![0.0; sim.state_dim()],
        }
    }

    /// Blocks of `L` lanes.
    pub fn blocks(&self) -> usize {
        self.running.len() / self.candidates
    }
}

/// Lane `i` of each of `into`'s components set to the matching number of `values`.
#[inline(always)]
pub(crate) fn gather<L: Lane>(into: &mut [L], i: usize, draws: &[f64]) {
    for (lane, &x) in into.iter_mut().zip(draws) {
        lane.set(i, x);
    }
}
