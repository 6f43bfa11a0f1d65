//! Scenarios: the random numbers of PEGASUS, fixed in advance.
//!
//! Scenario `i` of a [`ScenarioSet`] owns two ChaCha8 streams keyed by the set's seed,
//! one for the environment and one for the policy's own action noise. Its numbers
//! depend only on (seed, split, i, channel, position), never on which process draws
//! them or in which order scenarios are visited, so any worker can regenerate any
//! scenario and a slice `[a, b)` is all it needs to be told.
//!
//! # Draw order (stable: changing it changes every objective value)
//!
//! Every draw consumes exactly one `u64` of its stream, `x`:
//! - a uniform is `(x >> 11) · 2⁻⁵³`, in `[0, 1)`;
//! - a standard normal is `Φ⁻¹(((x >> 11) + ½) · 2⁻⁵³)`, with `Φ⁻¹` from AS 241.
//!
//! On the environment channel the first `R` numbers are the reset draws (uniforms,
//! then normals), and step `t` uses numbers `R + t·P .. R + (t+1)·P` (its `P` uniforms
//! first, then its normals). The policy channel has no reset draws; step `t` uses
//! numbers `t·Q .. (t+1)·Q`. Number `k` of a stream is ChaCha8 words `2k` and
//! `2k + 1` ([`crate::chacha`], which draws the blocks of many streams together).
//!
//! Stream ids: bit 63 is the split (0 training, 1 held-out), bit 62 the channel
//! (0 environment, 1 policy), bits 0–61 the scenario index. Training and held-out
//! scenarios of one seed are therefore disjoint by construction.

use std::fmt;
use std::ops::Range;

use serde::{Deserialize, Serialize};

use pegasus_lanes::{Isa, Lane, LaneKernel};

use crate::chacha::{Blocks, Stream};
use crate::normal::{quantile, standard_normal_quantile};

/// Which family of scenarios a set belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// The scenarios an optimizer sees.
    Training,
    /// Scenarios kept apart to measure how much the optimum overfits the training set.
    Heldout,
}

impl Split {
    /// The held-out split when `heldout`, else the training one (`eval --heldout`).
    pub fn heldout_if(heldout: bool) -> Split {
        if heldout {
            Split::Heldout
        } else {
            Split::Training
        }
    }
}

/// Whose numbers a stream holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Disturbances and the initial state, consumed by the simulator.
    Environment,
    /// Action noise of a stochastic policy.
    Policy,
}

/// How many numbers of each kind one reset or one step consumes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Draws {
    /// Uniforms on `[0, 1)`, drawn first.
    pub uniforms: usize,
    /// Standard normals, drawn after the uniforms.
    pub normals: usize,
}

impl Draws {
    /// No draws at all.
    pub const NONE: Draws = Draws {
        uniforms: 0,
        normals: 0,
    };

    /// `n` uniforms.
    pub const fn uniforms(n: usize) -> Draws {
        Draws {
            uniforms: n,
            normals: 0,
        }
    }

    /// `n` standard normals.
    pub const fn normals(n: usize) -> Draws {
        Draws {
            uniforms: 0,
            normals: n,
        }
    }

    /// Numbers consumed in all.
    pub const fn total(self) -> usize {
        self.uniforms + self.normals
    }

    /// The draws that make every disturbance zero: normals at 0, uniforms at ½ (the
    /// centre of a symmetric interval). Used for the noiseless transition.
    pub fn neutral(self) -> Vec<f64> {
        let mut values = vec![0.5; self.uniforms];
        values.resize(self.total(), 0.0);
        values
    }
}

/// What one scenario's noise holds: the draws of a reset, of a step on each channel,
/// and the steps. Two tasks with the same shape draw the same numbers.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NoiseShape {
    /// The simulator's reset draws.
    pub reset: Draws,
    /// The simulator's draws per step.
    pub env_step: Draws,
    /// The policy's draws per step.
    pub policy_step: Draws,
    /// Steps at most.
    pub horizon: usize,
}

impl NoiseShape {
    /// [`ScenarioNoise::footprint`] of this shape.
    pub fn footprint(self) -> usize {
        ScenarioNoise::footprint(self.reset, self.env_step, self.policy_step, self.horizon)
    }
}

/// `count` scenarios from one seed, in one split.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ScenarioSet {
    /// Keys every stream of the set.
    pub seed: u64,
    /// Training or held-out.
    pub split: Split,
    /// How many scenarios; they are numbered `0..count`.
    pub count: usize,
}

impl fmt::Display for ScenarioSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let split = match self.split {
            Split::Training => "training",
            Split::Heldout => "held-out",
        };
        let noun = if self.count == 1 {
            "scenario"
        } else {
            "scenarios"
        };
        write!(f, "{} {split} {noun} of seed {}", self.count, self.seed)
    }
}

/// Numbers per tape drawn before they are converted: 8 KiB, so the raw words are
/// still in L1 when they become `f64`s.
const CHUNK_NUMBERS: usize = 1024;

/// Steps a tape's first buffer holds (fewer at a shorter horizon).
const FIRST_STEPS: usize = 128;

const TWO_POW_MINUS_53: f64 = 1.0 / (1u64 << 53) as f64;

/// A uniform on `[0, 1)` from one stream number.
#[inline(always)]
fn uniform(x: u64) -> f64 {
    (x >> 11) as f64 * TWO_POW_MINUS_53
}

/// The probability a stream number's normal is the quantile of.
#[inline(always)]
fn normal_argument(x: u64) -> f64 {
    ((x >> 11) as f64 + 0.5) * TWO_POW_MINUS_53
}

/// A standard normal from one stream number, by inversion.
#[inline(always)]
fn normal(x: u64) -> f64 {
    standard_normal_quantile(normal_argument(x))
}

/// Replaces each probability of a slice by its normal quantile, a lane of them at a
/// time: the same bits as [`normal`] one by one.
struct QuantilesInPlace<'a>(&'a mut [f64]);

impl LaneKernel for QuantilesInPlace<'_> {
    type Output = ();
    #[inline(always)]
    fn run<L: Lane>(self) {
        let mut chunks = self.0.chunks_exact_mut(L::WIDTH);
        for chunk in &mut chunks {
            let z = quantile(L::from_fn(|i| chunk[i]));
            for (i, v) in chunk.iter_mut().enumerate() {
                *v = z.get(i);
            }
        }
        for v in chunks.into_remainder() {
            *v = standard_normal_quantile(*v);
        }
    }
}

impl ScenarioSet {
    /// The training scenarios of `seed`.
    pub fn training(seed: u64, count: usize) -> ScenarioSet {
        ScenarioSet {
            seed,
            split: Split::Training,
            count,
        }
    }

    /// The held-out scenarios of `seed`, disjoint from its training scenarios.
    pub fn heldout(seed: u64, count: usize) -> ScenarioSet {
        ScenarioSet {
            seed,
            split: Split::Heldout,
            count,
        }
    }

    /// One stream, positioned at its first number.
    fn stream(&self, index: usize, channel: Channel) -> Stream {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&self.seed.to_le_bytes());
        key[8..].copy_from_slice(b"pegasus-scenario-stream!");
        let split_bit = match self.split {
            Split::Training => 0,
            Split::Heldout => 1u64 << 63,
        };
        let channel_bit = match channel {
            Channel::Environment => 0,
            Channel::Policy => 1u64 << 62,
        };
        debug_assert!((index as u64) < 1 << 62, "scenario index out of range");
        Stream::new(&key, split_bit | channel_bit | index as u64)
    }

    /// The seed of scenario `index` for a simulator with a generator of its own (a
    /// gymnasium environment's `reset(seed=…)`): number 0 of its environment stream,
    /// as the raw `u64`. All of the episode's randomness then comes from that seed.
    pub fn reset_seed(&self, index: usize) -> u64 {
        self.stream(index, Channel::Environment).next_u64()
    }

    /// Number `k` of a stream by random access, as a uniform or normal draw. This is
    /// the definition the sequential [`NoiseTape`] must agree with.
    pub fn draw_at(&self, index: usize, channel: Channel, k: u64, is_normal: bool) -> f64 {
        let x = self.stream(index, channel).at(k).next_u64();
        if is_normal { normal(x) } else { uniform(x) }
    }

    /// The noise of scenario `index` for a simulator with the given reset and step
    /// draws and a policy with `policy_step` draws per step, over at most `horizon`
    /// steps. Steps are generated lazily, as rollouts reach them.
    pub fn noise(
        &self,
        index: usize,
        reset: Draws,
        env_step: Draws,
        policy_step: Draws,
        horizon: usize,
    ) -> ScenarioNoise {
        let shape = NoiseShape {
            reset,
            env_step,
            policy_step,
            horizon,
        };
        let mut noises = Vec::with_capacity(1);
        self.noises(&[index], shape, &mut noises);
        noises.remove(0)
    }

    /// [`ScenarioSet::noise`] of each of `indices`, in order, onto `into`: their reset
    /// draws' blocks computed together, [`LANES`](crate::chacha::LANES) streams a pass.
    pub fn noises(&self, indices: &[usize], shape: NoiseShape, into: &mut Vec<ScenarioNoise>) {
        let NoiseShape {
            reset,
            env_step,
            policy_step,
            horizon,
        } = shape;
        let mut streams: Vec<Stream> = (indices.iter())
            .map(|&index| self.stream(index, Channel::Environment))
            .collect();
        let width = reset.total();
        let mut numbers = vec![0; indices.len() * width];
        let mut requests: Vec<(&mut Stream, &mut [u64])> = Vec::with_capacity(indices.len());
        let mut rest = numbers.as_mut_slice();
        for stream in streams.iter_mut() {
            let (out, after) = rest.split_at_mut(width);
            requests.push((stream, out));
            rest = after;
        }
        Blocks::new(Isa::preferred()).draw(&mut requests);
        for (k, (&index, env_stream)) in indices.iter().zip(streams).enumerate() {
            let numbers = &numbers[k * width..(k + 1) * width];
            let mut reset_values = Vec::with_capacity(reset.total());
            reset_values.extend(numbers[..reset.uniforms].iter().map(|&x| uniform(x)));
            reset_values.extend(numbers[reset.uniforms..].iter().map(|&x| normal(x)));
            into.push(ScenarioNoise {
                reset_draws: reset,
                reset: reset_values,
                env: NoiseTape::new(env_stream, env_step, horizon),
                policy: NoiseTape::new(self.stream(index, Channel::Policy), policy_step, horizon),
            });
        }
    }
}

/// The most scenarios a set may hold: every index is then an exact f64, as the
/// reduction's partial results carry them.
pub const MAX_SCENARIOS: usize = 1 << 53;

/// `count` scenarios cut into `parts` contiguous slices whose sizes differ by at most
/// one; the slices of backends and workers. Empty slices are left out.
pub fn slices(count: usize, parts: usize) -> Vec<Range<usize>> {
    let parts = parts.max(1);
    (0..parts)
        .map(|p| p * count / parts..(p + 1) * count / parts)
        .filter(|r| !r.is_empty())
        .collect()
}

/// One stream's per-step numbers, generated in order and kept, so that all the
/// candidates of a batch (and, within the memory budget, all later batches) replay
/// the same numbers without drawing them again.
#[derive(Clone, Debug)]
pub struct NoiseTape {
    stream: Stream,
    per_step: Draws,
    horizon: usize,
    steps_filled: usize,
    values: Vec<f64>,
}

impl NoiseTape {
    fn new(stream: Stream, per_step: Draws, horizon: usize) -> NoiseTape {
        NoiseTape {
            stream,
            per_step,
            horizon,
            steps_filled: if per_step.total() == 0 { horizon } else { 0 },
            values: Vec::new(),
        }
    }

    /// The numbers of step `t` (`t` below the horizon).
    #[inline(always)]
    pub fn step(&mut self, t: usize) -> &[f64] {
        if self.lacks(t) {
            // Ahead, geometrically: one rollout alone draws its tape in few passes.
            let through = (t + 1).max(2 * self.steps_filled).max(16).min(self.horizon) - 1;
            NoiseTape::fill_together(&mut [(self, through)]);
        }
        let width = self.per_step.total();
        &self.values[t * width..(t + 1) * width]
    }

    /// The numbers of `steps`, one step after another; they must have been generated.
    #[inline(always)]
    pub fn steps(&self, steps: Range<usize>) -> &[f64] {
        let width = self.per_step.total();
        &self.values[steps.start * width..steps.end * width]
    }

    /// Whether step `t` is still to be generated.
    #[inline(always)]
    fn lacks(&self, t: usize) -> bool {
        t >= self.steps_filled
    }

    /// Generates, for each tape `(tape, t)` that lacks it, its steps up to and
    /// including `t`, and no more: a lane kernel asks for a chunk of steps at a time,
    /// so an episode that ends early leaves at most a chunk undrawn. The buffer grows
    /// geometrically, so a long rollout costs few reallocations, but never past the
    /// horizon. The ChaCha blocks of all the tapes are drawn together.
    #[cold]
    fn fill_together(tapes: &mut [(&mut NoiseTape, usize)]) {
        let blocks = Blocks::new(Isa::preferred());
        // Rounds of a cache-sized piece per tape, its numbers drawn straight into the
        // tape's buffer as raw bits, then turned into draws where they lie.
        let mut drawn: Vec<(usize, usize)> = Vec::with_capacity(tapes.len());
        loop {
            drawn.clear();
            let mut requests: Vec<(&mut Stream, &mut [f64])> = Vec::with_capacity(tapes.len());
            for (k, (tape, t)) in tapes.iter_mut().enumerate() {
                let t = *t;
                if !tape.lacks(t) {
                    continue;
                }
                assert!(
                    t < tape.horizon,
                    "step {t} is past the horizon {}",
                    tape.horizon
                );
                let width = tape.per_step.total();
                let steps = (t + 1 - tape.steps_filled).min(CHUNK_NUMBERS.div_ceil(width));
                let most = tape.horizon * width;
                let NoiseTape { stream, values, .. } = &mut **tape;
                let start = values.len();
                let needed = start + steps * width;
                if needed > values.capacity() {
                    // Exact: the tape's capacity never exceeds the horizon's numbers,
                    // which is what the noise budget counts. A first buffer of a few
                    // chunks spares an early-ending episode any reallocation.
                    let grown = (needed.max(2 * values.capacity())).max(FIRST_STEPS * width);
                    values.reserve_exact(grown.min(most) - start);
                }
                values.resize(needed, 0.0);
                drawn.push((k, start));
                requests.push((stream, &mut values[start..]));
            }
            if requests.is_empty() {
                return;
            }
            blocks.draw_as(&mut requests, f64::from_bits);
            drop(requests);
            for &(k, start) in &drawn {
                let tape = &mut tapes[k].0;
                tape.make_draws(start);
                tape.steps_filled = tape.values.len() / tape.per_step.total();
            }
        }
    }

    /// The raw numbers from `start` on (whole steps, as bits) made into their draws:
    /// uniforms, and normals by inversion.
    fn make_draws(&mut self, start: usize) {
        let Draws { uniforms, normals } = self.per_step;
        let fresh = &mut self.values[start..];
        if normals == 0 {
            fresh.iter_mut().for_each(|v| *v = uniform(v.to_bits()));
            return;
        }
        if uniforms == 0 {
            fresh
                .iter_mut()
                .for_each(|v| *v = normal_argument(v.to_bits()));
            pegasus_lanes::dispatch(Isa::preferred(), QuantilesInPlace(fresh));
            return;
        }
        // Mixed steps: the normals' quantiles in lanes, from their positions of each step.
        let width = uniforms + normals;
        let mut arguments: Vec<f64> = Vec::with_capacity(fresh.len() / width * normals);
        for step in fresh.chunks_exact_mut(width) {
            step[..uniforms]
                .iter_mut()
                .for_each(|v| *v = uniform(v.to_bits()));
            arguments.extend(
                step[uniforms..]
                    .iter()
                    .map(|v| normal_argument(v.to_bits())),
            );
        }
        pegasus_lanes::dispatch(Isa::preferred(), QuantilesInPlace(&mut arguments));
        for (step, z) in fresh
            .chunks_exact_mut(width)
            .zip(arguments.chunks_exact(normals))
        {
            step[uniforms..].copy_from_slice(z);
        }
    }

    /// Bytes held by the generated numbers.
    pub fn bytes(&self) -> usize {
        self.values.capacity() * size_of::<f64>()
    }
}

/// Everything random about one scenario: the reset draws and the two step tapes.
#[derive(Clone, Debug)]
pub struct ScenarioNoise {
    reset_draws: Draws,
    reset: Vec<f64>,
    env: NoiseTape,
    policy: NoiseTape,
}

impl ScenarioNoise {
    /// The simulator's reset draws.
    pub fn reset(&self) -> &[f64] {
        &self.reset
    }

    /// What it holds: its draws per reset and step, and its horizon.
    pub fn shape(&self) -> NoiseShape {
        NoiseShape {
            reset: self.reset_draws,
            env_step: self.env.per_step,
            policy_step: self.policy.per_step,
            horizon: self.env.horizon,
        }
    }

    /// Both tapes, for one step of a rollout: `(environment, policy)`.
    #[inline(always)]
    pub fn tapes(&mut self) -> (&mut NoiseTape, &mut NoiseTape) {
        (&mut self.env, &mut self.policy)
    }

    /// Whether either tape is still to generate step `t`.
    #[inline(always)]
    pub fn lacks(&self, t: usize) -> bool {
        self.env.lacks(t) || self.policy.lacks(t)
    }

    /// Generates, for each `(noise, t)`, step `t` of both tapes, drawing all their
    /// blocks together: scenarios whose rollouts have reached different steps.
    pub fn fill_each(through: &mut [(&mut ScenarioNoise, usize)]) {
        let mut tapes: Vec<(&mut NoiseTape, usize)> = Vec::with_capacity(2 * through.len());
        for (noise, t) in through.iter_mut() {
            tapes.push((&mut noise.env, *t));
            tapes.push((&mut noise.policy, *t));
        }
        NoiseTape::fill_together(&mut tapes);
    }

    /// Bytes held by this scenario's numbers.
    pub fn bytes(&self) -> usize {
        self.reset.capacity() * size_of::<f64>() + self.env.bytes() + self.policy.bytes()
    }

    /// The most memory one kept scenario can take, as glibc's malloc holds it: the
    /// box of its struct (with its two generators), and its three buffers of numbers
    /// at their longest, each allocation rounded up as the allocator rounds it. What a
    /// noise budget must count (the numbers alone undercount a short horizon
    /// twentyfold).
    pub fn footprint(reset: Draws, env_step: Draws, policy_step: Draws, horizon: usize) -> usize {
        let numbers = |n: usize| allocation(n.saturating_mul(size_of::<f64>()));
        allocation(size_of::<ScenarioNoise>())
            .saturating_add(numbers(reset.total()))
            .saturating_add(numbers(horizon.saturating_mul(env_step.total())))
            .saturating_add(numbers(horizon.saturating_mul(policy_step.total())))
    }
}

/// The bytes glibc's malloc takes for a request of `n`: a chunk of `n` and its 8-byte
/// header rounded up to 16, at least 32; a chunk of 128 KiB or more is mapped on its
/// own, in whole pages with 8 bytes more.
fn allocation(n: usize) -> usize {
    const MMAP_THRESHOLD: usize = 128 * 1024;
    const PAGE: usize = 4096;
    if n == 0 {
        return 0;
    }
    let chunk = n.saturating_add(8 + 15) & !15;
    if chunk >= MMAP_THRESHOLD {
        chunk
            .saturating_add(8)
            .checked_next_multiple_of(PAGE)
            .unwrap_or(usize::MAX)
    } else {
        chunk.max(32)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const RESET: Draws = Draws {
        uniforms: 3,
        normals: 1,
    };
    const STEP: Draws = Draws {
        uniforms: 1,
        normals: 2,
    };

    /// The noise budget counts what a kept scenario really holds: its struct with the
    /// generators, and its numbers up to the horizon (the numbers alone undercounted).
    #[test]
    fn a_kept_scenario_fits_its_footprint() {
        let set = ScenarioSet::training(3, 10);
        for horizon in [1, 7, 200] {
            let mut noise = set.noise(4, RESET, STEP, STEP, horizon);
            for t in 0..horizon {
                let (env, policy) = noise.tapes();
                env.step(t);
                policy.step(t);
            }
            let held = size_of::<ScenarioNoise>() + noise.bytes();
            let counted = ScenarioNoise::footprint(RESET, STEP, STEP, horizon);
            assert!(
                held <= counted,
                "horizon {horizon}: holds {held}, counted {counted}"
            );
            assert!(
                held > size_of::<ScenarioNoise>(),
                "horizon {horizon}: a kept scenario holds numbers besides its struct"
            );
        }
    }

    #[test]
    fn the_tape_agrees_with_random_access() {
        let set = ScenarioSet::training(7, 100);
        for index in [0, 1, 99] {
            let mut noise = set.noise(index, RESET, STEP, Draws::uniforms(1), 300);
            for (k, &value) in noise.reset().to_vec().iter().enumerate() {
                let expected = set.draw_at(index, Channel::Environment, k as u64, k >= 3);
                assert_eq!(value.to_bits(), expected.to_bits());
            }
            // Visit steps out of order: later ones first, then earlier ones.
            for t in [250, 3, 0, 299, 64, 65] {
                let (env, policy) = noise.tapes();
                let env_step = env.step(t).to_vec();
                for (j, &value) in env_step.iter().enumerate() {
                    let k = (RESET.total() + t * STEP.total() + j) as u64;
                    let expected = set.draw_at(index, Channel::Environment, k, j >= 1);
                    assert_eq!(value.to_bits(), expected.to_bits(), "step {t} draw {j}");
                }
                let expected = set.draw_at(index, Channel::Policy, t as u64, false);
                assert_eq!(policy.step(t)[0].to_bits(), expected.to_bits());
            }
        }
    }

    #[test]
    fn scenarios_splits_and_seeds_are_distinct_streams() {
        let first = |set: ScenarioSet, index| set.draw_at(index, Channel::Environment, 0, false);
        let training = ScenarioSet::training(1, 10);
        assert_ne!(first(training, 0), first(training, 1));
        assert_ne!(first(training, 0), first(ScenarioSet::heldout(1, 10), 0));
        assert_ne!(first(training, 0), first(ScenarioSet::training(2, 10), 0));
        assert_ne!(
            training.draw_at(0, Channel::Environment, 0, false),
            training.draw_at(0, Channel::Policy, 0, false)
        );
    }

    #[test]
    fn the_set_size_does_not_change_a_scenario() {
        let a = ScenarioSet::training(5, 10).draw_at(3, Channel::Environment, 17, true);
        let b = ScenarioSet::training(5, 10_000).draw_at(3, Channel::Environment, 17, true);
        assert_eq!(a.to_bits(), b.to_bits());
    }

    #[test]
    fn draws_have_the_right_distributions() {
        let set = ScenarioSet::training(11, 1);
        let n = 200_000;
        let mut noise = set.noise(0, Draws::NONE, STEP, Draws::NONE, n);
        let (mut sum_u, mut sum_z, mut sum_z2, mut sum_z4) = (0.0, 0.0, 0.0, 0.0);
        for t in 0..n {
            let (env, _) = noise.tapes();
            let step = env.step(t);
            assert!((0.0..1.0).contains(&step[0]));
            sum_u += step[0];
            for &z in &step[1..] {
                sum_z += z;
                sum_z2 += z * z;
                sum_z4 += z * z * z * z;
            }
        }
        let normals = (2 * n) as f64;
        // Means and moments within about four standard errors.
        assert!((sum_u / n as f64 - 0.5).abs() < 4.0 * (1.0 / 12.0 / n as f64).sqrt());
        assert!((sum_z / normals).abs() < 4.0 / normals.sqrt());
        assert!((sum_z2 / normals - 1.0).abs() < 4.0 * (2.0 / normals).sqrt());
        assert!((sum_z4 / normals - 3.0).abs() < 4.0 * (96.0 / normals).sqrt());
    }

    #[test]
    fn slices_cover_the_set_in_order() {
        assert_eq!(slices(10, 3), vec![0..3, 3..6, 6..10]);
        assert_eq!(slices(2, 4), vec![0..1, 1..2]);
        assert_eq!(slices(5, 1), vec![0..5]);
    }

    #[test]
    fn neutral_draws_centre_uniforms_and_zero_normals() {
        assert_eq!(STEP.neutral(), vec![0.5, 0.0, 0.0]);
    }
}
