//! Helicopter hover: hold an XCell Tempest at the origin in gusty wind.
//!
//! Source: the RL-Competition 2008 helicopter hovering domain, whose model is Abbeel,
//! Ganapathi & Ng's XCell Tempest fit ("Learning vehicular dynamics, with application
//! to modeling helicopters", NeurIPS 2005); the task follows Ng et al., "Autonomous
//! inverted helicopter flight via reinforcement learning" (ISER 2004).
//!
//! | state     | meaning                                         | unit  |
//! |-----------|-------------------------------------------------|-------|
//! | `0..3`    | position `x, y, z`, world frame (z down)        | m     |
//! | `3..6`    | velocity, world frame                           | m/s   |
//! | `6..9`    | angular rates `p, q, r`, body frame             | rad/s |
//! | `9..13`   | orientation quaternion `qx, qy, qz, qw`         |       |
//! | `13..19`  | the AR(1) disturbance `n₀ … n₅`                 |       |
//! | `19..21`  | this scenario's wind, north and east            | m/s   |
//! | `21`      | agent steps taken                               |       |
//!
//! Observation (12): body-frame velocity, position error (the target is the origin)
//! in the body frame, angular rates, `qx, qy, qz`, each clipped to its limit (5 m/s,
//! 20 m, 4·3.1415 rad/s, 1). Actions (4): roll cyclic, pitch cyclic, tail rotor,
//! collective, each clipped to [−1, 1].
//!
//! Dynamics, 10 explicit Euler substeps of 0.01 s per agent step (10 Hz): body
//! acceleration `[−0.18(u + wᵤ), −0.43(v + wᵥ) − 0.54, −0.49w − 42.15a₃] + [n₀, n₁, n₂]`
//! (`wᵤ, wᵥ` the wind in the body frame), rotated to the world frame plus gravity
//! 9.81 down; `ṗ = −12.78p + 33.04a₀ + n₃`, `q̇ = −10.12q − 33.32a₁ + n₄`,
//! `ṙ = −8.16r + 70.54a₂ + n₅`; orientation `q ← q ⊗ quat(ω·dt)`. Every derivative of a
//! substep is taken at the substep's start.
//!
//! Reward per agent step, on the state after it: `−(‖velocity‖² + ‖position‖² +
//! ‖ω‖² + qx² + qy² + qz²)` (world frame), never positive. A crash — `|qw| < cos 15°` or
//! any observation beyond its limit — ends the episode with the reward
//! `−1748.78 × (6000 − t)`, `t` the steps completed before the crashing one: the worst
//! per-step reward for every step not flown. 6000 steps (10 minutes).
//!
//! Quirks of the Java original: it tests the `y` position limit twice and never `z`;
//! here `x`, `y` and `z` are all tested.
//!
//! Noise (drawn from the scenario):
//! - reset: 2 uniforms, the wind north and east, each `U(−wind_max, wind_max)` (5 m/s,
//!   as the 2008 competition), constant for the episode;
//! - step: 6 normals `εᵢ`, once per agent step `nᵢ ← 0.8nᵢ + 0.2·2.0·σᵢ·noise_scale·εᵢ`
//!   with `σ = (0.1941, 0.2975, 0.6058, 0.1508, 0.2492, 0.0734)`.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use pegasus_core::{ActionSpace, Draws, InputError, Simulator, Transition, validate_state_numbers};
use serde::Deserialize;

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
}

/// Agent steps in an episode.
pub const EPISODE_STEPS: usize = 6000;
/// The worst reward of one step, charged for every step not flown after a crash.
pub const CRASH_STEP_PENALTY: f64 = 1748.78;

const SUBSTEPS: usize = 10;
const DT: f64 = 0.01; // s per substep
const GRAVITY: f64 = 9.81; // m/s²
const MAX_VELOCITY: f64 = 5.0; // m/s
const MAX_POSITION: f64 = 20.0; // m
#[allow(clippy::approx_constant)] // the original's own rounding of π
const MAX_ANGULAR_RATE: f64 = 4.0 * 3.1415; // rad/s
const MAX_QUATERNION: f64 = 1.0;
const NOISE_STD: [f64; 6] = [0.1941, 0.2975, 0.6058, 0.1508, 0.2492, 0.0734];
const NOISE_MEMORY: f64 = 0.8;

impl Helicopter {
    /// The task with the given wind and noise.
    pub fn new(config: HelicopterConfig) -> Result<Helicopter, crate::ConfigError> {
        crate::check_non_negative("wind_max", config.wind_max)?;
        crate::check_non_negative("noise_scale", config.noise_scale)?;
        Ok(Helicopter { config })
    }
}

/// The state, unpacked.
struct Flight {
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    rates: Vector3<f64>,
    orientation: UnitQuaternion<f64>,
    disturbance: [f64; 6],
    wind: Vector3<f64>,
    steps: f64,
}

fn vector(s: &[f64]) -> Vector3<f64> {
    Vector3::new(s[0], s[1], s[2])
}

impl Flight {
    fn read(state: &[f64]) -> Flight {
        let q = Quaternion::new(state[12], state[9], state[10], state[11]);
        Flight {
            position: vector(&state[0..3]),
            velocity: vector(&state[3..6]),
            rates: vector(&state[6..9]),
            orientation: UnitQuaternion::new_unchecked(q),
            disturbance: std::array::from_fn(|i| state[13 + i]),
            wind: Vector3::new(state[19], state[20], 0.0),
            steps: state[21],
        }
    }

    fn write(&self, state: &mut [f64]) {
        state[0..3].copy_from_slice(self.position.as_slice());
        state[3..6].copy_from_slice(self.velocity.as_slice());
        state[6..9].copy_from_slice(self.rates.as_slice());
        let q = self.orientation.quaternion();
        state[9..13].copy_from_slice(&[q.i, q.j, q.k, q.w]);
        state[13..19].copy_from_slice(&self.disturbance);
        state[19] = self.wind.x;
        state[20] = self.wind.y;
        state[21] = self.steps;
    }

    /// The observation before clipping: body velocity, body position error, rates,
    /// the quaternion's vector part.
    fn sensed(&self) -> [f64; 12] {
        let to_body = self.orientation.inverse();
        let velocity = to_body * self.velocity;
        let error = to_body * self.position;
        let q = self.orientation.quaternion();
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
            q.i,
            q.j,
            q.k,
        ]
    }

    fn crashed(&self) -> bool {
        let limits = [MAX_VELOCITY, MAX_POSITION, MAX_ANGULAR_RATE, MAX_QUATERNION];
        let beyond = self
            .sensed()
            .iter()
            .enumerate()
            .any(|(i, x)| x.is_nan() || x.abs() > limits[i / 3]);
        let qw = self.orientation.quaternion().w;
        beyond || qw.is_nan() || qw.abs() < 15f64.to_radians().cos()
    }

    /// One Euler substep under the clipped action `a`.
    fn substep(&mut self, a: &[f64; 4]) {
        let n = &self.disturbance;
        let to_body = self.orientation.inverse();
        let body_velocity = to_body * self.velocity;
        let body_wind = to_body * self.wind;
        let body_acceleration = Vector3::new(
            -0.18 * (body_velocity.x + body_wind.x) + n[0],
            -0.43 * (body_velocity.y + body_wind.y) - 0.54 + n[1],
            -0.49 * body_velocity.z - 42.15 * a[3] + n[2],
        );
        let acceleration = self.orientation * body_acceleration + Vector3::new(0.0, 0.0, GRAVITY);
        let p = &self.rates;
        let angular_acceleration = Vector3::new(
            -12.78 * p.x + 33.04 * a[0] + n[3],
            -10.12 * p.y - 33.32 * a[1] + n[4],
            -8.16 * p.z + 70.54 * a[2] + n[5],
        );
        self.position += self.velocity * DT;
        self.velocity += acceleration * DT;
        let turn = UnitQuaternion::from_scaled_axis(self.rates * DT);
        self.orientation = UnitQuaternion::new_normalize((self.orientation * turn).into_inner());
        self.rates += angular_acceleration * DT;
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
        let limits = [MAX_VELOCITY, MAX_POSITION, MAX_ANGULAR_RATE, MAX_QUATERNION];
        for (i, (o, x)) in observation
            .iter_mut()
            .zip(Flight::read(state).sensed())
            .enumerate()
        {
            *o = x.clamp(-limits[i / 3], limits[i / 3]);
        }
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
        Ok(())
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        let mut flight = Flight::read(state);
        let scale = self.config.noise_scale;
        for (i, n) in flight.disturbance.iter_mut().enumerate() {
            *n = NOISE_MEMORY * *n + 0.2 * 2.0 * NOISE_STD[i] * scale * noise[i];
        }
        let a: [f64; 4] = std::array::from_fn(|i| action[i].clamp(-1.0, 1.0));
        for _ in 0..SUBSTEPS {
            flight.substep(&a);
        }
        let completed_before = flight.steps;
        flight.steps += 1.0;
        let crashed = flight.crashed();
        let reward = if crashed {
            -CRASH_STEP_PENALTY * (EPISODE_STEPS as f64 - completed_before)
        } else {
            let q = flight.orientation.quaternion();
            -(flight.velocity.norm_squared()
                + flight.position.norm_squared()
                + flight.rates.norm_squared()
                + q.i * q.i
                + q.j * q.j
                + q.k * q.k)
        };
        flight.write(state);
        Transition {
            reward,
            terminated: crashed,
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

    #[test]
    fn rewards_are_never_positive_and_hovering_is_nearly_free() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        // The collective that cancels gravity: 42.15 a₃ = 9.81.
        let trim = [0.0, 0.0, 0.0, GRAVITY / 42.15];
        let t = heli.step(&mut state, &trim, &[0.0; 6]);
        assert!(!t.terminated);
        assert!(t.reward <= 0.0 && t.reward > -0.01, "{}", t.reward);
        for _ in 0..20 {
            let t = heli.step(&mut state, &[0.3, -0.2, 0.1, 0.1], &[1.0; 6]);
            assert!(t.reward <= 0.0);
        }
    }

    #[test]
    fn a_crash_costs_the_worst_reward_for_every_step_not_flown() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        state[21] = 100.0; // 100 steps already flown
        state[2] = 19.99; // almost at the limit, and falling with no collective
        state[5] = 4.0;
        let t = heli.step(&mut state, &[0.0; 4], &[0.0; 6]);
        assert!(t.terminated);
        assert_eq!(t.reward, -1748.78 * (6000.0 - 100.0));
        assert_eq!(state[21], 101.0);

        // Tilted past 30° (|qw| < cos 15°): a crash at the very first step.
        let mut tilted = hover_state();
        let q = UnitQuaternion::from_euler_angles(0.6, 0.0, 0.0);
        tilted[9..13].copy_from_slice(&[q.i, q.j, q.k, q.w]);
        let t = heli.step(&mut tilted, &[0.0, 0.0, 0.0, 0.2327], &[0.0; 6]);
        assert!(t.terminated);
        assert_eq!(t.reward, -1748.78 * 6000.0);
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

    #[test]
    fn the_z_limit_is_tested_unlike_the_original() {
        let heli = Helicopter::new(HelicopterConfig::default()).unwrap();
        let mut state = hover_state();
        state[2] = 20.5;
        assert!(
            heli.step(&mut state, &[0.0, 0.0, 0.0, 0.2327], &[0.0; 6])
                .terminated
        );
    }
}
