//! Finite-difference ascent: BFGS directions, a batched line search that expands and
//! contracts, a ladder of difference steps, and restarts from perturbed points.
//!
//! PEGASUS makes V̂ deterministic, so a difference quotient measures the slope rather
//! than noise, and a line search can compare trial points exactly. Each iteration
//! costs two batches:
//!
//! 1. **Gradient.** Central differences `gᵢ = (V̂(θ + hᵢeᵢ) − V̂(θ − hᵢeᵢ)) / 2hᵢ`
//!    (2n evaluations) or forward ones (n), with `hᵢ = h · max(|θᵢ|, 1)`. A gradient
//!    is measured only at a new point or with a new `h`, never twice the same.
//! 2. **Line search**, one batch of two families of trials (Nocedal & Wright,
//!    *Numerical Optimization*, 2nd ed., §3.1 and §6.1):
//!    - along the BFGS direction `d = H g` (`H` the inverse-Hessian approximation of
//!      −V̂, Shanno-scaled at its first update, updated only when `yᵀs > 0`):
//!      `θ + α d` for `α = 2, 1, ½, ¼`;
//!    - along the gradient: steps of length `r·4, r·2, r, r/2, r/4, r/8`, where `r`
//!      is the length of the last accepted step (at first `initial_step`).
//!
//!    The best trial meeting Armijo's condition `V̂(θ + p) ≥ V̂(θ) + c·gᵀp` is taken,
//!    else the best that improves at all, unless a difference point of the gradient
//!    batch beats them all: then the search moves there (a piecewise-constant V̂,
//!    a discrete-action policy's, often has its best point among them). Since `r` follows the accepted step, the
//!    search grows fourfold per iteration while the longest trial wins and shrinks
//!    when a short one does: steps of 10⁻³ and 10³ are a few iterations apart, which
//!    is what an objective spanning many orders of magnitude (an open-loop unstable
//!    system from a zero gain, V̂ ≈ −10²²) needs. When a gradient step beats the BFGS
//!    trials, `H` is forgotten and rebuilt from the next pair of steps, so that a
//!    model fitted across orders of magnitude does not keep misleading.
//!
//! When no trial improves, the search goes on along the gradient with the next,
//! shorter six lengths (the gradient is not measured again), down to a thousandth of
//! the difference step, below which the measured slope says nothing. Then the gradient itself is suspect: `h` moves along a
//! ladder (`h₀, h₀/10, …, h₀/10⁴`, then `10h₀, 100h₀` for a V̂ that is flat at fine
//! scales, such as a discrete-action policy's), `H` is reset, and the gradient is
//! measured afresh. When every rung fails at the same point it is a local optimum as
//! far as differences can tell: the search restarts from the best point perturbed by
//! `N(0, σᵢ²)`, `σᵢ = max(|θᵢ|, initial_step)/10`, up to `restarts` times, and then
//! stops with the reason.

use serde::{Deserialize, Serialize};

use crate::Optimizer;
use crate::random::Random;
use crate::validate::{Check, StateError};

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
    /// Relative difference step `h₀`, the ladder's first rung (default 0.01).
    pub rel_step: f64,
    /// Length of the first step along the gradient, in parameter units (default 1).
    pub initial_step: f64,
    /// BFGS directions besides the gradient's (default true).
    pub quasi_newton: bool,
    /// Armijo's sufficient-increase constant `c` (default 10⁻⁴).
    pub armijo: f64,
    /// Restarts from a perturbed best point after the ladder is exhausted (default 3).
    pub restarts: usize,
    /// Seed of the restart perturbations.
    pub seed: u64,
}

impl Default for FiniteDifferenceConfig {
    fn default() -> Self {
        FiniteDifferenceConfig {
            scheme: Scheme::Central,
            rel_step: 0.01,
            initial_step: 1.0,
            quasi_newton: true,
            armijo: 1e-4,
            restarts: 3,
            seed: 0,
        }
    }
}

/// BFGS trial multipliers α of `d = H g`.
const NEWTON_TRIALS: [f64; 4] = [2.0, 1.0, 0.5, 0.25];
/// Gradient trials per batch: lengths `r·2^(2 − j)` for the batch's six `j`.
const GRADIENT_TRIALS: usize = 6;
/// A step shorter than this, relative to `max(‖θ‖, 1)`, cannot move θ measurably.
const SHORTEST_STEP: f64 = 1e-13;
/// The finest and coarsest relative difference steps on the ladder.
const H_RANGE: (f64, f64) = (1e-9, 1.0);

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum Phase {
    /// Measure the gradient at `x` with the current rung's `h`.
    Gradient,
    /// Search from `x`: the gradient trials of batch `shrink` (0 the first), and the
    /// BFGS direction (first batch only).
    LineSearch {
        newton: Option<Vec<f64>>,
        shrink: u32,
        /// The best difference point, if it beat `x`: the step taken when it beats
        /// every trial (on a piecewise-constant V̂ it often does).
        probe: Option<(Vec<f64>, f64)>,
    },
}

/// Finite-difference ascent; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteDifference {
    config: FiniteDifferenceConfig,
    start: Vec<f64>,
    x: Vec<f64>,
    #[serde(with = "crate::real::option")]
    fx: Option<f64>,
    /// The gradient at `x`, measured with the current rung.
    gradient: Option<Vec<f64>>,
    /// Where the last accepted step started, and the gradient there (for BFGS).
    previous: Option<(Vec<f64>, Vec<f64>)>,
    /// BFGS inverse Hessian of −V̂, row-major; `None` until the first update.
    inverse_hessian: Option<Vec<f64>>,
    /// The rung of the difference-step ladder in use.
    rung: usize,
    /// Rungs that failed in a row at this `x` (the ladder is exhausted at its length).
    failed_rungs: usize,
    /// Length of the last accepted step: where the gradient trials centre.
    radius: f64,
    /// The best point of this search and the searches before, and its value.
    best: Option<(Vec<f64>, f64)>,
    restarts_done: usize,
    random: Random,
    phase: Phase,
    pending: usize,
    note: String,
    converged: Option<String>,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// The relative difference steps, in the order rungs are tried.
fn ladder(h0: f64) -> Vec<f64> {
    let others = [1e-1, 1e-2, 1e-3, 1e-4, 10.0, 100.0]
        .iter()
        .map(|f| f * h0)
        .filter(|h| (H_RANGE.0..=H_RANGE.1).contains(h));
    std::iter::once(h0).chain(others).collect()
}

impl FiniteDifference {
    /// Ascent from `start`.
    pub fn new(start: Vec<f64>, config: FiniteDifferenceConfig) -> FiniteDifference {
        FiniteDifference {
            radius: config.initial_step,
            random: Random::new(config.seed),
            config,
            x: start.clone(),
            start,
            fx: None,
            gradient: None,
            previous: None,
            inverse_hessian: None,
            rung: 0,
            failed_rungs: 0,
            best: None,
            restarts_done: 0,
            phase: Phase::Gradient,
            pending: 0,
            note: String::new(),
            converged: None,
        }
    }

    fn rel_step(&self) -> f64 {
        ladder(self.config.rel_step)[self.rung]
    }

    fn difference_steps(&self) -> Vec<f64> {
        let h = self.rel_step();
        self.x.iter().map(|xi| h * xi.abs().max(1.0)).collect()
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

    /// The steps `p` of one line-search batch, BFGS trials first.
    fn trial_steps(&self, newton: Option<&[f64]>, shrink: u32) -> Vec<Vec<f64>> {
        let gradient = self.gradient.as_deref().unwrap_or(&[]);
        let unit = 1.0 / norm(gradient);
        let mut steps: Vec<Vec<f64>> = newton
            .map(|d| {
                NEWTON_TRIALS
                    .iter()
                    .map(|a| d.iter().map(|di| a * di).collect())
                    .collect()
            })
            .unwrap_or_default();
        let first = shrink as usize * GRADIENT_TRIALS;
        for j in first..first + GRADIENT_TRIALS {
            let length = self.gradient_length(j) * unit;
            steps.push(gradient.iter().map(|g| length * g).collect());
        }
        steps
    }

    /// The length of gradient trial `j` counted over the batches at one point:
    /// `r·2^(2 − j)`, six to a batch.
    fn gradient_length(&self, j: usize) -> f64 {
        self.radius * 2f64.powi(2 - j.min(i32::MAX as usize / 2) as i32)
    }

    /// Whether the next gradient batch after `shrink` would still resolve anything
    /// the gradient measured: its steps stay above a thousandth of the difference
    /// step (and above what can move θ at all). A radius below 2¹⁰²⁴ over a floor
    /// above 10⁻¹³ stops this within 178 batches.
    fn can_shrink(&self, shrink: u32) -> bool {
        let next = self.gradient_length((shrink as usize + 1) * GRADIENT_TRIALS);
        next > SHORTEST_STEP.max(self.rel_step() * 1e-3) * norm(&self.x).max(1.0)
    }

    /// The BFGS update of the inverse Hessian of −V̂ from the step `s` and the change
    /// `y` of −V̂'s gradient; skipped unless `yᵀs > 0` (the curvature condition).
    fn update_inverse_hessian(&mut self, s: &[f64], y: &[f64]) {
        let n = s.len();
        let ys = dot(y, s);
        let threshold = 1e-12 * norm(y) * norm(s);
        if ys.is_nan() || ys <= threshold {
            return;
        }
        let h = self.inverse_hessian.get_or_insert_with(|| {
            // Shanno's scaling of the first approximation (Nocedal & Wright, eq. 6.20).
            let gamma = ys / dot(y, y);
            let mut h = vec![0.0; n * n];
            for i in 0..n {
                h[i * n + i] = gamma;
            }
            h
        });
        let rho = 1.0 / ys;
        // H ← (I − ρ s yᵀ) H (I − ρ y sᵀ) + ρ s sᵀ, expanded (eq. 6.17).
        let hy: Vec<f64> = (0..n).map(|i| dot(&h[i * n..(i + 1) * n], y)).collect();
        let yhy = dot(y, &hy);
        for i in 0..n {
            for j in 0..n {
                h[i * n + j] +=
                    -rho * (hy[i] * s[j] + s[i] * hy[j]) + (rho * rho * yhy + rho) * s[i] * s[j];
            }
        }
        if h.iter().any(|v| !v.is_finite()) {
            self.inverse_hessian = None;
        }
    }

    /// Keeps `(point, value)` if it is the best seen.
    fn remember(&mut self, point: &[f64], value: f64) {
        if value.is_finite() && self.best.as_ref().is_none_or(|(_, b)| value > *b) {
            self.best = Some((point.to_vec(), value));
        }
    }

    /// The best of the gradient batch's points (laid out as
    /// [`FiniteDifference::gradient_points`] lays them out, after the centre), kept
    /// as the best point seen if it is, and returned if it beats `fx`.
    fn best_difference(&mut self, values: &[f64], h: &[f64], fx: f64) -> Option<(Vec<f64>, f64)> {
        let central = self.config.scheme == Scheme::Central;
        let best = values
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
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
            self.remember(&point, value);
            return (value > fx).then_some((point, value));
        }
        None
    }

    /// Every rung failed at `x`: restart from the best point perturbed, or stop.
    fn exhausted(&mut self, why: &str) {
        let fx = self.fx.unwrap_or(f64::NEG_INFINITY);
        if self.restarts_done >= self.config.restarts {
            let best = self.best.as_ref().map_or(fx, |(_, v)| *v);
            self.converged = Some(format!(
                "converged: {why} at V̂ = {fx} for any difference step h in [{}]; after {} \
                 restarts the best V̂ is {best}",
                ladder(self.config.rel_step)
                    .iter()
                    .map(|h| format!("{h:.0e}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                self.restarts_done
            ));
            self.note = format!("{why}; stopping");
            return;
        }
        self.restarts_done += 1;
        let centre = self.best.as_ref().map_or(&self.x, |(p, _)| p).clone();
        let initial = self.config.initial_step;
        self.x = centre
            .iter()
            .map(|c| c + c.abs().max(initial) / 10.0 * self.random.normal())
            .collect();
        self.fx = None;
        self.gradient = None;
        self.previous = None;
        self.inverse_hessian = None;
        self.rung = 0;
        self.failed_rungs = 0;
        self.radius = initial;
        self.phase = Phase::Gradient;
        self.note = format!(
            "{why}; restart {} from a perturbed best point",
            self.restarts_done
        );
    }

    /// The gradient at `x` failed (zero, not finite, or no step along it improves):
    /// try the next rung, with a fresh model.
    fn next_rung(&mut self, why: &str) {
        self.failed_rungs += 1;
        self.gradient = None;
        self.inverse_hessian = None;
        self.previous = None;
        self.phase = Phase::Gradient;
        let rungs = ladder(self.config.rel_step).len();
        if self.failed_rungs >= rungs {
            self.exhausted(why);
            return;
        }
        self.rung = (self.rung + 1) % rungs;
        self.note = format!("{why}; h ← {:.1e}", self.rel_step());
    }

    fn tell_gradient(&mut self, values: &[f64]) {
        let (fx, rest) = match self.fx {
            Some(fx) => (fx, values),
            None => (values[0], &values[1..]),
        };
        self.fx = Some(fx);
        self.remember(&self.x.clone(), fx);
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
        let probe = self.best_difference(rest, &h, fx);
        let size = norm(&gradient);
        if size == 0.0 || !size.is_finite() || !fx.is_finite() {
            let what = match (fx.is_finite(), size == 0.0) {
                (false, _) => "V̂ is not finite",
                (true, true) => "the gradient is zero",
                (true, false) => "the gradient is not finite",
            };
            self.next_rung(what);
            return;
        }
        if self.config.quasi_newton
            && let Some((x_prev, g_prev)) = self.previous.take()
        {
            let s: Vec<f64> = self.x.iter().zip(&x_prev).map(|(a, b)| a - b).collect();
            let y: Vec<f64> = g_prev.iter().zip(&gradient).map(|(a, b)| a - b).collect();
            self.update_inverse_hessian(&s, &y);
        }
        let n = gradient.len();
        let newton = self.inverse_hessian.as_ref().and_then(|h| {
            let d: Vec<f64> = (0..n)
                .map(|i| dot(&h[i * n..(i + 1) * n], &gradient))
                .collect();
            (dot(&d, &gradient) > 0.0 && d.iter().all(|v| v.is_finite())).then_some(d)
        });
        self.note = format!("gradient ‖g‖ = {size:.6e} with h = {:.1e}", self.rel_step());
        self.gradient = Some(gradient);
        self.phase = Phase::LineSearch {
            newton,
            shrink: 0,
            probe,
        };
    }

    fn tell_line_search(
        &mut self,
        values: &[f64],
        newton: Option<Vec<f64>>,
        shrink: u32,
        probe: Option<(Vec<f64>, f64)>,
    ) {
        let fx = self.fx.expect("the gradient phase set V̂(θ)");
        let gradient = self
            .gradient
            .clone()
            .expect("the gradient phase measured it");
        let steps = self.trial_steps(newton.as_deref(), shrink);
        let newton_trials = if newton.is_some() {
            NEWTON_TRIALS.len()
        } else {
            0
        };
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
        let armijo = |j: usize, v: f64| v >= fx + self.config.armijo * dot(&gradient, &steps[j]);
        let chosen = best(&|j, v| v > fx && armijo(j, v)).or(best(&|_, v| v > fx));
        let probe_wins = probe
            .as_ref()
            .is_some_and(|(_, p)| chosen.is_none_or(|(_, v)| *p > v));
        if let (true, Some((point, value))) = (probe_wins, probe) {
            let start = self.x.clone();
            let step: Vec<f64> = point.iter().zip(&start).map(|(a, b)| a - b).collect();
            self.x = point;
            self.previous = Some((start, gradient));
            self.radius = self.radius.max(norm(&step));
            self.inverse_hessian = None;
            self.fx = Some(value);
            self.gradient = None;
            self.failed_rungs = 0;
            self.phase = Phase::Gradient;
            self.note = format!("to the best difference point, V̂ = {value}");
        } else if let Some((j, value)) = chosen {
            let step = &steps[j];
            let start = self.x.clone();
            for (x, p) in self.x.iter_mut().zip(step) {
                *x += p;
            }
            self.remember(&self.x.clone(), value);
            self.previous = Some((start, gradient));
            self.radius = norm(step);
            if j >= newton_trials && newton_trials > 0 {
                // The gradient beat the model: rebuild it from the next steps.
                self.inverse_hessian = None;
            }
            self.fx = Some(value);
            self.gradient = None;
            self.failed_rungs = 0;
            self.phase = Phase::Gradient;
            let along = if j < newton_trials {
                "BFGS"
            } else {
                "gradient"
            };
            self.note = format!("{along} step {:.3e} to V̂ = {value}", self.radius);
        } else if self.can_shrink(shrink) {
            self.phase = Phase::LineSearch {
                newton: None,
                shrink: shrink + 1,
                probe: None,
            };
            let next = self.gradient_length((shrink as usize + 1) * GRADIENT_TRIALS);
            self.note = format!("no trial improved; shorter steps from {next:.1e}");
        } else {
            self.next_rung("no step along the gradient improves");
        }
    }
}

impl FiniteDifference {
    /// Checks every field of a loaded state (see
    /// [`AnyOptimizer::validate`](crate::AnyOptimizer::validate)'s rule): every point,
    /// gradient and direction has n finite entries, the inverse Hessian is n × n,
    /// finite and symmetric, the steps are positive, the rung is on the ladder, the
    /// restarts within their number, and the phase agrees with what it needs (a line
    /// search has a nonzero gradient and V̂(θ)).
    pub fn validate(&self) -> Result<(), StateError> {
        let check = Check::new("fd");
        let n = self.start.len();
        check.finite("start", &self.start)?;
        self.validate_config(&check)?;
        self.validate_points(&check, n)?;
        let rungs = ladder(self.config.rel_step).len();
        check.at_most(
            "rung",
            self.rung as u64,
            rungs as u64 - 1,
            "rung of the ladder",
        )?;
        check.at_most(
            "failed_rungs",
            self.failed_rungs as u64,
            rungs as u64,
            "rungs on the ladder",
        )?;
        check.positive("radius", self.radius)?;
        check.not_above(
            "restarts_done",
            self.restarts_done,
            "config.restarts",
            self.config.restarts,
        )?;
        self.validate_phase(&check, n)?;
        let largest_batch = (2 * n + 1).max(NEWTON_TRIALS.len() + GRADIENT_TRIALS);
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

    /// The settings and the random stream they seed.
    fn validate_config(&self, check: &Check) -> Result<(), StateError> {
        let config = &self.config;
        check.positive("config.rel_step", config.rel_step)?;
        check.positive("config.initial_step", config.initial_step)?;
        if !(config.armijo.is_finite() && (0.0..1.0).contains(&config.armijo)) {
            return check.out_of_range("config.armijo", config.armijo, "in [0, 1)");
        }
        check.count("config.restarts", config.restarts)?;
        self.random.validate(*check, "random", config.seed)
    }

    /// Every point, gradient and direction of n entries, and the inverse Hessian.
    fn validate_points(&self, check: &Check, n: usize) -> Result<(), StateError> {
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
            if !self.config.quasi_newton {
                return check.inconsistent(
                    "inverse_hessian",
                    "is kept, but `config.quasi_newton` is false",
                );
            }
            check.square("inverse_hessian", h, n)?;
            check.symmetric("inverse_hessian", h, n)?;
        }
        if let Some((point, value)) = &self.best {
            check.point("best[0]", point, n)?;
            check.finite_value("best[1]", *value)?;
        }
        Ok(())
    }

    /// What the phase needs: a gradient phase keeps no gradient; a line search has a
    /// nonzero, finite gradient and V̂(θ).
    fn validate_phase(&self, check: &Check, n: usize) -> Result<(), StateError> {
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
                newton,
                shrink,
                probe,
            } => {
                if let Some(d) = newton {
                    check.point("phase.newton", d, n)?;
                }
                if let Some((point, value)) = probe {
                    check.point("phase.probe[0]", point, n)?;
                    check.finite_value("phase.probe[1]", *value)?;
                }
                check.at_most("phase.shrink", *shrink, MAX_SHRINK, "shrink count")?;
                match &self.gradient {
                    None => {
                        return check
                            .inconsistent("gradient", "is missing in the line-search phase");
                    }
                    Some(g) if norm(g) == 0.0 || !norm(g).is_finite() => {
                        return check.inconsistent(
                            "gradient",
                            "is zero or too large in the line-search phase, which divides by \
                             its length",
                        );
                    }
                    Some(_) => {}
                }
                if self.fx.is_none() {
                    return check.inconsistent("fx", "is missing in the line-search phase");
                }
            }
        }
        Ok(())
    }
}

/// The most line-search batches in a row at one point a loaded state may claim
/// (`can_shrink` stops before 178).
const MAX_SHRINK: u32 = 200;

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
            Phase::LineSearch { newton, shrink, .. } => self
                .trial_steps(newton.as_deref(), *shrink)
                .into_iter()
                .map(|p| self.x.iter().zip(&p).map(|(x, p)| x + p).collect())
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
                newton,
                shrink,
                probe,
            } => self.tell_line_search(values, newton, shrink, probe),
        }
    }

    fn converged(&self) -> Option<String> {
        self.converged.clone()
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}
