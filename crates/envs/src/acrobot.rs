//! Acrobot-v1: two links, an actuated joint between them; swing the tip above a height.
//!
//! Source: gymnasium 1.4.0 `classic_control/acrobot.py` ("book" dynamics), after
//! Sutton, "Generalization in reinforcement learning: successful examples using
//! sparse coarse coding", NeurIPS 1996, and Sutton & Barto, *Reinforcement Learning:
//! An Introduction* (2018). With the noise at zero every transition is gymnasium's.
//!
//! | state   | meaning                                   | unit  | bounds        |
//! |---------|-------------------------------------------|-------|---------------|
//! | 0 `θ₁`  | angle of link 1 from hanging down         | rad   | wrapped ±π    |
//! | 1 `θ₂`  | angle of link 2 relative to link 1        | rad   | wrapped ±π    |
//! | 2 `θ̇₁`  | angular velocity of link 1                | rad/s | clipped ±4π   |
//! | 3 `θ̇₂`  | angular velocity of link 2                | rad/s | clipped ±9π   |
//!
//! Observation `[cos θ₁, sin θ₁, cos θ₂, sin θ₂, θ̇₁, θ̇₂]` (float64; gymnasium hands out
//! float32). Actions 0, 1, 2 apply the torque −1, 0, +1 N·m at the joint. One RK4
//! step of `dt = 0.2 s` per action; the episode ends when `−cos θ₁ − cos(θ₁ + θ₂) > 1`.
//! Reward −1 per step, 0 on the terminal one; 500 steps.
//!
//! Noise (PEGASUS disturbances, drawn from the scenario):
//! - reset: 4 uniforms, each state component `U(−0.1, 0.1)` rounded to float32, as
//!   gymnasium stores its reset;
//! - step: 1 uniform `u`, a torque disturbance `torque_noise_max · (2u − 1)` added to
//!   the action's torque (gymnasium's own `torque_noise_max` mechanism; default 0.1).

use std::f64::consts::PI;

use pegasus_core::{ActionSpace, Draws, LaneSimulator, LaneTransition, Simulator, Transition};
use pegasus_lanes::{Lane, Mask, math};
use serde::Deserialize;

/// Settable parameters (`--env-config`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct AcrobotConfig {
    /// Half-width of the uniform torque disturbance, N·m.
    pub torque_noise_max: f64,
}

impl Default for AcrobotConfig {
    fn default() -> Self {
        AcrobotConfig {
            torque_noise_max: 0.1,
        }
    }
}

/// Acrobot-v1 with a torque disturbance.
#[derive(Clone, Debug)]
pub struct Acrobot {
    config: AcrobotConfig,
}

const DT: f64 = 0.2; // s, one RK4 step
const LINK_LENGTH_1: f64 = 1.0; // m
const LINK_MASS_1: f64 = 1.0; // kg
const LINK_MASS_2: f64 = 1.0; // kg
const LINK_COM_POS_1: f64 = 0.5; // m, centre of mass of link 1
const LINK_COM_POS_2: f64 = 0.5; // m, centre of mass of link 2
const LINK_MOI: f64 = 1.0; // kg·m², both links
const GRAVITY: f64 = 9.8; // m/s²
const MAX_VEL_1: f64 = 4.0 * PI; // rad/s
const MAX_VEL_2: f64 = 9.0 * PI; // rad/s
const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0]; // N·m
const RESET_RANGE: f64 = 0.1;

impl Acrobot {
    /// Acrobot with the given disturbance.
    pub fn new(config: AcrobotConfig) -> Result<Acrobot, crate::ConfigError> {
        crate::check_non_negative("torque_noise_max", config.torque_noise_max)?;
        Ok(Acrobot { config })
    }
}

/// The "book" equations of motion: `(θ̇₁, θ̇₂, θ̈₁, θ̈₂)` under the joint torque `a`,
/// written in gymnasium's order of operations.
#[inline(always)]
fn derivatives<L: Lane>(s: [L; 4], a: L) -> [L; 4] {
    let (m1, m2, l1, lc1, lc2) = (
        LINK_MASS_1,
        LINK_MASS_2,
        LINK_LENGTH_1,
        LINK_COM_POS_1,
        LINK_COM_POS_2,
    );
    let (i1, i2, g) = (LINK_MOI, LINK_MOI, GRAVITY);
    let [theta1, theta2, dtheta1, dtheta2] = s;
    let (sin2, cos2) = math::sin_cos(theta2);
    let d1 = (cos2 * (2.0 * l1 * lc2) + (l1 * l1 + lc2 * lc2)) * m2 + m1 * (lc1 * lc1) + i1 + i2;
    let d2 = (cos2 * (l1 * lc2) + lc2 * lc2) * m2 + i2;
    let phi2 = math::cos(theta1 + theta2 - PI / 2.0) * (m2 * lc2 * g);
    let phi1 = (dtheta2 * dtheta2) * (-m2 * l1 * lc2) * sin2
        - dtheta2 * (2.0 * m2 * l1 * lc2) * dtheta1 * sin2
        + math::cos(theta1 - PI / 2.0) * ((m1 * lc1 + m2 * l1) * g)
        + phi2;
    let ddtheta2 = (a + d2 / d1 * phi1 - (dtheta1 * dtheta1) * (m2 * l1 * lc2) * sin2 - phi2)
        / (L::splat(m2 * (lc2 * lc2) + i2) - (d2 * d2) / d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2]
}

/// `y + h·k`, componentwise.
#[inline(always)]
fn offset<L: Lane>(y: [L; 4], h: f64, k: [L; 4]) -> [L; 4] {
    [
        y[0] + k[0] * h,
        y[1] + k[1] * h,
        y[2] + k[2] * h,
        y[3] + k[3] * h,
    ]
}

/// One classical Runge–Kutta step of length `DT`, as gymnasium's `rk4`.
#[inline(always)]
fn rk4<L: Lane>(y0: [L; 4], a: L) -> [L; 4] {
    let dt2 = DT / 2.0;
    let k1 = derivatives(y0, a);
    let k2 = derivatives(offset(y0, dt2, k1), a);
    let k3 = derivatives(offset(y0, dt2, k2), a);
    let k4 = derivatives(offset(y0, DT, k3), a);
    let mut y = y0;
    for i in 0..4 {
        y[i] = y0[i] + (k1[i] + k2[i] * 2.0 + k3[i] * 2.0 + k4[i]) * (DT / 6.0);
    }
    y
}

/// `x` wrapped into `[m, M]` by whole turns, as gymnasium's `wrap`: each lane loops
/// as often as it needs, the others keep their value.
#[inline(always)]
fn wrap<L: Lane>(mut x: L, m: f64, big_m: f64) -> L {
    let diff = big_m - m;
    loop {
        let above = x.gt(L::splat(big_m));
        if !above.any() {
            break;
        }
        x = L::select(above, x - diff, x);
    }
    loop {
        let below = x.lt(L::splat(m));
        if !below.any() {
            break;
        }
        x = L::select(below, x + diff, x);
    }
    x
}

impl Simulator for Acrobot {
    fn id(&self) -> &'static str {
        "acrobot"
    }

    fn state_dim(&self) -> usize {
        4
    }

    fn observation_dim(&self) -> usize {
        6
    }

    /// Cosines and sines, then gymnasium's velocity bounds.
    fn observation_scale(&self) -> Vec<f64> {
        vec![1.0, 1.0, 1.0, 1.0, MAX_VEL_1, MAX_VEL_2]
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Discrete(3)
    }

    fn default_horizon(&self) -> usize {
        500
    }

    fn reset_draws(&self) -> Draws {
        Draws::uniforms(4)
    }

    fn step_draws(&self) -> Draws {
        Draws::uniforms(1)
    }

    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        for (s, u) in state.iter_mut().zip(noise) {
            *s = f64::from((-RESET_RANGE + 2.0 * RESET_RANGE * u) as f32);
        }
    }

    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        self.observe_lanes(state, observation);
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        self.step_lanes(state, action, noise).into()
    }
}

impl crate::Configured for Acrobot {
    type Config = AcrobotConfig;

    fn from_config(config: AcrobotConfig) -> Result<Acrobot, crate::ConfigError> {
        Acrobot::new(config)
    }
}

impl LaneSimulator for Acrobot {
    #[inline(always)]
    fn observe_lanes<L: Lane>(&self, state: &[L], observation: &mut [L]) {
        let (s1, c1) = math::sin_cos(state[0]);
        let (s2, c2) = math::sin_cos(state[1]);
        observation.copy_from_slice(&[c1, s1, c2, s2, state[2], state[3]]);
    }

    #[inline(always)]
    fn step_lanes<L: Lane>(&self, state: &mut [L], action: &[L], noise: &[L]) -> LaneTransition<L> {
        let available = L::select(
            action[0].eq(L::splat(0.0)),
            L::splat(AVAIL_TORQUE[0]),
            L::select(
                action[0].eq(L::splat(1.0)),
                L::splat(AVAIL_TORQUE[1]),
                L::splat(AVAIL_TORQUE[2]),
            ),
        );
        let torque = available + (noise[0] * 2.0 - 1.0) * self.config.torque_noise_max;
        let [theta1, theta2, dtheta1, dtheta2] =
            rk4([state[0], state[1], state[2], state[3]], torque);
        let next = [
            wrap(theta1, -PI, PI),
            wrap(theta2, -PI, PI),
            dtheta1.clamp(L::splat(-MAX_VEL_1), L::splat(MAX_VEL_1)),
            dtheta2.clamp(L::splat(-MAX_VEL_2), L::splat(MAX_VEL_2)),
        ];
        state.copy_from_slice(&next);
        let terminated = (-math::cos(next[0]) - math::cos(next[1] + next[0])).gt(L::splat(1.0));
        LaneTransition {
            reward: L::select(terminated, L::splat(0.0), L::splat(-1.0)),
            terminated,
        }
    }
}
