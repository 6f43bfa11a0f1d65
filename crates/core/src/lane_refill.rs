//! Lane refill, the lane kernel's feed for one candidate: when a lane's episode ends,
//! the lane takes the range's next scenario at once, instead of idling masked until
//! the longest episode of its block has ended.
//!
//! With one candidate there is no noise to share between candidates, so nothing ties
//! a lane to its block's other scenarios: each lane runs its own scenario from its own
//! step. Every scenario is reset, stepped and summed exactly as [`rollout`] does it
//! (the discount weight is a lane of its own, multiplied step by step from 1), so its
//! payoff keeps its bits; only which lane computes it, and when, changes.
//!
//! [`rollout`]: crate::rollout

use std::collections::VecDeque;
use std::ops::Range;

use pegasus_lanes::{Lane, Mask};

use crate::chacha;
use crate::lane_workspace::{NOISE_CHUNK, Rollouts, draw_through, gather};
use crate::scenario::ScenarioNoise;
use crate::simulator::{LaneSimulator, Simulator};
use crate::task::BatchRange;

/// The range's scenarios not yet started: a batch at a time, their noise made ready
/// together (the reset draws, and the first chunk of steps) so that the ChaCha passes
/// run full.
pub(crate) struct Waiting {
    /// The first scenario not yet in `ready`.
    next: usize,
    ready: VecDeque<(usize, ScenarioNoise)>,
}

impl Waiting {
    /// The scenarios of a range from `start` on.
    pub fn new(start: usize) -> Waiting {
        Waiting {
            next: start,
            ready: VecDeque::new(),
        }
    }

    /// Whether a scenario is still to start.
    pub fn any(&self, request: &BatchRange<'_>) -> bool {
        !self.ready.is_empty() || self.next < request.range.end
    }

    /// The next scenario to start, and its noise.
    fn next(&mut self, request: &mut BatchRange<'_>) -> Option<(usize, ScenarioNoise)> {
        if self.ready.is_empty() && self.next < request.range.end {
            let batch = self.next..(self.next + chacha::LANES).min(request.range.end);
            let mut noises = Vec::with_capacity(batch.len());
            (request.task).noises(request.scenarios, request.cache, batch.clone(), &mut noises);
            let first_chunk = NOISE_CHUNK.min(request.task.horizon().steps);
            if first_chunk > 0 {
                let mut stale: Vec<(&mut ScenarioNoise, usize)> = (noises.iter_mut())
                    .filter(|noise| noise.lacks(first_chunk - 1))
                    .map(|noise| (noise, first_chunk - 1))
                    .collect();
                ScenarioNoise::fill_each(&mut stale);
            }
            self.ready.extend(batch.clone().zip(noises));
            self.next = batch.end;
        }
        self.ready.pop_front()
    }
}

/// Writes the payoffs of `slot`'s ended lanes and starts the range's next scenarios
/// in its idle lanes, at chunk step `phase`. Returns the ended lanes' steps.
#[inline(always)]
pub(crate) fn refill_slot<S: LaneSimulator, L: Lane>(
    sim: &S,
    lanes: &mut Rollouts<L>,
    (slot, phase): (usize, usize),
    waiting: &mut Waiting,
    request: &mut BatchRange<'_>,
) -> u64 {
    let idle = !lanes.running[slot];
    let ended = lanes.occupied[slot] & idle;
    let starts = idle.any() && waiting.any(request);
    if !(ended.any() || starts) {
        return 0;
    }
    let mut steps = 0;
    for i in 0..L::WIDTH {
        if lanes.running[slot].get(i) {
            continue;
        }
        steps += finish_lane(sim, lanes, slot, i, request);
        if let Some((index, noise)) = waiting.next(request) {
            let horizon = request.task.horizon().steps;
            start_lane(sim, lanes, (slot, i), (index, noise), (phase, horizon));
        }
    }
    steps
}

/// Lane `i` of `slot` reset to scenario `index` with its `noise`, and, past the
/// chunk's first step, the chunk's rest loaded from its tapes.
#[inline(always)]
fn start_lane<S: LaneSimulator, L: Lane>(
    sim: &S,
    lanes: &mut Rollouts<L>,
    (slot, i): (usize, usize),
    (index, noise): (usize, ScenarioNoise),
    (phase, horizon): (usize, usize),
) {
    sim.reset(noise.reset(), &mut lanes.reset_state);
    let state_dim = sim.state_dim();
    let state = &mut lanes.state[slot * state_dim..(slot + 1) * state_dim];
    gather(state, i, &lanes.reset_state);
    lanes.total[slot].set(i, 0.0);
    lanes.taken[slot].set(i, 0.0);
    lanes.weight[slot].set(i, 1.0);
    let lane = L::Mask::from_fn(|k| k == i);
    lanes.occupied[slot] = lanes.occupied[slot] | lane;
    // At a horizon of zero the lane takes no step.
    if horizon > 0 {
        lanes.running[slot] = lanes.running[slot] | lane;
    }
    lanes.scenario[slot * L::WIDTH + i] = Some((index, noise));
    if phase != 0 && horizon > 0 {
        load_lane(
            lanes,
            (slot, i),
            0..(NOISE_CHUNK - phase).min(horizon),
            phase,
        );
    }
}

/// The payoff of lane `i` of `slot` into the output and its noise back to the cache,
/// if the lane holds a scenario. Returns the scenario's steps.
#[inline(always)]
pub(crate) fn finish_lane<S: Simulator, L: Lane>(
    sim: &S,
    lanes: &mut Rollouts<L>,
    slot: usize,
    i: usize,
    request: &mut BatchRange<'_>,
) -> u64 {
    let Some((index, noise)) = lanes.scenario[slot * L::WIDTH + i].take() else {
        return 0;
    };
    let (total, taken) = (lanes.total[slot].get(i), lanes.taken[slot].get(i));
    request.out[index - request.range.start] = sim.payoff().of(total, taken);
    lanes.occupied[slot] = lanes.occupied[slot] & !L::Mask::from_fn(|k| k == i);
    request.cache.keep(request.scenarios, index, noise);
    (request.after_scenario)();
    taken as u64
}

/// Every running lane of `slot` given the noise of its next [`NOISE_CHUNK`] steps
/// (fewer at the horizon), the tapes that lack some generated together first.
#[inline(always)]
pub(crate) fn load_chunk<L: Lane>(lanes: &mut Rollouts<L>, slot: usize, horizon: usize) {
    let running = lanes.running[slot];
    let taken = lanes.taken[slot];
    let steps_of = |i: usize| {
        let t = taken.get(i) as usize;
        t..(t + NOISE_CHUNK).min(horizon)
    };
    let block = &mut lanes.scenario[slot * L::WIDTH..(slot + 1) * L::WIDTH];
    let mut stale: Vec<(&mut ScenarioNoise, usize)> = Vec::new();
    for (i, held) in block.iter_mut().enumerate() {
        if let Some((_, noise)) = held
            && running.get(i)
            && noise.lacks(steps_of(i).end - 1)
        {
            stale.push((noise, draw_through(&steps_of(i), horizon)));
        }
    }
    if !stale.is_empty() {
        ScenarioNoise::fill_each(&mut stale);
    }
    for i in 0..L::WIDTH {
        if running.get(i) {
            load_lane(lanes, (slot, i), steps_of(i), 0);
        }
    }
}

/// Steps `steps` of lane `i`'s scenario into its lane of `slot`'s chunk, from chunk
/// step `phase` on, generating them first if its tapes lack them.
#[inline(always)]
fn load_lane<L: Lane>(
    lanes: &mut Rollouts<L>,
    (slot, i): (usize, usize),
    steps: Range<usize>,
    phase: usize,
) {
    let (env_draws, policy_draws) = (lanes.env_draws, lanes.policy_draws);
    let Some((_, noise)) = &mut lanes.scenario[slot * L::WIDTH + i] else {
        return;
    };
    if noise.lacks(steps.end - 1) {
        ScenarioNoise::fill_each(&mut [(noise, steps.end - 1)]);
    }
    let (env, policy) = noise.tapes();
    let at = slot * NOISE_CHUNK + phase;
    gather(
        &mut lanes.env_noise[at * env_draws..],
        i,
        env.steps(steps.clone()),
    );
    gather(
        &mut lanes.policy_noise[at * policy_draws..],
        i,
        policy.steps(steps),
    );
}
