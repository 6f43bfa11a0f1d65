//! Bicycle: balance a bicycle at constant speed and ride it to a goal.
//!
//! Source: Randløv & Alstrøm, "Learning to drive a bicycle using reinforcement
//! learning and shaping", ICML 1998; the reward shaping is theirs as used by
//! Lagoudakis & Parr, "Least-squares policy iteration", JMLR 2003. Reference code:
//! RLLib's `simulation/RandlovBike.h` (GitHub `samindaa/RLLib` at 878dd10, 2016), a
//! port of Randløv's `bike.c`, with its `Signum` from `include/Mathema.h:400-408`; line
//! numbers below are of RandlovBike.h.
//!
//! | state   | meaning                                              | unit  | bounds            |
//! |---------|------------------------------------------------------|-------|-------------------|
//! | 0 `ω`   | tilt of the bicycle from vertical                    | rad   | fallen > 12°      |
//! | 1 `ω̇`   | tilt rate                                            | rad/s |                   |
//! | 2 `θ`   | handlebar angle                                      | rad   | clipped ±1.3963   |
//! | 3 `θ̇`   | handlebar angular velocity                           | rad/s |                   |
//! | 4 `x_b` | back tyre position, east                             | m     |                   |
//! | 5 `y_b` | back tyre position, north                            | m     |                   |
//! | 6 `ψ`   | heading of the frame, anticlockwise from north       | rad   | in (−π, π]        |
//! | 7 `t`   | steps ridden                                         |       |                   |
//!
//! Observation (5): `ω, ω̇, θ, θ̇` and `ψ_g`, the angle from the heading to the direction
//! of the goal (wrapped to ±π). Actions (2): the handlebar torque `T ∈ [−2, 2]` N·m and
//! the rider's displacement of the centre of mass `d ∈ [−0.02, 0.02]` m.
//!
//! Balance (lines 173-203; dt 0.01 s, speed v = 10/3.6 m/s, g = 9.82, d_CM 0.3, c 0.66,
//! h 0.94, M_c 15, M_d 1.7, M_p 60, r 0.34, l 1.11; `M = M_c + M_p`):
//! `φ = ω + atan((d + w)/h)`;
//! `ω̈ = [h M g sin φ − cos φ (I_dc σ̇ θ̇ + sgn(θ) v² (M_d r (1/r_f + 1/r_b) + M h/r_CM))] / I_bc`;
//! `θ̈ = (T − I_dv ω̇ σ̇) / I_dl`, with `r_f = l/|sin θ|`, `r_b = l/|tan θ|`,
//! `r_CM = √((l − c)² + l²/tan²θ)` at the step's starting `θ` (all three infinite at
//! θ = 0), `I_bc = (13/3) M_c h² + M_p (h + d_CM)²`, `I_dc = M_d r²`, `I_dv = 1.5 M_d r²`,
//! `I_dl = 0.5 M_d r²`, `σ̇ = v/r`, `sgn(0) = 0`; Euler steps, `ω̇` and `θ̇` first, then
//! `θ` clipped to ±1.3963 rad (the reference's 80°). Public ports disagree on `φ` (one
//! computes `atan(d + w)/h`); this file follows the equation above, as RLLib does.
//!
//! Position and heading (lines 205-241), bike.c's kinematics: the front tyre, `l`
//! ahead of the back one along `ψ`, rolls `v·dt` along `ψ + θ + sgn(ψ + θ)·asin(v·dt/2r_f)`;
//! the back tyre rolls `v·dt` along `ψ + sgn(ψ)·asin(v·dt/2r_b)` (an arcsine of more
//! than 1 counts as π/2). Both signs are the reference's: the heading's and the sum's,
//! not the handlebar's. When the tyres end up more than 0.01 m off `l` apart, the back
//! tyre moves along the frame to make it `l`; then `ψ` is taken from the tyres.
//!
//! Episode: ends when `|ω| > π/15` (12°, fallen) or the front tyre is within
//! `goal_radius` (10 m) of the goal, `goal_distance` ahead of the start (default 100 m,
//! reachable in the 100 s episode; Randløv & Alstrøm's 1 km takes 6 minutes to ride).
//! Reward (their shaping): −1 on falling, else `(4 − ψ_g²)·0.00004`; on reaching the
//! goal 0.01 plus the best shaping reward `4·0.00004` for each of the 10 000 − t steps
//! not ridden. That last term is ours: in their trials the goal also ends the episode,
//! and without it a fixed-length episode would pay more for wandering than for
//! arriving. 10 000 steps (100 s).
//!
//! Differences that remain from the reference:
//! - The state holds the back tyre and `ψ`, and each step rebuilds the front tyre `l`
//!   ahead. RLLib carries the front tyre and lets the tyres' distance drift up to
//!   0.01 m from `l` before correcting it (lines 223-230): here each step starts at
//!   exactly `l`, which can put the front tyre up to 1 cm along the frame from where
//!   RLLib's would start that step (one step from the same state agrees exactly).
//! - Straight handlebar: the radii are infinite here, 9 999 999 m in RLLib (line 175),
//!   which turns each tyre's path by 1.4·10⁻⁹ rad per step.
//! - Goal and reward: RLLib's goal is 1000 m east (line 74), reached within 10 m plus
//!   5·10⁻⁸ (`√max(0, d² − r²) < 10⁻³`, lines 109-115 and 258), paying +1 (line 260);
//!   its shaping factor is 0.00001 (line 77) and its angle to the goal is heading minus
//!   bearing, taken from the tyres (lines 117-126); here it is bearing minus heading.
//! - Arithmetic: RLLib keeps the state in 32-bit `float` (lines 56-59); here f64, as in
//!   the committed transcription `bicycle_randlov.jsonl`, whose 200 next states and
//!   verdicts this file replays bit for bit (worst error 0).
//! - Actions: continuous here; RLLib's are 9 discrete pairs from {−2, 0, 2} N·m ×
//!   {−0.02, 0, 0.02} m (lines 150-151). RLLib starts upright, heading north (lines
//!   156-167); here the scenario draws a small tilt and a heading.
//! - Not RLPy's kinematics, which roll the back tyre along the old `ψ` and turn `ψ` at
//!   `v tan θ / l`: at θ = 1.204 that turns 0.065 rad in a step where bike.c turns
//!   0.023, and the positions differ by up to 2 cm a step. What Randløv & Alstrøm,
//!   and the PEGASUS paper after them, rode is bike.c's.
//!
//! Noise (drawn from the scenario): reset, 2 uniforms, an initial tilt
//! `ω₀ ~ U(±initial_tilt)` (0.01 rad) and heading `ψ₀ ~ U(±initial_heading)` (π/4);
//! step, 1 uniform, the displacement noise `w ~ U(±displacement_noise)` (0.02 m, as
//! theirs, line 152) added to `d`.

use std::f64::consts::PI;

use pegasus_core::{
    ActionSpace, Draws, InputError, LaneSimulator, LaneTransition, Simulator, Transition,
    validate_state_numbers,
};
use pegasus_lanes::{Lane, math};
use serde::Deserialize;

/// Settable parameters (`--env-config`).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BicycleConfig {
    /// Half-width of the uniform displacement noise, m.
    pub displacement_noise: f64,
    /// Half-width of the uniform initial tilt, rad.
    pub initial_tilt: f64,
    /// Half-width of the uniform initial heading, rad.
    pub initial_heading: f64,
    /// Distance of the goal from the start, straight north, m.
    pub goal_distance: f64,
    /// Radius of the goal region, m.
    pub goal_radius: f64,
}

impl Default for BicycleConfig {
    fn default() -> Self {
        BicycleConfig {
            displacement_noise: 0.02,
            initial_tilt: 0.01,
            initial_heading: PI / 4.0,
            goal_distance: 100.0,
            goal_radius: 10.0,
        }
    }
}

/// The bicycle task.
#[derive(Clone, Debug)]
pub struct Bicycle {
    config: BicycleConfig,
}

const DT: f64 = 0.01; // s
const SPEED: f64 = 10.0 / 3.6; // m/s
const G: f64 = 9.82; // m/s²
const D_CM: f64 = 0.3; // m, height of the rider's centre of mass above the seat
const C: f64 = 0.66; // m, horizontal distance from the front tyre's contact to the centre of mass
const H: f64 = 0.94; // m, height of the centre of mass of bicycle and rider
const M_C: f64 = 15.0; // kg, bicycle
const M_D: f64 = 1.7; // kg, a tyre
const M_P: f64 = 60.0; // kg, rider
const R: f64 = 0.34; // m, tyre radius
const WHEELBASE: f64 = 1.11; // m, distance between the tyres' contacts (l)
const MAX_HANDLEBAR: f64 = 1.3963; // rad, the reference's rounding of 80°
const FALLEN: f64 = PI / 15.0; // rad, 12°
const MAX_TORQUE: f64 = 2.0; // N·m
const MAX_DISPLACEMENT: f64 = 0.02; // m
/// Steps in an episode (100 s).
pub const EPISODE_STEPS: usize = 10_000;
/// How far the tyres may drift from `l` apart before the back one is moved, m.
const LENGTH_SLACK: f64 = 0.01;
/// Randløv & Alstrøm's shaping: `(4 − ψ_g²)·SHAPING` per step.
const SHAPING: f64 = 0.00004;

impl Bicycle {
    /// The task with the given noise and goal.
    pub fn new(config: BicycleConfig) -> Result<Bicycle, crate::ConfigError> {
        for (field, value) in [
            ("displacement_noise", config.displacement_noise),
            ("initial_tilt", config.initial_tilt),
            ("initial_heading", config.initial_heading),
            ("goal_distance", config.goal_distance),
            ("goal_radius", config.goal_radius),
        ] {
            crate::check_non_negative(field, value)?;
        }
        Ok(Bicycle { config })
    }

    /// The angle from heading `ψ` at the front tyre `(xf, yf)` to the goal, in `[−π, π]`.
    #[inline(always)]
    fn angle_to_goal<L: Lane>(&self, (xf, yf): (L, L), psi: L) -> L {
        let (gx, gy) = (0.0, self.config.goal_distance);
        // Directions are anticlockwise from north: north is (0, 1), west is (−1, 0).
        let bearing = math::atan2(-(L::splat(gx) - xf), L::splat(gy) - yf);
        wrap(bearing - psi)
    }
}

#[inline(always)]
fn wrap<L: Lane>(angle: L) -> L {
    math::rem_euclid(angle + PI, 2.0 * PI) - PI
}

/// The sign of `x`, 0 at 0 (unlike `f64::signum`), as RLLib's `Signum`: a bicycle
/// heading due north turns neither tyre's path by it.
#[inline(always)]
fn sign<L: Lane>(x: L) -> L {
    let zero = L::splat(0.0);
    L::select(
        x.gt(zero),
        L::splat(1.0),
        L::select(x.lt(zero), L::splat(-1.0), zero),
    )
}

/// Half the angle a tyre's path turns through while it rolls `roll` on a circle of
/// radius `radius`: `asin(roll/2r)`, or π/2 where that has no arcsine (the reference's
/// guard; with `r_f ≥ l` and |θ| ≤ 1.3963 no state of an episode reaches it).
#[inline(always)]
fn half_arc<L: Lane>(roll: f64, radius: L) -> L {
    let x = L::splat(roll) / (radius * 2.0);
    L::select(x.gt(L::splat(1.0)), L::splat(PI / 2.0), math::asin(x))
}

/// The heading, anticlockwise from north, of the frame from the back tyre to the front
/// one `(dx, dy)` away, in (−π, π], by the reference's case analysis (lines 232-241).
#[inline(always)]
fn frame_heading<L: Lane>(dx: L, dy: L) -> L {
    let zero = L::splat(0.0);
    let ahead = math::atan(-dx / dy);
    let beside = sign(-dx) * (PI / 2.0) - math::atan(dy / -dx);
    let heading = L::select(dy.gt(zero), ahead, beside);
    L::select(dx.eq(zero) & dy.lt(zero), L::splat(PI), heading)
}

/// The front tyre's contact: `l` ahead of the back one `(x_b, y_b)` along the heading.
#[inline(always)]
fn front_tyre<L: Lane>(x_b: L, y_b: L, psi: L) -> (L, L) {
    let (sin, cos) = math::sin_cos(psi);
    (x_b - sin * WHEELBASE, y_b + cos * WHEELBASE)
}

impl Simulator for Bicycle {
    fn id(&self) -> &'static str {
        "bicycle"
    }

    fn state_dim(&self) -> usize {
        8
    }

    fn observation_dim(&self) -> usize {
        5
    }

    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-MAX_TORQUE, -MAX_DISPLACEMENT],
            high: vec![MAX_TORQUE, MAX_DISPLACEMENT],
        }
    }

    fn default_horizon(&self) -> usize {
        EPISODE_STEPS
    }

    fn reset_draws(&self) -> Draws {
        Draws::uniforms(2)
    }

    fn step_draws(&self) -> Draws {
        Draws::uniforms(1)
    }

    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        state.fill(0.0);
        state[0] = self.config.initial_tilt * (2.0 * noise[0] - 1.0);
        state[6] = self.config.initial_heading * (2.0 * noise[1] - 1.0);
    }

    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        self.observe_lanes(state, observation);
    }

    /// States a ride can reach: a heading in (−π, π], the handlebar within its clip,
    /// a whole, non-negative count of steps. Others would step (`sim step`) to numbers
    /// no episode produces.
    fn validate_state(&self, state: &[f64]) -> Result<(), InputError> {
        validate_state_numbers(self, state)?;
        let invariant = |what, value, requirement| {
            Err(InputError::Invariant {
                what,
                value,
                requirement,
            })
        };
        if !(state[6] > -PI && state[6] <= PI) {
            return invariant("the heading ψ (state 6)", state[6], "in (−π, π]");
        }
        if state[2].abs() > MAX_HANDLEBAR {
            return invariant(
                "the handlebar angle θ (state 2)",
                state[2],
                "within ±1.3963 rad",
            );
        }
        if state[7] < 0.0 || state[7].fract() != 0.0 {
            return invariant("the steps ridden (state 7)", state[7], "a whole number ≥ 0");
        }
        Ok(())
    }

    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        self.step_lanes(state, action, noise).into()
    }
}

impl crate::Configured for Bicycle {
    type Config = BicycleConfig;

    fn from_config(config: BicycleConfig) -> Result<Bicycle, crate::ConfigError> {
        Bicycle::new(config)
    }
}

impl LaneSimulator for Bicycle {
    #[inline(always)]
    fn observe_lanes<L: Lane>(&self, state: &[L], observation: &mut [L]) {
        observation[..4].copy_from_slice(&state[..4]);
        let front = front_tyre(state[4], state[5], state[6]);
        observation[4] = self.angle_to_goal(front, state[6]);
    }

    #[inline(always)]
    fn step_lanes<L: Lane>(&self, state: &mut [L], action: &[L], noise: &[L]) -> LaneTransition<L> {
        let [omega, omega_dot, theta, theta_dot, x_b, y_b, psi, ridden] = [
            state[0], state[1], state[2], state[3], state[4], state[5], state[6], state[7],
        ];
        let torque = action[0].clamp(L::splat(-MAX_TORQUE), L::splat(MAX_TORQUE));
        let displacement = action[1].clamp(L::splat(-MAX_DISPLACEMENT), L::splat(MAX_DISPLACEMENT));
        let w = (noise[0] * 2.0 - 1.0) * self.config.displacement_noise;

        let m = M_C + M_P;
        let i_bc = 13.0 / 3.0 * M_C * H * H + M_P * (H + D_CM) * (H + D_CM);
        let i_dc = M_D * R * R;
        let i_dv = 1.5 * M_D * R * R;
        let i_dl = 0.5 * M_D * R * R;
        let sigma_dot = SPEED / R;
        let one = L::splat(1.0);

        // The radii of the front tyre's, the back tyre's and the centre of mass's paths
        // at the starting θ; all infinite when riding straight, their inverses 0.
        let tan_theta = math::tan(theta);
        let r_f = L::splat(WHEELBASE) / math::sin(theta).abs();
        let r_b = L::splat(WHEELBASE) / tan_theta.abs();
        let r_cm = (L::splat((WHEELBASE - C) * (WHEELBASE - C))
            + L::splat(WHEELBASE * WHEELBASE) / (tan_theta * tan_theta))
            .sqrt();
        let phi = omega + math::atan((displacement + w) / H);
        let (sin_phi, cos_phi) = math::sin_cos(phi);
        let curvature = (one / r_f + one / r_b) * (M_D * R) + L::splat(m * H) / r_cm;
        let omega_dot_dot = (sin_phi * (H * m * G)
            - cos_phi * (theta_dot * (i_dc * sigma_dot) + sign(theta) * SPEED * SPEED * curvature))
            / i_bc;
        let theta_dot_dot = (torque - omega_dot * i_dv * sigma_dot) / i_dl;

        let omega_dot = omega_dot + omega_dot_dot * DT;
        let omega = omega + omega_dot * DT;
        let theta_dot = theta_dot + theta_dot_dot * DT;
        let theta =
            (theta + theta_dot * DT).clamp(L::splat(-MAX_HANDLEBAR), L::splat(MAX_HANDLEBAR));

        let roll = SPEED * DT; // m per step, each tyre
        let (x_f, y_f) = front_tyre(x_b, y_b, psi);
        let heading = psi + theta + sign(psi + theta) * half_arc(roll, r_f);
        let (sin, cos) = math::sin_cos(heading);
        let (x_f, y_f) = (x_f + -sin * roll, y_f + cos * roll);
        let heading = psi + sign(psi) * half_arc(roll, r_b);
        let (sin, cos) = math::sin_cos(heading);
        let (x_b, y_b) = (x_b + -sin * roll, y_b + cos * roll);
        let length = ((x_f - x_b) * (x_f - x_b) + (y_f - y_b) * (y_f - y_b)).sqrt();
        let drifted = (length - WHEELBASE).abs().gt(L::splat(LENGTH_SLACK));
        let shortfall = L::splat(WHEELBASE) - length;
        let x_b = L::select(drifted, x_b + (x_b - x_f) * shortfall / length, x_b);
        let y_b = L::select(drifted, y_b + (y_b - y_f) * shortfall / length, y_b);
        let psi = frame_heading(x_f - x_b, y_f - y_b);
        let ridden = ridden + 1.0;
        state.copy_from_slice(&[omega, omega_dot, theta, theta_dot, x_b, y_b, psi, ridden]);

        let (xf, yf) = front_tyre(x_b, y_b, psi);
        let (gx, gy) = (0.0, self.config.goal_distance);
        let (east, north) = (xf - gx, yf - gy);
        let distance = (east * east + north * north).sqrt();
        let at_goal = distance.le(L::splat(self.config.goal_radius));
        let fallen = !omega.eq(omega) | omega.abs().gt(L::splat(FALLEN));
        let zero = L::splat(0.0);
        let steps_left = L::splat(EPISODE_STEPS as f64) - ridden;
        let steps_left = L::select(steps_left.gt(zero), steps_left, zero);
        let arrival = steps_left * (4.0 * SHAPING) + 0.01;
        let psi_g = self.angle_to_goal((xf, yf), psi);
        let riding = (L::splat(4.0) - psi_g * psi_g) * SHAPING;
        let reward = L::select(fallen, -one, L::select(at_goal, arrival, riding));
        LaneTransition {
            reward,
            terminated: fallen | at_goal,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_uncontrolled_bicycle_falls_and_a_tilt_grows() {
        let bike = Bicycle::new(BicycleConfig::default()).unwrap();
        let mut state = [0.01, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let mut steps = 0;
        loop {
            steps += 1;
            let t = bike.step(&mut state, &[0.0, 0.0], &[0.5]);
            if t.terminated {
                assert_eq!(t.reward, -1.0);
                break;
            }
            assert!(steps < 1000, "it should fall within 10 s");
        }
        assert!(state[0] > FALLEN, "it falls to the side it leaned to");
    }

    #[test]
    fn riding_straight_north_reaches_the_goal_and_heading_is_observed() {
        let mut observation = [0.0; 5];
        Bicycle::new(BicycleConfig::default())
            .unwrap()
            .observe(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.3], &mut observation);
        // The bearing is taken from the front tyre, a little west of the back one.
        assert!(
            (observation[4] + 0.3).abs() < 0.01,
            "the goal lies 0.3 rad to the right"
        );
        // Upright and straight: the front tyre starts 1.11 m north, within 10 m of a
        // goal 12 m away after a metre of riding.
        let bike = Bicycle::new(BicycleConfig {
            goal_distance: 12.0,
            ..BicycleConfig::default()
        })
        .unwrap();
        let mut state = [0.0; 8];
        let mut reached = None;
        for _ in 0..100 {
            let t = bike.step(&mut state, &[0.0, 0.0], &[0.5]);
            if t.terminated {
                reached = Some(t.reward);
                break;
            }
        }
        // The bonus counts the steps not ridden as ridden perfectly.
        let expected = 0.01 + 4.0 * 0.00004 * (10_000.0 - state[7]);
        assert_eq!(reached, Some(expected));
    }

    #[test]
    fn the_handlebar_stops_at_the_references_80_degrees() {
        let bike = Bicycle::new(BicycleConfig::default()).unwrap();
        let mut state = [0.0, 0.0, 1.39, 10.0, 0.0, 0.0, 0.0, 0.0];
        bike.step(&mut state, &[2.0, 0.0], &[0.5]);
        assert_eq!(state[2], 1.3963);
    }

    /// The change of heading in one step from `psi` with the handlebar held at `theta`.
    fn turn(psi: f64, theta: f64) -> f64 {
        let bike = Bicycle::new(BicycleConfig::default()).unwrap();
        let mut state = [0.0, 0.0, theta, 0.0, 0.0, 0.0, psi, 0.0];
        bike.step(&mut state, &[0.0, 0.0], &[0.5]);
        assert_eq!(state[2], theta, "no torque, no tilt: the handlebar stays");
        state[6] - psi
    }

    #[test]
    fn the_frame_turns_as_its_tyres_roll_not_at_v_tan_theta_over_l() {
        // The front tyre rolls along ψ + θ and drags the frame round: 0.023 rad at
        // θ = 1.204, where ψ̇ = v tan θ / l would turn it by 0.065.
        let turned = turn(0.1, 1.204);
        assert!((turned - 0.02302).abs() < 1e-5, "{turned}");
        assert!((SPEED * DT * 1.204f64.tan() / WHEELBASE - 0.065).abs() < 1e-3);
        // The arcsine terms take the signs of ψ + θ and of ψ, as in bike.c: heading
        // east of north or west of it turns a left-steered bicycle by different amounts.
        assert!((turn(-0.1, 1.204) - 0.02468).abs() < 1e-5);
        assert!((turn(0.0, 1.204) - 0.02385).abs() < 1e-5);
    }

    #[test]
    fn riding_in_circles_keeps_the_heading_within_a_half_turn_either_way() {
        let bike = Bicycle::new(BicycleConfig {
            goal_distance: 1e6,
            ..BicycleConfig::default()
        })
        .unwrap();
        let mut state = [0.0, 0.0, 1.2, 0.0, 0.0, 0.0, 3.0, 0.0];
        for _ in 0..2000 {
            bike.step(&mut state, &[0.0, 0.0], &[0.5]);
            assert!(state[6].abs() <= PI, "{state:?}");
            // Hold it upright and steered: only the kinematics run.
            state[..4].copy_from_slice(&[0.0, 0.0, 1.2, 0.0]);
        }
    }
}
