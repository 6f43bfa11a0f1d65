//! Helicopter hover: hold an XCell Tempest at the origin in gusty wind.
//!
//! Source: the RL-Competition 2008 helicopter hovering domain, whose model is Abbeel,
//! Ganapathi & Ng's XCell Tempest fit ("Learning vehicular dynamics, with application
//! to modeling helicopters", NeurIPS 2005); the task follows Ng et al., "Autonomous
//! inverted helicopter flight via reinforcement learning" (ISER 2004). Reference code:
//! RL-Library's Java port of the competition code, `HelicopterState.java`,
//! `Helicopter.java`, `HeliVector.java` and `Quaternion.java` in
//! `projects/environments/helicopter/src/org/rlcommunity/environments/helicopter/`
//! (read from the GitHub mirror `yimingpeng/rl-library`, HelicopterState.java as of
//! its 2008 commit 357f72f); line numbers below are of those files.
//!
//! | state     | meaning                                         | unit  |
//! |-----------|-------------------------------------------------|-------|
//! | `0..3`    | position `x, y, z`, world frame (north, east, down) | m |
//! | `3..6`    | velocity, world frame                           | m/s   |
//! | `6..9`    | angular rates `p, q, r`, body frame             | rad/s |
//! | `9..13`   | orientation quaternion `qx, qy, qz, qw`         |       |
//! | `13..19`  | the AR(1) disturbance `n₀ … n₅`                 |       |
//! | `19..21`  | this scenario's wind, north and east            | m/s   |
//! | `21`      | agent steps taken                               |       |
//!
//! Observation (12): body-frame velocity, position error (the target is the origin)
//! in the body frame, angular rates, `qx, qy, qz`, each clipped to its limit (5 m/s,
//! 20 m, 4·3.1415 rad/s, 1; HelicopterState.java:135-173). Actions (4): roll cyclic,
//! pitch cyclic, tail rotor, collective, each clipped to [−1, 1].
//!
//! Dynamics (HelicopterState.java:175-266): each agent step (10 Hz) first advances the
//! disturbance, then runs 10 explicit Euler substeps of 0.01 s, each in the reference's
//! order: the position moves by the old velocity; the velocity by the body acceleration
//! `[−0.18(u + wᵤ), −0.43(v + wᵥ) − 0.54, −0.49w − 42.15a₃] + [n₀, n₁, n₂]` (`u, v, w` the
//! velocity and `wᵤ, wᵥ` the wind in the body frame) turned to the world frame, plus
//! gravity 9.81 down; the orientation by `q ← q ⊗ quat(ω·dt)` with the old rates; the
//! rates by `ṗ = −12.78p + 33.04a₀ + n₃`, `q̇ = −10.12q − 33.32a₁ + n₄`,
//! `ṙ = −8.16r + 70.54a₂ + n₅`. The turn `quat(φ)` of a rotation vector `φ` is
//! `(sin(|φ|/2)·φ/|φ|, cos(|φ|/2))`, or `(φ/2, √(1 − |φ/2|²))` below 10⁻⁴ rad
//! (HeliVector.java:20-33). A vector turns to the world frame as `q ⊗ (v, 0) ⊗ q̄` and
//! to the body frame by `q̄` (HeliVector.java:35-41, Quaternion.java:38-43), multiplied
//! in that order. The quaternion is never renormalized, as in the reference.
//!
//! Crash (HelicopterState.java:252-264): after *every* substep, the flight has crashed
//! once a world-frame position `|x|, |y|, |z|` exceeds 20 m, a world-frame velocity
//! component 5 m/s, a rate 4·3.1415 rad/s, or `|qw|` falls below cos 15°. The step's
//! remaining substeps still run, as the reference's latched `env_terminal` lets them.
//!
//! Reward (Helicopter.java:97-108 and 144-169): the step counter `t` counts this step.
//! A step that crashed, or the 6000th, ends the episode with `−C·(6000 − t)`, so the
//! 6000th step pays 0; `C = 3·20² + 3·(4·3.1415)² + 3·5² + (1 − cos²15°) = 1748.78006`,
//! the worst reward of one step. Any other step pays, on the state after it,
//! `−(‖velocity‖² + ‖position‖² + ‖ω‖² + qx² + qy² + qz²)` (world frame), never positive.
//!
//! Differences that remain from the reference:
//! - `z` is tested: HelicopterState.java:253-254 test `|y|` twice and `|z|` never.
//! - A component that is not a number counts as a crash; the reference's comparisons
//!   are false for NaN (HelicopterState.java:252-261), so it would fly on.
//! - Rounding: the turn's vector part is rounded as `(sin(|φ|/2)·φᵢ)/|φ|` where
//!   HeliVector.java:27-29 computes `sin(|φ|/2)·(φᵢ/|φ|)`, and the reward adds the three
//!   squared norms where Helicopter.java:147-158 subtracts the twelve squares one by
//!   one. Both as the committed transcription, `helicopter_hover_2008.jsonl`, which this
//!   file replays bit for bit (worst error 0 in its 300 states, rewards and verdicts);
//!   the Java's order differs from it by at most 1.8·10⁻¹³ relative (on a quaternion
//!   component of 5·10⁻⁶) and 3.5·10⁻¹⁶ in the reward.
//! - Noise comes from the scenario, not from `java.util.Random`'s Box–Muller
//!   (HelicopterState.java:119-123, 188-190), and its weight is `0.2` where the
//!   reference's `1 − 0.8` is one ulp less.
//! - Wind: drawn per scenario, `U(±wind_max)` per axis; the reference takes it as two
//!   parameters in [−1, 1] times 5 m/s (Helicopter.java:65-82).
//! - The state carries the steps flown (state 21) but no terminal flag: a rollout
//!   stops at the first terminated step. Past 6000 steps a step still ends the
//!   episode, with reward 0 (the reference never gets there).
//!
//! Noise (drawn from the scenario):
//! - reset: 2 uniforms, the wind north and east, each `U(−wind_max, wind_max)` (5 m/s,
//!   as the 2008 competition), constant for the episode;
//! - step: 6 normals `εᵢ`, once per agent step `nᵢ ← 0.8nᵢ + 0.2·2.0·σᵢ·noise_scale·εᵢ`
//!   with `σ = (0.1941, 0.2975, 0.6058, 0.1508, 0.2492, 0.0734)`.

use std::f64::consts::PI;

use pegasus_core::{
    ActionSpace, Draws, InputError, LaneSimulator, LaneTransition, Simulator, Transition,
    validate_state_numbers,
};
use pegasus_lanes::{Lane, Mask, math};
use serde::Deserialize;

/// A linear policy (rows of weights on the 12 observations for each of the 4 actions,
/// then the 4 offsets) that hovers all 6000 steps: the trained policy the tests keep in
/// `tests/fixtures/policies/helicopter-hover.json`. Benchmarks use it so that episodes
/// run their full length.
#[rustfmt::skip]
pub const HOVERING_POLICY: [f64; 52] = [
    0.1562037795643587, -0.5367947116750337, -0.07482986614484832, 0.06476426377959164, -0.13771162786426824, -0.388773991764449, -0.014773224182463077, 0.01574767257427562, 0.20579449104800976, -1.3841451382689294, -0.3398854945027178, 1.8050478790326803,
    -0.5886719715824031, -0.09936887063059105, 0.7259579950721105, -0.38651261298220774, 0.041150524939774766, 0.4379932142477195, -0.6132950286070243, 0.9800881367794715, 0.23224453650103735, -0.053555132353130176, 0.20536399439167835, 0.048090994472930956,
    -0.21084997492674137, -0.2885736772688488, 0.10402037668276833, 0.09442100534539645, -0.15570719252533458, -0.7870220080172904, -0.4499441990829715, 0.042235073277766044, -0.2863520548494035, 0.10637008648064557, 0.2023348768138719, -0.04150853668832762,
    0.42322794100956423, 0.14598381986691034, 0.1509712747140382, -0.008760603872561041, -0.013630424819878972, 0.9996735922209816, -0.06664315205839144, -0.24322448790463763, -0.19217280832628136, -0.3338688053162534, -0.34850641222395845, 0.24649764254662987,
    0.04761427154409986, 0.001488374592282155, 0.001572561911252442, 0.23401631456545471,
];

/// Settable parameters (`--env-config`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HelicopterConfig {
    /// Largest wind speed per horizontal axis, m/s.
    pub wind_max: f64,
    /// Multiplies the disturbance's standard deviations (1: the competition's).
    pub noise_scale: f64,
}

impl Default for HelicopterConfig {
    fn default() -> Self {
        HelicopterConfig {
            wind_max: 5.0,
            noise_scale: 1.0,
        }
    }
}

/// The helicopter hover task.
#[derive(Clone, Debug)]
pub struct Helicopter {
    config: HelicopterConfig,
    /// [`min_qw`], computed once.
    min_qw: f64,
}

/// Agent steps in an episode; the last one ends it.
pub const EPISODE_STEPS: usize = 6000;
/// The worst reward of one step, charged for every step not flown after a crash:
/// `3·20² + 3·(4·3.1415)² + 3·5² + (1 − cos²15°)` as Helicopter.java:160-163 rounds it
/// (a unit test derives it).
pub const CRASH_STEP_PENALTY: f64 = 1748.7800552981078;

const SUBSTEPS: usize = 10;
const DT: f64 = 0.01; // s per substep
const GRAVITY: f64 = 9.81; // m/s²
const MAX_VELOCITY: f64 = 5.0; // m/s
const MAX_POSITION: f64 = 20.0; // m
#[allow(clippy::approx_constant)] // the original's own rounding of π
const MAX_ANGULAR_RATE: f64 = 4.0 * 3.1415; // rad/s
const MAX_QUATERNION: f64 = 1.0;
/// Below this rotation angle the turn is `(φ/2, √(1 − |φ/2|²))`, rad.
const SMALL_TURN: f64 = 1e-4;
const NOISE_STD: [f64; 6] = [0.1941, 0.2975, 0.6058, 0.1508, 0.2492, 0.0734];
const NOISE_MEMORY: f64 = 0.8;

/// The smallest `|qw|` that has not crashed: tilted (or yawed) by less than 30°.
fn min_qw() -> f64 {
    // As HelicopterState.java:62 rounds it (Java's cos is fdlibm's, as ours).
    math::cos(15.0 * PI / 180.0)
}

impl Helicopter {
    /// The task with the given wind and noise.
    pub fn new(config: HelicopterConfig) -> Result<Helicopter, crate::ConfigError> {
        crate::check_non_negative("wind_max", config.wind_max)?;
        crate::check_non_negative("noise_scale", config.noise_scale)?;
        Ok(Helicopter {
            config,
            min_qw: min_qw(),
        })
    }
}

/// A 3-vector of lanes.
#[derive(Clone, Copy, Debug)]
struct Vector<L> {
    x: L,
    y: L,
    z: L,
}

impl<L: Lane> Vector<L> {
    #[inline(always)]
    fn read(s: &[L]) -> Vector<L> {
        Vector {
            x: s[0],
            y: s[1],
            z: s[2],
        }
    }

    #[inline(always)]
    fn write(&self, s: &mut [L]) {
        s[0] = self.x;
        s[1] = self.y;
        s[2] = self.z;
    }

    #[inline(always)]
    fn scaled(&self, k: f64) -> Vector<L> {
        Vector {
            x: self.x * k,
            y: self.y * k,
            z: self.z * k,
        }
    }

    #[inline(always)]
    fn plus(&self, other: &Vector<L>) -> Vector<L> {
        Vector {
            x: self.x + other.x,
            y: self.y + other.y,
            z: self.z + other.z,
        }
    }

    /// `x² + y² + z²`, summed in that order (the fixture's bits depend on it).
    #[inline(always)]
    fn squared(&self) -> L {
        self.x * self.x + self.y * self.y + self.z * self.z
    }

    /// The lanes with a component beyond `limit` (or not a number).
    #[inline(always)]
    fn beyond(&self, limit: f64) -> L::Mask {
        outside(self.x, limit) | outside(self.y, limit) | outside(self.z, limit)
    }
}

/// The lanes where `v` is beyond `±limit` or not a number. (A function, not a
/// closure: kernel code must inline, and closures are inlined only when small.)
#[inline(always)]
fn outside<L: Lane>(v: L, limit: f64) -> L::Mask {
    !v.eq(v) | v.abs().gt(L::splat(limit))
}

/// A quaternion of lanes, `w + i·x + j·y + k·z`.
#[derive(Clone, Copy, Debug)]
struct Quaternion<L> {
    w: L,
    v: Vector<L>,
}

impl<L: Lane> Quaternion<L> {
    /// The Hamilton product `self ⊗ q`, with nalgebra's order of operations (the
    /// committed transcription was recorded through nalgebra).
    #[inline(always)]
    fn times(&self, q: &Quaternion<L>) -> Quaternion<L> {
        let (a, b) = (self, q);
        Quaternion {
            w: a.w * b.w - a.v.x * b.v.x - a.v.y * b.v.y - a.v.z * b.v.z,
            v: Vector {
                x: a.w * b.v.x + a.v.x * b.w + a.v.y * b.v.z - a.v.z * b.v.y,
                y: a.w * b.v.y - a.v.x * b.v.z + a.v.y * b.w + a.v.z * b.v.x,
                z: a.w * b.v.z + a.v.x * b.v.y - a.v.y * b.v.x + a.v.z * b.w,
            },
        }
    }

    #[inline(always)]
    fn conjugate(&self) -> Quaternion<L> {
        Quaternion {
            w: self.w,
            v: Vector {
                x: -self.v.x,
                y: -self.v.y,
                z: -self.v.z,
            },
        }
    }

    /// `v` turned by `self`: the vector part of `(q ⊗ (v, 0)) ⊗ q̄`, multiplied in the
    /// reference's order rather than through a rotation matrix, for its bits.
    #[inline(always)]
    fn rotate(&self, v: &Vector<L>) -> Vector<L> {
        let pure = Quaternion {
            w: L::splat(0.0),
            v: *v,
        };
        self.times(&pure).times(&self.conjugate()).v
    }

    /// `v` (world frame) expressed in the frame that `self` turns to: turned by `q̄`.
    #[inline(always)]
    fn in_frame(&self, v: &Vector<L>) -> Vector<L> {
        self.conjugate().rotate(v)
    }
}

/// The quaternion that turns by the rotation vector `phi` (axis times angle).
#[inline(always)]
fn turn<L: Lane>(phi: &Vector<L>) -> Quaternion<L> {
    let angle = phi.squared().sqrt();
    // Below SMALL_TURN, sin x ≈ x; this also keeps 0/0 out.
    let half = Vector {
        x: phi.x / 2.0,
        y: phi.y / 2.0,
        z: phi.z / 2.0,
    };
    let small_w = (L::splat(1.0) - half.squared()).sqrt();
    let (s, c) = math::sin_cos(angle / 2.0);
    let small = angle.lt(L::splat(SMALL_TURN));
    let pick = |near: L, far: L| L::select(small, near, far);
    Quaternion {
        w: pick(small_w, c),
        v: Vector {
            x: pick(half.x, s * phi.x / angle),
            y: pick(half.y, s * phi.y / angle),
            z: pick(half.z, s * phi.z / angle),
        },
    }
}

/// The state, unpacked.
struct Flight<L> {
    position: Vector<L>,
    velocity: Vector<L>,
    rates: Vector<L>,
    orientation: Quaternion<L>,
    disturbance: [L; 6],
    wind: Vector<L>,
    steps: L,
}

impl<L: Lane> Flight<L> {
    #[inline(always)]
    fn read(state: &[L]) -> Flight<L> {
        Flight {
            position: Vector::read(&state[0..3]),
            velocity: Vector::read(&state[3..6]),
            rates: Vector::read(&state[6..9]),
            orientation: Quaternion {
                w: state[12],
                v: Vector::read(&state[9..12]),
            },
            disturbance: [
                state[13], state[14], state[15], state[16], state[17], state[18],
            ],
            wind: Vector {
                x: state[19],
                y: state[20],
                z: L::splat(0.0),
            },
            steps: state[21],
        }
    }

    #[inline(always)]
    fn write(&self, state: &mut [L]) {
        self.position.write(&mut state[0..3]);
        self.velocity.write(&mut state[3..6]);
        self.rates.write(&mut state[6..9]);
        self.orientation.v.write(&mut state[9..12]);
        state[12] = self.orientation.w;
        state[13..19].copy_from_slice(&self.disturbance);
        state[19] = self.wind.x;
        state[20] = self.wind.y;
        state[21] = self.steps;
    }

    /// The observation before clipping: body velocity, body position error, rates,
    /// the quaternion's vector part.
    #[inline(always)]
    fn sensed(&self) -> [L; 12] {
        let velocity = self.orientation.in_frame(&self.velocity);
        let error = self.orientation.in_frame(&self.position);
        let q = &self.orientation.v;
        [
            velocity.x,
            velocity.y,
            velocity.z,
            error.x,
            error.y,
            error.z,
            self.rates.x,
            self.rates.y,
            self.rates.z,
            q.x,
            q.y,
            q.z,
        ]
    }

    /// The reference's crash test, on the world-frame state (with `z` for its second
    /// `y`), taken after every substep.
    #[inline(always)]
    fn crashed(&self, min_qw: f64) -> L::Mask {
        let w = self.orientation.w;
        self.position.beyond(MAX_POSITION)
            | self.velocity.beyond(MAX_VELOCITY)
            | self.rates.beyond(MAX_ANGULAR_RATE)
            | !w.eq(w)
            | w.abs().lt(L::splat(min_qw))
    }

    /// One Euler substep under the clipped action `a`, each part from the values the
    /// parts before it left, in the reference's order.
    #[inline(always)]
    fn substep(&mut self, a: &[L; 4]) {
        let n = &self.disturbance;
        self.position = self.position.plus(&self.velocity.scaled(DT));

        let body_velocity = self.orientation.in_frame(&self.velocity);
        let body_wind = self.orientation.in_frame(&self.wind);
        let body_acceleration = Vector {
            x: (body_velocity.x + body_wind.x) * -0.18 + n[0],
            y: (body_velocity.y + body_wind.y) * -0.43 - 0.54 + n[1],
            z: body_velocity.z * -0.49 - a[3] * 42.15 + n[2],
        };
        let acceleration = self.orientation.rotate(&body_acceleration);
        self.velocity.x = self.velocity.x + acceleration.x * DT;
        self.velocity.y = self.velocity.y + acceleration.y * DT;
        self.velocity.z = self.velocity.z + (acceleration.z + GRAVITY) * DT;

        self.orientation = self.orientation.times(&turn(&self.rates.scaled(DT)));

        let p = &self.rates;
        let angular_acceleration = Vector {
            x: p.x * -12.78 + a[0] * 33.04 + n[3],
            y: p.y * -10.12 - a[1] * 33.32 + n[4],
            z: p.z * -8.16 + a[2] * 70.54 + n[5],
        };
        self.rates = self.rates.plus(&angular_acceleration.scaled(DT));
    }
}

impl Simulator for Helicopter {
    fn id(&self) -> &'static str {
        "helicopter-hover"
    }

    fn state_dim(&self) -> usize {
        22
    }

    fn observation_dim(&self) -> usize {
        12
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-1.0; 4],
            high: vec![1.0; 4],
        }
    }

    fn default_horizon(&self) -> usize {
        EPISODE_STEPS
    }

    fn reset_draws(&self) -> Draws {
        Draws::uniforms(2)
    }

    fn step_draws(&self) -> Draws {
        Draws::normals(6)
    }

    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        state.fill(0.0);
        state[12] = 1.0; // qw: level
        let w = self.config.wind_max;
        state[19] = -w + 2.0 * w * noise[0];
        state[20] = -w + 2.0 * w * noise[1];
    }

    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        self.observe_lanes(state, observation);
    }

    fn validate_state(&self, state: &[f64]) -> Result<(), InputError> {
        validate_state_numbers(self, state)?;
        let norm = state[9..13].iter().map(|x| x * x).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > 1e-6 {
            return Err(InputError::Invariant {
                what: "the norm of the orientation quaternion (state 9..13)",
                value: norm,
                requirement: "1",
            });
        }
        let steps = state[21];
        if !(0.0..EPISODE_STEPS as f64).contains(&steps) || steps.fract() != 0.0 {
            // A count outside the episode pays a crash penalty no flight can earn.
            return Err(InputError::Invariant {
                what: "the steps flown (state 21)",
                value: steps,
                requirement: "a whole number in 0..6000",
            });
        }
        Ok(())
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        self.step_lanes(state, action, noise).into()
    }
}

impl crate::Configured for Helicopter {
    type Config = HelicopterConfig;

    fn from_config(config: HelicopterConfig) -> Result<Helicopter, crate::ConfigError> {
        Helicopter::new(config)
    }
}

impl LaneSimulator for Helicopter {
    #[inline(always)]
    fn observe_lanes<L: Lane>(&self, state: &[L], observation: &mut [L]) {
        let limits = [MAX_VELOCITY, MAX_POSITION, MAX_ANGULAR_RATE, MAX_QUATERNION];
        for (i, (o, x)) in observation
            .iter_mut()
            .zip(Flight::read(state).sensed())
            .enumerate()
        {
            let limit = limits[i / 3];
            *o = x.clamp(L::splat(-limit), L::splat(limit));
        }
    }

    #[inline(always)]
    fn step_lanes<L: Lane>(&self, state: &mut [L], action: &[L], noise: &[L]) -> LaneTransition<L> {
        let mut flight = Flight::read(state);
        let scale = self.config.noise_scale;
        for (i, n) in flight.disturbance.iter_mut().enumerate() {
            *n = *n * NOISE_MEMORY + noise[i] * (0.2 * 2.0 * NOISE_STD[i] * scale);
        }
        let (low, high) = (L::splat(-1.0), L::splat(1.0));
        let a = [
            action[0].clamp(low, high),
            action[1].clamp(low, high),
            action[2].clamp(low, high),
            action[3].clamp(low, high),
        ];
        let mut crashed = L::Mask::splat(false);
        for _ in 0..SUBSTEPS {
            flight.substep(&a);
            crashed = crashed | flight.crashed(self.min_qw);
        }
        flight.steps = flight.steps + 1.0;
        let steps_left = L::splat(EPISODE_STEPS as f64) - flight.steps;
        let zero = L::splat(0.0);
        let ended = crashed | steps_left.le(zero);
        let penalty = L::select(steps_left.gt(zero), steps_left, zero) * -CRASH_STEP_PENALTY;
        let q = &flight.orientation.v;
        let cost = flight.velocity.squared()
            + flight.position.squared()
            + flight.rates.squared()
            + q.x * q.x
            + q.y * q.y
            + q.z * q.z;
        flight.write(state);
        LaneTransition {
            reward: L::select(ended, penalty, -cost),
            terminated: ended,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_state() -> Vec<f64> {
        let mut state = vec![0.0; 22];
        state[12] = 1.0;
        state
    }

    /// The collective that cancels gravity: 42.15 a₃ = 9.81.
    const TRIM: [f64; 4] = [0.0, 0.0, 0.0, GRAVITY / 42.15];

    /// A level state yawed by `yaw` rad, moving at `velocity` (world frame).
    fn yawed(yaw: f64, velocity: [f64; 3]) -> Vec<f64> {
        let mut state = hover_state();
        state[3..6].copy_from_slice(&velocity);
        state[11] = (yaw / 2.0).sin();
        state[12] = (yaw / 2.0).cos();
        state
    }

    #[test]
    fn the_crash_penalty_is_the_worst_reward_of_one_step() {
        let worst = -3.0 * MAX_POSITION * MAX_POSITION
            + -3.0 * MAX_ANGULAR_RATE * MAX_ANGULAR_RATE
            + -3.0 * MAX_VELOCITY * MAX_VELOCITY
            - (1.0 - min_qw() * min_qw());
        assert_eq!(CRASH_STEP_PENALTY, -worst);
        assert_eq!(format!("{CRASH_STEP_PENALTY:.5}"), "1748.78006");
    }

    #[test]
    fn rewards_are_never_positive_and_hovering_is_nearly_free() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        let t = heli.step(&mut state, &TRIM, &[0.0; 6]);
        assert!(!t.terminated);
        assert!(t.reward <= 0.0 && t.reward > -0.01, "{}", t.reward);
        for _ in 0..20 {
            let t = heli.step(&mut state, &[0.3, -0.2, 0.1, 0.1], &[1.0; 6]);
            assert!(t.reward <= 0.0);
        }
    }

    #[test]
    fn a_crash_costs_the_worst_reward_for_every_step_not_flown_after_it() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        state[21] = 100.0; // 100 steps already flown; this is the 101st
        state[2] = 19.99; // almost at the limit, and falling with no collective
        state[5] = 4.0;
        let t = heli.step(&mut state, &[0.0; 4], &[0.0; 6]);
        assert!(t.terminated);
        assert_eq!(t.reward, -CRASH_STEP_PENALTY * (6000.0 - 101.0));
        assert_eq!(state[21], 101.0);

        // Tilted past 30° (|qw| < cos 15°): a crash at the very first step.
        let mut tilted = hover_state();
        let (s, c) = (0.3f64.sin(), 0.3f64.cos()); // a roll of 0.6 rad
        tilted[9..13].copy_from_slice(&[s, 0.0, 0.0, c]);
        let t = heli.step(&mut tilted, &TRIM, &[0.0; 6]);
        assert!(t.terminated);
        assert_eq!(t.reward, -CRASH_STEP_PENALTY * 5999.0);
    }

    #[test]
    fn the_6000th_step_ends_the_flight_and_pays_nothing() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        state[21] = 5998.0;
        let t = heli.step(&mut state, &TRIM, &[0.0; 6]);
        assert!(!t.terminated && t.reward < 0.0);
        let t = heli.step(&mut state, &TRIM, &[0.0; 6]);
        assert!(t.terminated);
        assert_eq!(t.reward, 0.0);
        assert_eq!(state[21], 6000.0);
    }

    #[test]
    fn the_limits_are_on_the_world_frame_state() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let yaw = 29f64.to_radians();
        // 5.3 m/s north: beyond the limit, though in the yawed body frame each
        // component is below it.
        let mut state = yawed(yaw, [5.3, 0.0, 0.0]);
        let body = Flight::read(&state).sensed();
        assert!(body[0].abs() < 5.0 && body[1].abs() < 5.0, "{body:?}");
        assert!(heli.step(&mut state, &TRIM, &[0.0; 6]).terminated);
        // (4.6, 2.6) m/s: within the limits, though its body-frame u is 5.3.
        let mut state = yawed(yaw, [4.6, 2.6, 0.0]);
        assert!(Flight::read(&state).sensed()[0] > 5.0);
        assert!(!heli.step(&mut state, &TRIM, &[0.0; 6]).terminated);
    }

    #[test]
    fn the_limits_are_tested_after_every_substep() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        // 5.05 m/s north: the first substep leaves it above 5, the drag brings it
        // below by the end of the step; a crash all the same.
        let mut state = yawed(0.0, [5.05, 0.0, 0.0]);
        assert!(heli.step(&mut state, &TRIM, &[0.0; 6]).terminated);
        assert!(state[3] < 5.0, "{}", state[3]);
    }

    #[test]
    fn the_z_limit_is_tested_unlike_the_original() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        state[2] = 20.5;
        assert!(heli.step(&mut state, &TRIM, &[0.0; 6]).terminated);
    }

    #[test]
    fn a_turn_is_a_unit_quaternion_on_both_sides_of_the_small_angle_branch() {
        for angle in [0.0, 0.5e-4, 2e-4, 0.3] {
            let angle: f64 = angle;
            let q = turn(&Vector {
                x: angle * 0.6,
                y: 0.0,
                z: angle * 0.8,
            });
            let norm = (q.w * q.w + q.v.squared()).sqrt();
            assert!((norm - 1.0).abs() < 1e-15, "{angle}: {q:?}");
            assert!((q.w - (angle / 2.0).cos()).abs() < 1e-12, "{angle}: {q:?}");
        }
    }

    #[test]
    fn a_state_needs_a_unit_quaternion() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        assert_eq!(heli.validate_state(&hover_state()), Ok(()));
        assert_eq!(
            heli.validate_state(&hover_state()[1..]),
            Err(InputError::WrongStateLength {
                env: "helicopter-hover",
                found: 21,
                expected: 22
            })
        );
        let mut state = hover_state();
        state[3] = f64::NAN;
        assert!(matches!(
            heli.validate_state(&state),
            Err(InputError::NonFinite {
                what: "state",
                index: 3,
                ..
            })
        ));
        let mut state = hover_state();
        state[12] = 2.0;
        assert_eq!(
            heli.validate_state(&state).unwrap_err().to_string(),
            "the norm of the orientation quaternion (state 9..13) is 2, not 1"
        );
    }
}
