//! Finite-difference gradient ascent with a batched backtracking line search.
//!
//! PEGASUS makes V̂ deterministic, so a difference quotient measures the slope rather
//! than noise, and a line search can compare trial points exactly. Each iteration
//! costs two batches:
//!
//! 1. **Gradient.** Central differences `gᵢ = (V̂(θ + hᵢeᵢ) − V̂(θ − hᵢeᵢ)) / 2hᵢ`
//!    (2n evaluations) or forward ones (n), with the relative step
//!    `hᵢ = h · max(|θᵢ|, 1)`.
//! 2. **Direction.** With `quasi_newton` (the default), `d = H g` where `H` is the
//!    BFGS approximation of the inverse Hessian of −V̂, updated from the steps and
//!    gradient changes (skipped when the curvature condition fails, so `H` stays
//!    positive definite); otherwise, or when `H g` is not an ascent direction, the
//!    gradient scaled to the last step length.
//! 3. **Line search.** The trial points `θ + α d` for `α = s·2², s·2, s, s/2, …`
//!    (`trials` of them, `s` = 1) evaluated in one batch. The best trial meeting
//!    Armijo's condition `V̂(θ + αd) ≥ V̂(θ) + c·α·gᵀd` is taken, else the best trial
//!    that improves at all. When none improves, a quasi-Newton direction is replaced
//!    by the gradient.
//!
//! A failed search along the gradient means the gradient itself may be off by O(h²),
//! so `h` shrinks fourfold (to 10⁻⁷ at least) and the trial steps move closer.
//! Stops when the gradient is zero (a flat optimum of a piecewise-constant V̂, say),
//! or when no step along the gradient improves with `h` at its floor or the step
//! below `min_step`.

use serde::{Deserialize, Serialize};

use crate::Optimizer;
use crate::validate::{Check, MAX_TRIALS, StateError, real};

/// Central or forward differences.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// `(V̂(θ + h) − V̂(θ − h)) / 2h`: 2n evaluations, error O(h²).
    Central,
    /// `(V̂(θ + h) − V̂(θ)) / h`: n evaluations, error O(h).
    Forward,
}

/// Hyperparameters of [`FiniteDifference`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteDifferenceConfig {
    /// Difference scheme (default central).
    pub scheme: Scheme,
    /// Relative difference step `h` (default 0.01).
    pub rel_step: f64,
    /// Length of the first step along the gradient, in parameter units (default 1).
    pub initial_step: f64,
    /// Trial steps per line search (default 8: from 4s down to s/32).
    pub trials: usize,
    /// BFGS directions rather than plain gradient ascent (default true).
    pub quasi_newton: bool,
    /// Armijo's sufficient-increase constant `c` (default 10⁻⁴).
    pub armijo: f64,
    /// Converged once the step length falls below this (default 10⁻¹²).
    pub min_step: f64,
}

impl Default for FiniteDifferenceConfig {
    fn default() -> Self {
        FiniteDifferenceConfig {
            scheme: Scheme::Central,
            rel_step: 0.01,
            initial_step: 1.0,
            trials: 8,
            quasi_newton: true,
            armijo: 1e-4,
            min_step: 1e-12,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum Phase {
    /// Measure the gradient at `x`.
    Gradient,
    /// Search along `direction`, whose directional derivative is `slope`.
    LineSearch {
        direction: Vec<f64>,
        slope: f64,
        quasi_newton: bool,
    },
}

/// Finite-difference gradient ascent; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteDifference {
    config: FiniteDifferenceConfig,
    start: Vec<f64>,
    x: Vec<f64>,
    #[serde(with = "crate::real::option")]
    fx: Option<f64>,
    /// The gradient at `x`, once measured.
    gradient: Option<Vec<f64>>,
    /// Where the last accepted step started, and the gradient there.
    previous: Option<(Vec<f64>, Vec<f64>)>,
    /// BFGS inverse Hessian of −V̂, row-major; `None` until the first update.
    inverse_hessian: Option<Vec<f64>>,
    /// The best difference point seen that beat the iterate of its time: where the
    /// search restarts rather than declare convergence below it.
    best_probe: Option<(Vec<f64>, f64)>,
    rel_step: f64,
    /// Length of the last accepted step, for scaling gradient directions.
    step_length: f64,
    /// Multiplier of the trial steps.
    scale: f64,
    phase: Phase,
    pending: usize,
    note: String,
    converged: Option<String>,
}

/// The finest relative difference step: below it rounding error swamps the quotient.
const MIN_REL_STEP: f64 = 1e-7;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl FiniteDifference {
    /// Ascent from `start`.
    pub fn new(start: Vec<f64>, config: FiniteDifferenceConfig) -> FiniteDifference {
        FiniteDifference {
            rel_step: config.rel_step,
            step_length: config.initial_step,
            scale: 1.0,
            config,
            x: start.clone(),
            start,
            fx: None,
            gradient: None,
            previous: None,
            inverse_hessian: None,
            best_probe: None,
            phase: Phase::Gradient,
            pending: 0,
            note: String::new(),
            converged: None,
        }
    }

    fn difference_steps(&self) -> Vec<f64> {
        self.x
            .iter()
            .map(|xi| self.rel_step * xi.abs().max(1.0))
            .collect()
    }

    fn gradient_points(&self) -> Vec<Vec<f64>> {
        let mut points = Vec::new();
        if self.fx.is_none() {
            points.push(self.x.clone());
        }
        for (i, hi) in self.difference_steps().into_iter().enumerate() {
            let mut plus = self.x.clone();
            plus[i] += hi;
            points.push(plus);
            if self.config.scheme == Scheme::Central {
                let mut minus = self.x.clone();
                minus[i] -= hi;
                points.push(minus);
            }
        }
        points
    }

    /// Trial step multipliers of one line search, longest first.
    fn trial_steps(&self) -> Vec<f64> {
        (0..self.config.trials)
            .map(|j| self.scale * 2f64.powi(2 - j as i32))
            .collect()
    }

    /// The gradient, scaled to the last step length.
    fn gradient_direction(&self, gradient: &[f64]) -> Vec<f64> {
        let norm = dot(gradient, gradient).sqrt();
        gradient
            .iter()
            .map(|g| g * self.step_length / norm)
            .collect()
    }

    /// The BFGS update of the inverse Hessian of −V̂ from the step `s` and the change
    /// `y` of −V̂'s gradient; skipped unless `yᵀs > 0` (the curvature condition).
    fn update_inverse_hessian(&mut self, s: &[f64], y: &[f64]) {
        let n = s.len();
        let ys = dot(y, s);
        let threshold = 1e-12 * dot(y, y).sqrt() * dot(s, s).sqrt();
        if ys.is_nan() || ys <= threshold {
            return;
        }
        let h = self.inverse_hessian.get_or_insert_with(|| {
            // Shanno's scaling of the first approximation.
            let gamma = ys / dot(y, y);
            let mut h = vec![0.0; n * n];
            for i in 0..n {
                h[i * n + i] = gamma;
            }
            h
        });
        let rho = 1.0 / ys;
        // H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ, expanded.
        let hy: Vec<f64> = (0..n).map(|i| dot(&h[i * n..(i + 1) * n], y)).collect();
        let yhy = dot(y, &hy);
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] +=
                    -rho * (hy[i] * s[j] + s[i] * hy[j]) + (rho * rho * yhy + rho) * s[i] * s[j];
            }
        }
    }

    /// Keeps the best of the difference points `values` (laid out as
    /// [`FiniteDifference::gradient_points`] lays them out, after the centre) if it beats
    /// the iterate's `fx` and every point kept before.
    fn remember_best_probe(&mut self, values: &[f64], h: &[f64], fx: f64) {
        let central = self.config.scheme == Scheme::Central;
        let kept = self.best_probe.as_ref().map_or(fx, |(_, v)| v.max(fx));
        let best = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite() && **v > kept)
            .fold(None, |best: Option<(usize, f64)>, (k, &v)| match best {
                Some((_, bv)) if bv >= v => best,
                _ => Some((k, v)),
            });
        if let Some((k, value)) = best {
            let (i, sign) = match central {
                true => (k / 2, if k % 2 == 0 { 1.0 } else { -1.0 }),
                false => (k, 1.0),
            };
            let mut point = self.x.clone();
            point[i] += sign * h[i];
            self.best_probe = Some((point, value));
        }
    }

    /// If a difference point beat the iterate (`fx`), moves there with fresh settings
    /// and returns true: the search ends only where nothing it evaluated was better,
    /// so the value it converges at is the value of its result.
    fn restart_from_best_probe(&mut self, fx: f64) -> bool {
        match self.best_probe.take() {
            Some((point, value)) if value > fx => {
                self.x = point;
                self.fx = Some(value);
                self.previous = None;
                self.inverse_hessian = None;
                self.gradient = None;
                self.rel_step = self.config.rel_step;
                self.scale = 1.0;
                self.phase = Phase::Gradient;
                self.note = format!("restart from a better difference point, V̂ = {value}");
                true
            }
            _ => false,
        }
    }

    fn tell_gradient(&mut self, values: &[f64]) {
        let (fx, rest) = match self.fx {
            Some(fx) => (fx, values),
            None => (values[0], &values[1..]),
        };
        self.fx = Some(fx);
        let h = self.difference_steps();
        let central = self.config.scheme == Scheme::Central;
        let gradient: Vec<f64> = h
            .iter()
            .enumerate()
            .map(|(i, hi)| {
                let (plus, minus) = if central {
                    (rest[2 * i], rest[2 * i + 1])
                } else {
                    (rest[i], f64::NAN)
                };
                // A side that failed (−∞) falls back to the one-sided quotient.
                match (plus.is_finite(), minus.is_finite()) {
                    (true, true) => (plus - minus) / (2.0 * hi),
                    (true, false) => (plus - fx) / hi,
                    (false, true) => (fx - minus) / hi,
                    (false, false) => 0.0,
                }
            })
            .collect();
        self.remember_best_probe(rest, &h, fx);
        let norm = dot(&gradient, &gradient).sqrt();
        if norm == 0.0 || !norm.is_finite() {
            let what = if norm == 0.0 { "zero" } else { "not finite" };
            if self.restart_from_best_probe(fx) {
                return;
            }
            self.converged = Some(format!(
                "converged: the finite-difference gradient is {what} at V̂ = {fx}"
            ));
            self.note = format!("gradient {what}");
            return;
        }
        if self.config.quasi_newton
            && let Some((x_prev, g_prev)) = self.previous.take()
        {
            let s: Vec<f64> = self.x.iter().zip(&x_prev).map(|(a, b)| a - b).collect();
            let y: Vec<f64> = g_prev.iter().zip(&gradient).map(|(a, b)| a - b).collect();
            self.update_inverse_hessian(&s, &y);
        }
        let quasi_newton_direction = self.inverse_hessian.as_ref().map(|h| {
            let n = gradient.len();
            (0..n)
                .map(|i| dot(&h[i * n..(i + 1) * n], &gradient))
                .collect::<Vec<f64>>()
        });
        let (direction, quasi_newton) = match quasi_newton_direction {
            Some(d) if dot(&d, &gradient) > 0.0 => (d, true),
            _ => (self.gradient_direction(&gradient), false),
        };
        self.note = format!("gradient ‖g‖ = {norm:.6e} with h = {:.3e}", self.rel_step);
        self.phase = Phase::LineSearch {
            slope: dot(&direction, &gradient),
            direction,
            quasi_newton,
        };
        self.gradient = Some(gradient);
    }

    fn tell_line_search(
        &mut self,
        values: &[f64],
        direction: Vec<f64>,
        slope: f64,
        quasi_newton: bool,
    ) {
        let fx = self.fx.expect("the gradient phase set V̂(θ)");
        let steps = self.trial_steps();
        let best = |admissible: &dyn Fn(usize, f64) -> bool| {
            values
                .iter()
                .enumerate()
                .filter(|&(j, &v)| admissible(j, v))
                .fold(None, |best: Option<(usize, f64)>, (j, &v)| match best {
                    Some((_, bv)) if bv >= v => best,
                    _ => Some((j, v)),
                })
        };
        let armijo = best(&|j, v| v >= fx + self.config.armijo * steps[j] * slope);
        let improving = best(&|_, v| v > fx);
        let gradient = self
            .gradient
            .take()
            .expect("the gradient phase measured it");
        if let Some((j, value)) = armijo.or(improving) {
            let alpha = steps[j];
            self.previous = Some((self.x.clone(), gradient));
            for (x, d) in self.x.iter_mut().zip(&direction) {
                *x += alpha * d;
            }
            self.step_length = alpha * dot(&direction, &direction).sqrt();
            self.fx = Some(value);
            self.scale = 1.0;
            self.phase = Phase::Gradient;
            self.note = format!("step {:.3e} to V̂ = {value}", self.step_length);
        } else if quasi_newton {
            // The quasi-Newton model misled: forget it and search along the gradient.
            self.inverse_hessian = None;
            let direction = self.gradient_direction(&gradient);
            self.phase = Phase::LineSearch {
                slope: dot(&direction, &gradient),
                direction,
                quasi_newton: false,
            };
            self.gradient = Some(gradient);
            self.note = "no quasi-Newton trial improved; trying the gradient".into();
        } else if (self.rel_step <= MIN_REL_STEP
            || self.scale * self.step_length < self.config.min_step)
            && !self.restart_from_best_probe(fx)
        {
            self.converged = Some(format!(
                "converged: no step along the gradient improves V̂ = {fx} (h = {:.1e})",
                self.rel_step
            ));
            self.note = "no trial improved".into();
        } else {
            // The gradient may be off by O(h²): measure it again, finer, and search closer.
            self.scale = steps[steps.len() - 1] / 2.0;
            self.rel_step = (self.rel_step / 4.0).max(MIN_REL_STEP);
            self.phase = Phase::Gradient;
            self.note = format!(
                "no trial improved; scale ← {:.3e}, h ← {:.3e}",
                self.scale, self.rel_step
            );
        }
    }
}

impl FiniteDifference {
    /// Checks every field of a loaded state (see
    /// [`AnyOptimizer::validate`](crate::AnyOptimizer::validate)'s rule): every point,
    /// gradient and direction has n finite entries, the inverse Hessian is n × n,
    /// finite and symmetric, the steps are positive, and the phase agrees with what
    /// it needs (a line search has its gradient and V̂(θ); a quasi-Newton one its
    /// inverse Hessian).
    pub fn validate(&self) -> Result<(), StateError> {
        let check = Check::new("fd");
        let n = self.start.len();
        check.finite("start", &self.start)?;

        let config = &self.config;
        check.positive("config.rel_step", config.rel_step)?;
        check.positive("config.initial_step", config.initial_step)?;
        if config.trials == 0 {
            return check.out_of_range("config.trials", 0, "at least 1");
        }
        check.at_most(
            "config.trials",
            config.trials as u64,
            MAX_TRIALS as u64,
            "number of trial steps",
        )?;
        check.batch("config.trials", config.trials, n)?;
        if !(config.armijo.is_finite() && (0.0..1.0).contains(&config.armijo)) {
            return check.out_of_range("config.armijo", config.armijo, "in [0, 1)");
        }
        check.non_negative("config.min_step", config.min_step)?;

        check.point("x", &self.x, n)?;
        if let Some(fx) = self.fx {
            check.value("fx", fx)?;
        }
        if let Some(g) = &self.gradient {
            check.point("gradient", g, n)?;
        }
        if let Some((x, g)) = &self.previous {
            check.point("previous[0]", x, n)?;
            check.point("previous[1]", g, n)?;
        }
        if let Some(h) = &self.inverse_hessian {
            if !config.quasi_newton {
                return check.inconsistent(
                    "inverse_hessian",
                    "is kept, but `config.quasi_newton` is false",
                );
            }
            check.square("inverse_hessian", h, n)?;
            check.symmetric("inverse_hessian", h, n)?;
        }
        if let Some((point, value)) = &self.best_probe {
            check.point("best_probe[0]", point, n)?;
            check.finite_value("best_probe[1]", *value)?;
        }
        check.positive("rel_step", self.rel_step)?;
        // h starts at `config.rel_step` and only shrinks, fourfold, to the floor.
        let (lowest_h, largest_h) = (
            config.rel_step.min(MIN_REL_STEP),
            config.rel_step.max(MIN_REL_STEP),
        );
        if !(lowest_h..=largest_h).contains(&self.rel_step) {
            return check.out_of_range(
                "rel_step",
                self.rel_step,
                format!(
                    "between `config.rel_step` and the floor {MIN_REL_STEP:e} ({} … {})",
                    real(lowest_h),
                    real(largest_h)
                ),
            );
        }
        check.positive("step_length", self.step_length)?;
        check.positive("scale", self.scale)?;
        if self.scale > 1.0 {
            return check.out_of_range("scale", self.scale, "at most 1 (it only shrinks)");
        }

        match &self.phase {
            Phase::Gradient => {
                if self.gradient.is_some() {
                    return check.inconsistent(
                        "phase",
                        "is the gradient phase, which measures the gradient afresh, but \
                         `gradient` is kept",
                    );
                }
            }
            Phase::LineSearch {
                direction,
                slope,
                quasi_newton,
            } => {
                check.point("phase.direction", direction, n)?;
                check.finite_value("phase.slope", *slope)?;
                if self.gradient.is_none() {
                    return check.inconsistent("gradient", "is missing in the line-search phase");
                }
                if self.fx.is_none() {
                    return check.inconsistent("fx", "is missing in the line-search phase");
                }
                if *quasi_newton && self.inverse_hessian.is_none() {
                    return check.inconsistent(
                        "phase.quasi_newton",
                        "is true, but there is no `inverse_hessian`",
                    );
                }
            }
        }
        let largest_batch = (2 * n + 1).max(config.trials);
        check.at_most(
            "pending",
            self.pending as u64,
            largest_batch as u64,
            "batch (2n + 1 difference points, or the trials)",
        )?;
        check.text("note", &self.note)?;
        if let Some(reason) = &self.converged {
            check.text("converged", reason)?;
        }
        Ok(())
    }
}

impl Optimizer for FiniteDifference {
    fn name(&self) -> &'static str {
        "fd"
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let batch: Vec<Vec<f64>> = match &self.phase {
            Phase::Gradient => self.gradient_points(),
            Phase::LineSearch { direction, .. } => self
                .trial_steps()
                .into_iter()
                .map(|a| {
                    self.x
                        .iter()
                        .zip(direction)
                        .map(|(x, d)| x + a * d)
                        .collect()
                })
                .collect(),
        };
        self.pending = batch.len();
        batch
    }

    fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.pending, "tell follows ask");
        match std::mem::replace(&mut self.phase, Phase::Gradient) {
            Phase::Gradient => self.tell_gradient(values),
            Phase::LineSearch {
                direction,
                slope,
                quasi_newton,
            } => self.tell_line_search(values, direction, slope, quasi_newton),
        }
    }

    fn converged(&self) -> Option<String> {
        self.converged.clone()
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}
