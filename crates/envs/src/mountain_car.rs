//! MountainCarContinuous-v0: drive an underpowered car up the right hill.
//!
//! Source: gymnasium 1.4.0 `classic_control/continuous_mountain_car.py`, after Moore,
//! "Efficient memory-based learning for robot control", PhD thesis, Cambridge 1990.
//! With the noise at zero every transition is gymnasium's, to the bit.
//!
//! | state | meaning  | unit    | bounds                 |
//! |-------|----------|---------|------------------------|
//! | 0 `x` | position | m       | clipped to [−1.2, 0.6] |
//! | 1 `v` | velocity | m/step  | clipped to ±0.07       |
//!
//! Observation: the state. Action: force `a`, clipped to ±1 for the dynamics:
//! `v += 0.0015·a − 0.0025·cos 3x`, `x += v`, and `v = 0` at the left wall. The episode
//! ends at `x ≥ 0.45` with `v ≥ 0`; reward `100·[ended] − 0.1·a²` with `a` *before*
//! clipping; 999 steps.
//!
//! Precision: gymnasium stores the state as float32 after every step (it is float64
//! only right after a reset), its actions are float32, and NumPy 2 casts Python floats
//! to the other operand's precision (NEP 50). [`Scalar`] reproduces those rules, and a
//! state whose components are all float32 values is stepped as a float32 state.
//!
//! Noise (PEGASUS disturbances, drawn from the scenario):
//! - reset: 1 uniform, `x ~ U(−0.6, −0.4)` and `v = 0`, as gymnasium;
//! - step: 1 normal `ε`, a force disturbance adding `0.0015 · force_noise_std · ε` to the
//!   velocity update (default `force_noise_std` 0.1, a tenth of full thrust).

use pegasus_core::{ActionSpace, Draws, Simulator, Transition};
use serde::Deserialize;

/// Settable parameters (`--env-config`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MountainCarConfig {
    /// Standard deviation of the force disturbance, in units of full thrust.
    pub force_noise_std: f64,
}

impl Default for MountainCarConfig {
    fn default() -> Self {
        MountainCarConfig {
            force_noise_std: 0.1,
        }
    }
}

/// MountainCarContinuous-v0 with a force disturbance.
#[derive(Clone, Debug)]
pub struct MountainCar {
    config: MountainCarConfig,
}

const MIN_POSITION: f64 = -1.2;
const MAX_POSITION: f64 = 0.6;
const MAX_SPEED: f64 = 0.07;
const GOAL_POSITION: f64 = 0.45;
const POWER: f64 = 0.0015;

impl MountainCar {
    /// Mountain car with the given disturbance.
    pub fn new(config: MountainCarConfig) -> Result<MountainCar, crate::ConfigError> {
        crate::check_non_negative("force_noise_std", config.force_noise_std)?;
        Ok(MountainCar { config })
    }
}

/// A number as NumPy 2 holds it in gymnasium's step: a float32 or float64 scalar, or
/// a Python float, which is weakly typed and takes the precision of the NumPy scalar
/// it meets (NEP 50).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Scalar {
    F32(f32),
    F64(f64),
    Py(f64),
}

use Scalar::{F32, F64, Py};

impl Scalar {
    fn value(self) -> f64 {
        match self {
            F32(x) => f64::from(x),
            F64(x) | Py(x) => x,
        }
    }

    /// Whether NumPy computes `self ∘ other` in float32.
    fn single(self, other: Scalar) -> bool {
        matches!((self, other), (F32(_), F32(_) | Py(_)) | (Py(_), F32(_)))
    }

    fn combine(
        self,
        other: Scalar,
        op64: fn(f64, f64) -> f64,
        op32: fn(f32, f32) -> f32,
    ) -> Scalar {
        match (self, other) {
            _ if self.single(other) => F32(op32(self.value() as f32, other.value() as f32)),
            (Py(a), Py(b)) => Py(op64(a, b)),
            _ => F64(op64(self.value(), other.value())),
        }
    }

    fn add(self, other: Scalar) -> Scalar {
        self.combine(other, |a, b| a + b, |a, b| a + b)
    }

    fn sub(self, other: Scalar) -> Scalar {
        self.combine(other, |a, b| a - b, |a, b| a - b)
    }

    fn mul(self, other: Scalar) -> Scalar {
        self.combine(other, |a, b| a * b, |a, b| a * b)
    }

    /// The comparison operands, in the precision NumPy compares them in.
    fn compared(self, other: Scalar) -> (f64, f64) {
        if self.single(other) {
            (
                f64::from(self.value() as f32),
                f64::from(other.value() as f32),
            )
        } else {
            (self.value(), other.value())
        }
    }

    fn gt(self, other: Scalar) -> bool {
        let (a, b) = self.compared(other);
        a > b
    }

    fn lt(self, other: Scalar) -> bool {
        let (a, b) = self.compared(other);
        a < b
    }

    fn ge(self, other: Scalar) -> bool {
        let (a, b) = self.compared(other);
        a >= b
    }

    fn eq(self, other: Scalar) -> bool {
        let (a, b) = self.compared(other);
        a == b
    }
}

/// Whether `x` is a float32 value.
fn is_single(x: f64) -> bool {
    f64::from(x as f32) == x
}

impl Simulator for MountainCar {
    fn id(&self) -> &'static str {
        "mountaincar-continuous"
    }

    fn state_dim(&self) -> usize {
        2
    }

    fn observation_dim(&self) -> usize {
        2
    }

    /// Half the position range, and the speed limit.
    fn observation_scale(&self) -> Vec<f64> {
        vec![(MAX_POSITION - MIN_POSITION) / 2.0, MAX_SPEED]
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-1.0],
            high: vec![1.0],
        }
    }

    fn default_horizon(&self) -> usize {
        999
    }

    fn reset_draws(&self) -> Draws {
        Draws::uniforms(1)
    }

    fn step_draws(&self) -> Draws {
        Draws::normals(1)
    }

    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        state[0] = -0.6 + 0.2 * noise[0];
        state[1] = 0.0;
    }

    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        observation.copy_from_slice(state);
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        let single = state.iter().all(|&x| is_single(x));
        let (position, velocity) = if single {
            (F32(state[0] as f32), F32(state[1] as f32))
        } else {
            (F64(state[0]), F64(state[1]))
        };
        // gymnasium: force = min(max(action[0], min_action), max_action), Python's own
        // min and max, which keep the float32 action unless it is clipped.
        let action = F32(action[0] as f32);
        let mut force = action;
        if Py(-1.0).gt(force) {
            force = Py(-1.0);
        }
        if Py(1.0).lt(force) {
            force = Py(1.0);
        }
        let slope = Py(0.0025 * Py(3.0).mul(position).value().cos());
        let disturbance = Py(POWER * self.config.force_noise_std * noise[0]);
        let mut velocity = velocity.add(force.mul(Py(POWER)).sub(slope).add(disturbance));
        if velocity.gt(Py(MAX_SPEED)) {
            velocity = Py(MAX_SPEED);
        }
        if velocity.lt(Py(-MAX_SPEED)) {
            velocity = Py(-MAX_SPEED);
        }
        let mut position = position.add(velocity);
        if position.gt(Py(MAX_POSITION)) {
            position = Py(MAX_POSITION);
        }
        if position.lt(Py(MIN_POSITION)) {
            position = Py(MIN_POSITION);
        }
        if position.eq(Py(MIN_POSITION)) && velocity.lt(Py(0.0)) {
            velocity = Py(0.0);
        }
        let terminated = position.ge(Py(GOAL_POSITION)) && velocity.ge(Py(0.0));
        let a = action.value();
        let reward = if terminated { 100.0 } else { 0.0 } - a * a * 0.1;
        state[0] = f64::from(position.value() as f32);
        state[1] = f64::from(velocity.value() as f32);
        Transition { reward, terminated }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn python_floats_take_the_precision_of_numpy_scalars() {
        let third = F32(1.0 / 3.0);
        assert_eq!(third.add(Py(0.1)), F32(1.0f32 / 3.0 + 0.1f32));
        assert_eq!(
            F64(1.0 / 3.0).add(F32(0.1)),
            F64(1.0 / 3.0 + f64::from(0.1f32))
        );
        assert_eq!(Py(0.1).add(Py(0.2)), Py(0.1 + 0.2));
        // np.float32(0.1) == 0.1 under NEP 50.
        assert!(F32(0.1).eq(Py(0.1)));
        assert!(!F64(f64::from(0.1f32)).eq(Py(0.1)));
    }
}
