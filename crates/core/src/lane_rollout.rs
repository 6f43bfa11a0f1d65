//! The payoff kernel over lanes: `L` scenarios of one candidate stepped together.
//!
//! A block of `L` consecutive scenarios is reset one by one into structure-of-arrays
//! lanes, then observed, acted on and stepped together until every episode has
//! ended. An ended episode's lane is masked: it keeps computing, but nothing it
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

        let bytes = task.noise_bytes_per_scenario();
        let mut lanes = LaneWorkspace::<L>::new(sim, task.policy());
        let mut block: Vec<ScenarioNoise> = Vec::with_capacity(L::WIDTH);
        let mut steps = 0u64;
        let mut start = range.start;
        while start < range.end {
            let end = (start + L::WIDTH).min(range.end);
            block.clear();
            for j in start..end {
                let kept = cache.hold(scenarios, j, bytes).and_then(Option::take);
                block.push(kept.unwrap_or_else(|| task.noise(sim, scenarios, j)));
            }
            for (c, theta) in thetas.chunks_exact(dim).enumerate() {
                let (payoffs, block_steps) = run_block(sim, task, theta, &mut block, &mut lanes);
                let first = c * len + (start - range.start);
                for (i, slot) in out[first..first + block.len()].iter_mut().enumerate() {
                    *slot = payoffs.get(i);
                }
                steps += block_steps;
            }
            for (j, noise) in (start..end).zip(block.drain(..)) {
                if let Some(slot) = cache.hold(scenarios, j, bytes) {
                    *slot = Some(noise);
                }
                after_scenario();
            }
            start = end;
        }
        steps
    }
}

/// Buffers for one lane of rollouts, structure of arrays.
struct LaneWorkspace<L> {
    state: Vec<L>,
    observation: Vec<L>,
    outputs: Vec<L>,
    action: Vec<L>,
    env_noise: Vec<L>,
    policy_noise: Vec<L>,
    reset_state: Vec<f64>,
}

impl<L: Lane> LaneWorkspace<L> {
    /// Inlined into the kernel, so its one lane operation is compiled for the kernel's
    /// instruction set (an out-of-line intrinsic is a call per operation).
    #[inline(always)]
    fn new<S: Simulator>(sim: &S, policy: &PolicyClass) -> LaneWorkspace<L> {
        let zero = L::splat(0.0);
        let zeros = |n: usize| vec![zero; n];
        LaneWorkspace {
            state: zeros(sim.state_dim()),
            observation: zeros(sim.observation_dim()),
            outputs: zeros(policy.scratch_len()),
            action: zeros(sim.action_space().dim()),
            env_noise: zeros(sim.step_draws().total()),
            policy_noise: zeros(policy.step_draws().total()),
            reset_state: vec![0.0; sim.state_dim()],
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

/// θ's episodes on the scenarios of `block` (at most `L`), as [`rollout`] runs each:
/// their payoffs (lane `i` for `block[i]`) and the steps simulated.
///
/// [`rollout`]: crate::rollout
#[inline(always)]
fn run_block<S: LaneSimulator, L: Lane>(
    sim: &S,
    task: &Task,
    theta: &[f64],
    block: &mut [ScenarioNoise],
    lanes: &mut LaneWorkspace<L>,
) -> (L, u64) {
    let policy = task.policy();
    let Horizon {
        steps: horizon,
        discount,
    } = task.horizon();
    let n = block.len();
    for i in 0..L::WIDTH {
        let source = if i < n { i } else { 0 };
        sim.reset(block[source].reset(), &mut lanes.reset_state);
        gather(&mut lanes.state, i, &lanes.reset_state);
    }
    let mut running = L::Mask::from_fn(|i| i < n);
    let mut total = L::splat(0.0);
    let mut taken = L::splat(0.0);
    let mut weight = 1.0;
    let one = L::splat(1.0);
    for t in 0..horizon {
        sim.observe_lanes(&lanes.state, &mut lanes.observation);
        let mut stale = 0;
        for (i, noise) in block.iter().enumerate() {
            if running.get(i) && noise.lacks(t) {
                stale |= 1 << i;
            }
        }
        if stale != 0 {
            ScenarioNoise::fill_together(block, stale, t);
        }
        for (i, noise) in block.iter_mut().enumerate() {
            if running.get(i) {
                let (env, policy_tape) = noise.tapes();
                gather(&mut lanes.policy_noise, i, policy_tape.step(t));
                gather(&mut lanes.env_noise, i, env.step(t));
            }
        }
        policy.act(
            theta,
            &lanes.observation,
            &lanes.policy_noise,
            &mut lanes.outputs,
            &mut lanes.action,
        );
        let transition = sim.step_lanes(&mut lanes.state, &lanes.action, &lanes.env_noise);
        total = L::select(running, total + L::splat(weight) * transition.reward, total);
        taken = L::select(running, taken + one, taken);
        running = running & !transition.terminated;
        weight *= discount;
        if !running.any() {
            break;
        }
    }
    let payoffs = match sim.payoff() {
        Payoff::Total => total,
        Payoff::Average => total / taken,
    };
    let steps = (0..n).map(|i| taken.get(i) as u64).sum();
    (payoffs, steps)
}
