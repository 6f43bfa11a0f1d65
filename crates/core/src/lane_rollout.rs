//! The payoff kernel over lanes: `L` scenarios stepped together, for every candidate
//! of a batch at each step.
//!
//! A block of `L` consecutive scenarios is reset one by one into structure-of-arrays
//! lanes, once per candidate, then every candidate's lanes are observed, acted on and
//! stepped in turn, step after step, until every episode has ended: the candidates'
//! rollouts are independent, so the core overlaps them, and they share the block's
//! noise, moved into lanes a chunk of steps at a time. An ended episode's lane is masked: it keeps computing, but nothing it
//! computes reaches its total, its step count or its noise tapes, so a lane's payoff
//! depends on its own scenario only. The lanes of a last, short block replay the
//! block's first scenario and are masked from the start.

use std::ops::Range;

use pegasus_lanes::{Lane, LaneKernel, Mask};

use crate::policy::{PolicyClass, StepView};
use crate::rollout::{Episode, Horizon};
use crate::scenario::{ScenarioNoise, ScenarioSet};
use crate::simulator::{LaneSimulator, Payoff, Simulator};
use crate::task::{BatchRange, Environment, Task, episodes_of};

/// A [`LaneSimulator`] whose payoffs the lane kernel computes, with the lanes of
/// [`Task::isa`]. The environment builders wrap every simulator that has lanes.
pub struct InLanes<S>(pub S);

impl<S: LaneSimulator + 'static> Environment for InLanes<S> {
    fn simulator(&self) -> &dyn Simulator {
        &self.0
    }

    fn has_lanes(&self) -> bool {
        true
    }

    fn payoffs(&self, request: BatchRange<'_>) -> u64 {
        let isa = request.task.isa();
        pegasus_lanes::dispatch(
            isa,
            LanePayoffs {
                sim: &self.0,
                request,
            },
        )
    }

    fn episodes(
        &self,
        task: &Task,
        scenarios: &ScenarioSet,
        theta: &[f64],
        range: Range<usize>,
        on_step: &mut dyn FnMut(usize, &StepView<'_>),
        on_episode: &mut dyn FnMut(usize, Episode),
    ) {
        episodes_of(&self.0, task, scenarios, theta, range, on_step, on_episode);
    }
}

/// The arguments of [`Environment::payoffs`], run with the lanes [`dispatch`] picks.
///
/// [`dispatch`]: pegasus_lanes::dispatch
struct LanePayoffs<'s, 'r, S> {
    sim: &'s S,
    request: BatchRange<'r>,
}

impl<S: LaneSimulator> LaneKernel for LanePayoffs<'_, '_, S> {
    type Output = u64;

    #[inline(always)]
    fn run<L: Lane>(self) -> u64 {
        let LanePayoffs {
            sim,
            request:
                BatchRange {
                    task,
                    scenarios,
                    thetas,
                    range,
                    cache,
                    out,
                    after_scenario,
                },
        } = self;
        let dim = task.dim();
        assert!(
            dim > 0 && thetas.len().is_multiple_of(dim),
            "a batch is K × {dim} numbers"
        );
        let len = range.len();
        assert_eq!(out.len(), thetas.len() / dim * len, "payoff buffer size");
        assert!(range.end <= scenarios.count, "range past the scenario set");

        let shape = task.noise_shape();
        let candidates = thetas.len() / dim;
        let blocks = blocks_per_group(candidates);
        let mut lanes = LaneWorkspace::<L>::new(sim, task.policy(), blocks, candidates);
        let mut group: Vec<ScenarioNoise> = Vec::with_capacity(blocks * L::WIDTH);
        let mut payoffs = vec![L::splat(0.0); blocks * candidates];
        let mut steps = 0u64;
        let mut start = range.start;
        while start < range.end {
            let end = (start + blocks * L::WIDTH).min(range.end);
            group.clear();
            for j in start..end {
                let kept = cache.take(scenarios, j, shape);
                group.push(kept.unwrap_or_else(|| task.noise(sim, scenarios, j)));
            }
            steps += run_group(sim, task, thetas, &mut group, &mut lanes, &mut payoffs);
            for (b, block_start) in (start..end).step_by(L::WIDTH).enumerate() {
                let n = (end - block_start).min(L::WIDTH);
                for c in 0..candidates {
                    let first = c * len + (block_start - range.start);
                    let lane = payoffs[b * candidates + c];
                    for (i, slot) in out[first..first + n].iter_mut().enumerate() {
                        *slot = lane.get(i);
                    }
                }
            }
            for (j, noise) in (start..end).zip(group.drain(..)) {
                cache.keep(scenarios, j, noise);
                after_scenario();
            }
            start = end;
        }
        steps
    }
}

/// Independent rollouts stepped together, so that the core overlaps their latency
/// chains: a step of one rollout is a long chain of dependent operations (a sine, two
/// divisions), and one chain leaves most of the core idle.
const CHAINS: usize = 4;

/// Steps whose noise is moved from the scenarios' tapes into lanes at a time: one
/// pass over the tapes, then each step of every candidate loads its noise whole.
const NOISE_CHUNK: usize = 16;

/// Blocks of `L` scenarios run together with `candidates` candidates: enough that
/// there are at least [`CHAINS`] rollouts at every step.
fn blocks_per_group(candidates: usize) -> usize {
    CHAINS.div_ceil(candidates.max(1))
}

/// Buffers for a group of rollouts, structure of arrays: one rollout (a *slot*) per
/// block × candidate, and each block's noise of the step, shared by its candidates.
struct LaneWorkspace<L: Lane> {
    candidates: usize,
    state: Vec<L>,
    running: Vec<<L as Lane>::Mask>,
    total: Vec<L>,
    taken: Vec<L>,
    observation: Vec<L>,
    outputs: Vec<L>,
    action: Vec<L>,
    /// Each block's noise for the steps of the current chunk, lane-major: step `s`
    /// of the chunk, draw `d` of block `b` at `(b · NOISE_CHUNK + s) · draws + d`.
    env_noise: Vec<L>,
    policy_noise: Vec<L>,
    reset_state: Vec<f64>,
}

impl<L: Lane> LaneWorkspace<L> {
    /// Inlined into the kernel, so its one lane operation is compiled for the kernel's
    /// instruction set (an out-of-line intrinsic is a call per operation).
    #[inline(always)]
    fn new<S: Simulator>(
        sim: &S,
        policy: &PolicyClass,
        blocks: usize,
        candidates: usize,
    ) -> LaneWorkspace<L> {
        let zero = L::splat(0.0);
        let zeros = |n: usize| vec![zero; n];
        let slots = blocks * candidates;
        LaneWorkspace {
            candidates,
            state: zeros(slots * sim.state_dim()),
            running: vec![L::Mask::splat(false); slots],
            total: zeros(slots),
            taken: zeros(slots),
            observation: zeros(sim.observation_dim()),
            outputs: zeros(policy.scratch_len()),
            action: zeros(sim.action_space().dim()),
            env_noise: zeros(blocks * NOISE_CHUNK * sim.step_draws().total()),
            policy_noise: zeros(blocks * NOISE_CHUNK * policy.step_draws().total()),
            reset_state: vec![0.0; sim.state_dim()],
        }
    }
}

/// The noise of `steps` (one chunk) of the block's scenarios that are `running`, from
/// their tapes into lanes: step `s` of the chunk at `s · draws` of each output. The
/// tapes generate what they lack first, the blocks of all the lanes together.
#[inline(always)]
fn transpose_noise<L: Lane>(
    block: &mut [ScenarioNoise],
    running: L::Mask,
    steps: Range<usize>,
    env_chunk: &mut [L],
    policy_chunk: &mut [L],
) {
    let last = steps.end - 1;
    let mut stale = 0;
    for (i, noise) in block.iter().enumerate() {
        if running.get(i) && noise.lacks(last) {
            stale |= 1 << i;
        }
    }
    if stale != 0 {
        ScenarioNoise::fill_together(block, stale, last);
    }
    for (i, noise) in block.iter_mut().enumerate() {
        if running.get(i) {
            let (env, policy) = noise.tapes();
            gather(env_chunk, i, env.steps(steps.clone()));
            gather(policy_chunk, i, policy.steps(steps.clone()));
        }
    }
}

/// Lane `i` of each of `into`'s components set to the matching number of `values`.
#[inline(always)]
fn gather<L: Lane>(into: &mut [L], i: usize, draws: &[f64]) {
    for (lane, &x) in into.iter_mut().zip(draws) {
        lane.set(i, x);
    }
}

/// The episodes of every candidate of `thetas` on the scenarios of `group` (blocks of
/// `L`, the last one possibly short), each as [`rollout`] runs it: the payoffs into
/// `payoffs` (block `b`, candidate `c` at `b · K + c`; lane `i` for the block's
/// scenario `i`), and the steps simulated.
///
/// [`rollout`]: crate::rollout
#[inline(always)]
fn run_group<S: LaneSimulator, L: Lane>(
    sim: &S,
    task: &Task,
    thetas: &[f64],
    group: &mut [ScenarioNoise],
    lanes: &mut LaneWorkspace<L>,
    payoffs: &mut [L],
) -> u64 {
    let Horizon {
        steps: horizon,
        discount,
    } = task.horizon();
    let candidates = lanes.candidates;
    let env_draws = sim.step_draws().total();
    let policy_draws = task.policy().step_draws().total();
    reset_group(sim, group, lanes);
    let mut weight = 1.0;
    for t in 0..horizon {
        let mut any_running = false;
        let chunk_step = t % NOISE_CHUNK;
        for (b, block) in group.chunks_mut(L::WIDTH).enumerate() {
            let running = lanes.running[b * candidates..(b + 1) * candidates]
                .iter()
                .fold(L::Mask::splat(false), |any, &m| any | m);
            if !running.any() {
                continue;
            }
            any_running = true;
            if chunk_step == 0 {
                let steps = t..(t + NOISE_CHUNK).min(horizon);
                let env_chunk = &mut lanes.env_noise[b * NOISE_CHUNK * env_draws..];
                let policy_chunk = &mut lanes.policy_noise[b * NOISE_CHUNK * policy_draws..];
                transpose_noise(block, running, steps, env_chunk, policy_chunk);
            }
            let step = b * NOISE_CHUNK + chunk_step;
            let noise = NoiseAt {
                env: step * env_draws..(step + 1) * env_draws,
                policy: step * policy_draws..(step + 1) * policy_draws,
            };
            for (c, theta) in thetas.chunks_exact(task.dim()).enumerate() {
                step_slot(sim, task, theta, b * candidates + c, weight, &noise, lanes);
            }
        }
        weight *= discount;
        if !any_running {
            break;
        }
    }
    finish_group(sim, group.len(), lanes, payoffs)
}

/// Every candidate's lanes of each block of `group` set to the block's reset states;
/// a last, short block's spare lanes to its first scenario's, masked from the start.
#[inline(always)]
fn reset_group<S: LaneSimulator, L: Lane>(
    sim: &S,
    group: &[ScenarioNoise],
    lanes: &mut LaneWorkspace<L>,
) {
    let (candidates, state_dim) = (lanes.candidates, sim.state_dim());
    for (b, block) in group.chunks(L::WIDTH).enumerate() {
        for i in 0..L::WIDTH {
            let source = if i < block.len() { i } else { 0 };
            sim.reset(block[source].reset(), &mut lanes.reset_state);
            for slot in b * candidates..(b + 1) * candidates {
                let state = &mut lanes.state[slot * state_dim..(slot + 1) * state_dim];
                gather(state, i, &lanes.reset_state);
            }
        }
        for slot in b * candidates..(b + 1) * candidates {
            lanes.running[slot] = L::Mask::from_fn(|i| i < block.len());
            lanes.total[slot] = L::splat(0.0);
            lanes.taken[slot] = L::splat(0.0);
        }
    }
}

/// Where a block's noise of the current step lies in the workspace's chunks.
struct NoiseAt {
    env: Range<usize>,
    policy: Range<usize>,
}

/// One step of rollout `slot` (candidate `theta`), its reward weighted by `weight`;
/// nothing if all its lanes have ended.
#[inline(always)]
fn step_slot<S: LaneSimulator, L: Lane>(
    sim: &S,
    task: &Task,
    theta: &[f64],
    slot: usize,
    weight: f64,
    noise: &NoiseAt,
    lanes: &mut LaneWorkspace<L>,
) {
    let running = lanes.running[slot];
    if !running.any() {
        return;
    }
    let state_dim = sim.state_dim();
    let state = &mut lanes.state[slot * state_dim..(slot + 1) * state_dim];
    sim.observe_lanes(state, &mut lanes.observation);
    task.policy().act(
        theta,
        &lanes.observation,
        &lanes.policy_noise[noise.policy.clone()],
        &mut lanes.outputs,
        &mut lanes.action,
    );
    let transition = sim.step_observed(
        state,
        &lanes.observation,
        &lanes.action,
        &lanes.env_noise[noise.env.clone()],
    );
    // Adding zero leaves a total as it is (a sum from +0 is never −0), so an ended
    // lane keeps its total without a masked store.
    let zero = L::splat(0.0);
    let reward = L::select(running, L::splat(weight) * transition.reward, zero);
    lanes.total[slot] = lanes.total[slot] + reward;
    lanes.taken[slot] = lanes.taken[slot] + L::select(running, L::splat(1.0), zero);
    lanes.running[slot] = running & !transition.terminated;
}

/// The payoffs of a group of `scenarios` into `payoffs`, and the steps its rollouts
/// took (the spare lanes of a short block not counted).
#[inline(always)]
fn finish_group<S: LaneSimulator, L: Lane>(
    sim: &S,
    scenarios: usize,
    lanes: &LaneWorkspace<L>,
    payoffs: &mut [L],
) -> u64 {
    let candidates = lanes.candidates;
    let slots = scenarios.div_ceil(L::WIDTH) * candidates;
    let mut steps = 0;
    for (slot, payoff) in payoffs[..slots].iter_mut().enumerate() {
        let (total, taken) = (lanes.total[slot], lanes.taken[slot]);
        *payoff = match sim.payoff() {
            Payoff::Total => total,
            Payoff::Average => total / taken,
        };
        let n = scenarios - (slot / candidates) * L::WIDTH;
        steps += (0..n.min(L::WIDTH))
            .map(|i| taken.get(i) as u64)
            .sum::<u64>();
    }
    steps
}
