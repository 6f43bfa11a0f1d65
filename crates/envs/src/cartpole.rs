//! CartPole-v1: a pole hinged on a cart that is pushed left or right.
//!
//! Source: gymnasium 1.4.0 `classic_control/cartpole.py` (itself from Sutton's C
//! code), after Barto, Sutton & Anderson, "Neuronlike adaptive elements that can solve
//! difficult learning control problems", IEEE SMC 1983; the equations of motion are
//! Florian's corrected derivation, "Correct equations for the dynamics of the
//! cart-pole system" (2007). With the noise at zero every transition is gymnasium's.
//!
//! | state | meaning              | unit  | episode ends beyond |
//! |-------|----------------------|-------|---------------------|
//! | 0 `x` | cart position        | m     | ±2.4                |
//! | 1 `ẋ` | cart velocity        | m/s   |                     |
//! | 2 `θ` | pole angle, 0 upright| rad   | ±12° (0.2095)       |
//! | 3 `θ̇` | pole angular velocity| rad/s |                     |
//!
//! The policy observes the whole state (as float64; gymnasium hands out float32).
//! Actions: 0 pushes left, 1 pushes right, with 10 N. Reward +1 every step, the last
//! one included; 500 steps.
//!
//! Noise (PEGASUS disturbances, drawn from the scenario):
//! - reset: 4 uniforms, each state component `U(−r, r)` with `r = initial_range`
//!   (0.05, as gymnasium);
//! - step: 1 normal `ε`, a wind gust adding `wind_std · ε` newtons (default 1 N) to
//!   the push. With `wind_std = 0` the task is gymnasium's deterministic one.

use pegasus_core::{ActionSpace, Draws, LaneSimulator, LaneTransition, Simulator, Transition};
use pegasus_lanes::{Lane, math};
use serde::Deserialize;

/// A linear policy (weights on `x, ẋ, θ, θ̇`, then the bias) that balances nearly
/// every scenario for the full 500 steps: what `pegasus train --env cartpole
/// --scenarios 64 --seed 1` finds, rounded. Benchmarks use it so episodes run full length.
pub const BALANCING_POLICY: [f64; 5] = [0.0422, 0.8385, 1.0983, 4.1189, -0.1222];

/// Settable parameters (`--env-config`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct CartPoleConfig {
    /// Standard deviation of the wind gust force, N.
    pub wind_std: f64,
    /// Half-width of the uniform initial state, in each component's unit.
    pub initial_range: f64,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        CartPoleConfig {
            wind_std: 1.0,
            initial_range: 0.05,
        }
    }
}

/// CartPole-v1 with wind gusts.
#[derive(Clone, Debug)]
pub struct CartPole {
    config: CartPoleConfig,
}

const GRAVITY: f64 = 9.8; // m/s²
const MASS_CART: f64 = 1.0; // kg
const MASS_POLE: f64 = 0.1; // kg
const TOTAL_MASS: f64 = MASS_POLE + MASS_CART;
const HALF_LENGTH: f64 = 0.5; // m, half the pole's length
const POLE_MASS_LENGTH: f64 = MASS_POLE * HALF_LENGTH;
const FORCE_MAG: f64 = 10.0; // N
const TAU: f64 = 0.02; // s between state updates
const X_THRESHOLD: f64 = 2.4; // m
const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0; // rad

impl CartPole {
    /// CartPole with the given disturbance settings.
    pub fn new(config: CartPoleConfig) -> Result<CartPole, crate::ConfigError> {
        crate::check_non_negative("wind_std", config.wind_std)?;
        crate::check_non_negative("initial_range", config.initial_range)?;
        Ok(CartPole { config })
    }
}

impl Simulator for CartPole {
    fn id(&self) -> &'static str {
        "cartpole"
    }

    fn state_dim(&self) -> usize {
        4
    }

    fn observation_dim(&self) -> usize {
        4
    }

    /// The termination limits for position and angle; 1 m/s and 1 rad/s for the
    /// unbounded velocities.
    fn observation_scale(&self) -> Vec<f64> {
        vec![X_THRESHOLD, 1.0, THETA_THRESHOLD, 1.0]
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(2)
    }

    fn default_horizon(&self) -> usize {
        500
    }

    fn reset_draws(&self) -> Draws {
        Draws::uniforms(4)
    }

    fn step_draws(&self) -> Draws {
        Draws::normals(1)
    }

    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        let r = self.config.initial_range;
        for (s, u) in state.iter_mut().zip(noise) {
            *s = -r + 2.0 * r * u;
        }
    }

    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        self.observe_lanes(state, observation);
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        self.step_lanes(state, action, noise).into()
    }
}

impl crate::Configured for CartPole {
    type Config = CartPoleConfig;

    fn from_config(config: CartPoleConfig) -> Result<CartPole, crate::ConfigError> {
        CartPole::new(config)
    }
}

impl LaneSimulator for CartPole {
    #[inline(always)]
    fn observe_lanes<L: Lane>(&self, state: &[L], observation: &mut [L]) {
        observation.copy_from_slice(state);
    }

    #[inline(always)]
    fn step_lanes<L: Lane>(&self, state: &mut [L], action: &[L], noise: &[L]) -> LaneTransition<L> {
        let (x, x_dot, theta, theta_dot) = (state[0], state[1], state[2], state[3]);
        let push = L::select(
            action[0].eq(L::splat(1.0)),
            L::splat(FORCE_MAG),
            L::splat(-FORCE_MAG),
        );
        let force = push + noise[0] * self.config.wind_std;
        let (sin_theta, cos_theta) = math::sin_cos(theta);

        let temp = (force + (theta_dot * theta_dot) * POLE_MASS_LENGTH * sin_theta) / TOTAL_MASS;
        let theta_acc = (sin_theta * GRAVITY - cos_theta * temp)
            / ((L::splat(4.0 / 3.0) - (cos_theta * cos_theta) * MASS_POLE / TOTAL_MASS)
                * HALF_LENGTH);
        let x_acc = temp - theta_acc * POLE_MASS_LENGTH * cos_theta / TOTAL_MASS;

        // Euler: positions advance with the old velocities.
        let x = x + x_dot * TAU;
        let x_dot = x_dot + x_acc * TAU;
        let theta = theta + theta_dot * TAU;
        let theta_dot = theta_dot + theta_acc * TAU;
        state[0] = x;
        state[1] = x_dot;
        state[2] = theta;
        state[3] = theta_dot;

        let inside = |v: L, limit: f64| v.ge(L::splat(-limit)) & v.le(L::splat(limit));
        LaneTransition {
            reward: L::splat(1.0),
            terminated: !(inside(x, X_THRESHOLD) & inside(theta, THETA_THRESHOLD)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ConfigError, EnvError};

    #[test]
    fn a_bad_configuration_is_refused_naming_the_field() {
        assert_eq!(
            CartPole::new(CartPoleConfig {
                wind_std: -1.0,
                ..CartPoleConfig::default()
            })
            .unwrap_err(),
            ConfigError::Field {
                field: "wind_std",
                value: -1.0,
                requirement: "a finite number ≥ 0"
            }
        );
        let config = serde_json::json!({"initial_range": -0.5});
        let Err(err) = crate::build("cartpole", Some(&config)) else {
            panic!("a negative range was accepted")
        };
        assert!(matches!(
            err,
            EnvError::Config {
                env: "cartpole",
                ..
            }
        ));
        assert_eq!(
            err.to_string(),
            "bad configuration for cartpole: `initial_range` must be a finite number ≥ 0, not -0.5"
        );
        let config = serde_json::json!({"wind_stdev": 1.0});
        let Err(err) = crate::build("cartpole", Some(&config)) else {
            panic!("an unknown field was accepted")
        };
        assert!(matches!(
            err,
            EnvError::Parse {
                env: "cartpole",
                ..
            }
        ));
        assert!(
            err.to_string()
                .contains("unknown field `wind_stdev`, expected `wind_std` or `initial_range`"),
            "{err}"
        );
    }
}
