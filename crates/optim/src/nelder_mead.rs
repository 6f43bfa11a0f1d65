//! Nelder–Mead simplex search, batched for a parallel evaluator, with restarts.
//!
//! Nelder & Mead, "A simplex method for function minimization", Computer Journal
//! 1965; the adaptive coefficients are Gao & Han's ("Implementing the Nelder–Mead
//! simplex algorithm with adaptive parameters", Comput. Optim. Appl. 2012).
//!
//! Each iteration orders the simplex (best first), takes the centroid `c` of all but
//! the worst point `x_w`, and evaluates reflection `c + ρ(c − x_w)` and expansion
//! `c + ρχ(c − x_w)` in **one batch**. When the reflection does not beat the
//! second-worst point, one more batch evaluates the contraction its value calls for:
//! outside `c + ργ(c − x_w)` or inside `c − γ(c − x_w)`. The textbook rules then pick
//! one point (or shrink every point towards the best by `σ`, one more batch), exactly
//! as the sequential method would, for two or three evaluations an iteration
//! (evaluating the expansion ahead costs at most one, and saves a round trip). With a
//! deterministic objective the comparisons are exact. Gao & Han's coefficients are
//! the default: in two dimensions they are the classic (1, 2, ½, ½), and in more they
//! keep the simplex from stalling.
//!
//! When the simplex has collapsed (diameter and value spread below their
//! tolerances) it restarts around its best point with the initial step, up to
//! `restarts` times; a restart that brings no improvement ends the search.

use serde::{Deserialize, Serialize};

use crate::Optimizer;
use crate::validate::{Check, StateError};

/// Hyperparameters of [`NelderMead`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NelderMeadConfig {
    /// Edge of the initial simplex, along each axis (default 1).
    pub initial_step: f64,
    /// Gao & Han's dimension-dependent coefficients (default) instead of (1, 2, ½, ½).
    pub adaptive: bool,
    /// Restarts around the best point once the simplex collapses (default 3).
    pub restarts: usize,
    /// Collapse: simplex diameter below this, relative to the best point (10⁻¹⁰).
    pub x_tolerance: f64,
    /// Collapse: value spread below this, relative to the best value (10⁻¹²).
    pub f_tolerance: f64,
}

impl Default for NelderMeadConfig {
    fn default() -> Self {
        NelderMeadConfig {
            initial_step: 1.0,
            adaptive: true,
            restarts: 3,
            x_tolerance: 1e-10,
            f_tolerance: 1e-12,
        }
    }
}

/// Reflection ρ, expansion χ, contraction γ, shrink σ.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
struct Coefficients {
    reflection: f64,
    expansion: f64,
    contraction: f64,
    shrink: f64,
}

impl Coefficients {
    fn new(n: usize, adaptive: bool) -> Coefficients {
        if adaptive {
            let n = n as f64;
            Coefficients {
                reflection: 1.0,
                expansion: 1.0 + 2.0 / n,
                contraction: 0.75 - 1.0 / (2.0 * n),
                shrink: 1.0 - 1.0 / n,
            }
        } else {
            Coefficients {
                reflection: 1.0,
                expansion: 2.0,
                contraction: 0.5,
                shrink: 0.5,
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
enum Phase {
    /// The points of a new simplex (all of them, or all but the known best).
    Simplex { keep_best: bool },
    /// Reflection and expansion.
    Trials { points: Vec<Vec<f64>> },
    /// The contraction the reflection's value called for (outside when it beat the
    /// worst point), and that value.
    Contract {
        point: Vec<f64>,
        outside: bool,
        #[serde(with = "crate::real")]
        reflected: f64,
    },
    /// Every point but the best, moved towards it.
    Shrink { points: Vec<Vec<f64>> },
}

/// Nelder–Mead maximization; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NelderMead {
    config: NelderMeadConfig,
    coefficients: Coefficients,
    start: Vec<f64>,
    simplex: Vec<Vec<f64>>,
    #[serde(with = "crate::real::vec")]
    values: Vec<f64>,
    phase: Phase,
    pending: usize,
    restarts_done: usize,
    #[serde(with = "crate::real::option")]
    best_before_restart: Option<f64>,
    note: String,
    converged: Option<String>,
}

impl NelderMead {
    /// A search from `start`.
    pub fn new(start: Vec<f64>, config: NelderMeadConfig) -> NelderMead {
        let coefficients = Coefficients::new(start.len().max(1), config.adaptive);
        let simplex = Self::simplex_around(&start, config.initial_step);
        NelderMead {
            config,
            coefficients,
            start,
            simplex,
            values: Vec::new(),
            phase: Phase::Simplex { keep_best: false },
            pending: 0,
            restarts_done: 0,
            best_before_restart: None,
            note: String::new(),
            converged: None,
        }
    }

    fn simplex_around(x: &[f64], step: f64) -> Vec<Vec<f64>> {
        let mut simplex = vec![x.to_vec()];
        for i in 0..x.len() {
            let mut vertex = x.to_vec();
            vertex[i] += step;
            simplex.push(vertex);
        }
        simplex
    }

    /// Orders the simplex best first (ties keep their order).
    fn sort(&mut self) {
        let mut order: Vec<usize> = (0..self.values.len()).collect();
        order.sort_by(|&a, &b| self.values[b].total_cmp(&self.values[a]));
        self.simplex = order.iter().map(|&i| self.simplex[i].clone()).collect();
        self.values = order.iter().map(|&i| self.values[i]).collect();
    }

    fn collapsed(&self) -> bool {
        let best = &self.simplex[0];
        let scale = best.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        let diameter = self.simplex[1..]
            .iter()
            .flat_map(|v| v.iter().zip(best).map(|(a, b)| (a - b).abs()))
            .fold(0.0, f64::max);
        let spread = self.values[0] - self.values[self.values.len() - 1];
        diameter <= self.config.x_tolerance * scale
            && spread <= self.config.f_tolerance * self.values[0].abs().max(1.0)
    }

    /// Reflection, expansion, outside and inside contraction.
    fn trial_points(&self) -> [Vec<f64>; 4] {
        let n = self.simplex.len() - 1;
        let worst = &self.simplex[n];
        let centroid: Vec<f64> = (0..worst.len())
            .map(|j| self.simplex[..n].iter().map(|v| v[j]).sum::<f64>() / n as f64)
            .collect();
        let Coefficients {
            reflection: rho,
            expansion: chi,
            contraction: gamma,
            ..
        } = self.coefficients;
        let along = |t: f64| -> Vec<f64> {
            centroid
                .iter()
                .zip(worst)
                .map(|(c, w)| c + t * (c - w))
                .collect()
        };
        [
            along(rho),
            along(rho * chi),
            along(rho * gamma),
            along(-gamma),
        ]
    }

    /// After a full simplex is known: restart, stop, or go on with trial points.
    fn next_iteration(&mut self) {
        self.sort();
        if self.simplex.len() == 1 {
            self.converged = Some("converged: nothing to optimize (no parameters)".into());
            return;
        }
        if self.collapsed() {
            let best = self.values[0];
            let improved = self.best_before_restart.is_none_or(|b| best > b);
            if self.restarts_done >= self.config.restarts || !improved {
                self.converged = Some(format!(
                    "converged: the simplex collapsed, its best vertex at V̂ = {best}, after {} restarts",
                    self.restarts_done
                ));
                return;
            }
            self.restarts_done += 1;
            self.best_before_restart = Some(best);
            let keep = self.simplex[0].clone();
            self.simplex = Self::simplex_around(&keep, self.config.initial_step);
            self.values = vec![best];
            self.phase = Phase::Simplex { keep_best: true };
            self.note = format!("restart {} around V̂ = {best}", self.restarts_done);
            return;
        }
        let [reflection, expansion, ..] = self.trial_points();
        self.phase = Phase::Trials {
            points: vec![reflection, expansion],
        };
    }

    fn tell_trials(&mut self, points: Vec<Vec<f64>>, v: &[f64]) {
        let n = self.simplex.len() - 1;
        let (best, second_worst, worst) = (self.values[0], self.values[n - 1], self.values[n]);
        let [reflected, expanded] = [v[0], v[1]];
        if reflected > best && expanded > reflected {
            self.accept(points[1].clone(), expanded, "expand");
        } else if reflected > second_worst {
            self.accept(points[0].clone(), reflected, "reflect");
        } else {
            let outside = reflected > worst;
            let [.., outer, inner] = self.trial_points();
            self.phase = Phase::Contract {
                point: if outside { outer } else { inner },
                outside,
                reflected,
            };
        }
    }

    fn tell_contraction(&mut self, point: Vec<f64>, outside: bool, reflected: f64, value: f64) {
        let worst = self.values[self.values.len() - 1];
        if outside && value >= reflected {
            self.accept(point, value, "contract outside");
        } else if !outside && value > worst {
            self.accept(point, value, "contract inside");
        } else {
            let sigma = self.coefficients.shrink;
            let best = self.simplex[0].clone();
            let points = self.simplex[1..]
                .iter()
                .map(|x| {
                    x.iter()
                        .zip(&best)
                        .map(|(xi, bi)| bi + sigma * (xi - bi))
                        .collect()
                })
                .collect();
            self.note = "shrink".into();
            self.phase = Phase::Shrink { points };
        }
    }

    /// Replaces the worst vertex by `point`.
    fn accept(&mut self, point: Vec<f64>, value: f64, action: &str) {
        let n = self.simplex.len() - 1;
        self.simplex[n] = point;
        self.values[n] = value;
        self.note = format!("{action} to V̂ = {value}");
        self.next_iteration();
    }
}

impl NelderMead {
    /// Checks every field of a loaded state (see
    /// [`AnyOptimizer::validate`](crate::AnyOptimizer::validate)'s rule): the
    /// coefficients are those n and `config.adaptive` give, the simplex has n + 1
    /// finite vertices, the values are as many as the phase has measured (sorted best
    /// first once complete), a trial batch holds reflection and expansion, a contraction its point, and a shrink
    /// the n moved vertices, and the restarts stay within their budget.
    pub fn validate(&self) -> Result<(), StateError> {
        let check = Check::new("nelder-mead");
        let n = self.start.len();
        check.finite("start", &self.start)?;
        self.validate_config(&check, n)?;
        check.length(
            "simplex",
            self.simplex.len(),
            "vertices",
            n + 1,
            "n + 1 for the n parameters of `start`",
        )?;
        for (i, vertex) in self.simplex.iter().enumerate() {
            check.point(&format!("simplex[{i}]"), vertex, n)?;
        }
        check.values("values", &self.values)?;
        self.validate_phase(&check, n)?;
        check.at_most(
            "pending",
            self.pending as u64,
            (n + 1).max(2) as u64,
            "batch (n + 1 vertices or 2 trials)",
        )?;
        self.validate_restarts(&check)?;
        check.text("note", &self.note)?;
        if let Some(reason) = &self.converged {
            check.text("converged", reason)?;
        }
        Ok(())
    }

    /// The settings, and the coefficients they give for `n` parameters.
    fn validate_config(&self, check: &Check, n: usize) -> Result<(), StateError> {
        let config = &self.config;
        check.positive("config.initial_step", config.initial_step)?;
        check.non_negative("config.x_tolerance", config.x_tolerance)?;
        check.non_negative("config.f_tolerance", config.f_tolerance)?;
        // Plain arithmetic, so the same bits on every platform.
        let expected = Coefficients::new(n.max(1), config.adaptive);
        if self.coefficients != expected {
            return check.inconsistent(
                "coefficients",
                format!(
                    "are {:?}, but n = {n} and `config.adaptive` {} give {expected:?}",
                    self.coefficients, config.adaptive
                ),
            );
        }
        Ok(())
    }

    /// One value per vertex, sorted best first (`why` says why they must be there).
    fn validate_complete_values(
        &self,
        check: &Check,
        n: usize,
        why: &str,
    ) -> Result<(), StateError> {
        check.length("values", self.values.len(), "values", n + 1, why)?;
        let sorted = self
            .values
            .windows(2)
            .all(|w| w[0].total_cmp(&w[1]).is_ge());
        if sorted {
            Ok(())
        } else {
            check.inconsistent("values", "are not sorted best first")
        }
    }

    /// The values the phase has measured, and the points it waits for.
    fn validate_phase(&self, check: &Check, n: usize) -> Result<(), StateError> {
        let complete = |why: &str| self.validate_complete_values(check, n, why);
        match &self.phase {
            Phase::Simplex { keep_best: false } => {
                if !self.values.is_empty() {
                    complete("none before a new simplex, or one per vertex")?;
                }
            }
            Phase::Simplex { keep_best: true } => check.length(
                "values",
                self.values.len(),
                "values",
                1,
                "only the kept best vertex's, after a restart",
            )?,
            Phase::Trials { points } => {
                complete("one per vertex during the trials")?;
                check.length(
                    "phase.points",
                    points.len(),
                    "points",
                    2,
                    "reflection and expansion",
                )?;
                for (i, point) in points.iter().enumerate() {
                    check.point(&format!("phase.points[{i}]"), point, n)?;
                }
            }
            Phase::Contract {
                point, reflected, ..
            } => {
                complete("one per vertex during a contraction")?;
                check.point("phase.point", point, n)?;
                check.value("phase.reflected", *reflected)?;
            }
            Phase::Shrink { points } => {
                complete("one per vertex during a shrink")?;
                check.length(
                    "phase.points",
                    points.len(),
                    "points",
                    n,
                    "every vertex but the best",
                )?;
                for (i, point) in points.iter().enumerate() {
                    check.point(&format!("phase.points[{i}]"), point, n)?;
                }
            }
        }
        Ok(())
    }

    /// The restarts within their budget, with the best value from before them.
    fn validate_restarts(&self, check: &Check) -> Result<(), StateError> {
        check.not_above(
            "restarts_done",
            self.restarts_done,
            "config.restarts",
            self.config.restarts,
        )?;
        match self.best_before_restart {
            Some(best) => {
                check.value("best_before_restart", best)?;
                if self.restarts_done == 0 {
                    return check
                        .inconsistent("best_before_restart", "is set, but `restarts_done` is 0");
                }
            }
            None if self.restarts_done > 0 => {
                return check.inconsistent(
                    "best_before_restart",
                    format!("is missing after {} restarts", self.restarts_done),
                );
            }
            None => {}
        }
        Ok(())
    }
}

impl Optimizer for NelderMead {
    fn name(&self) -> &'static str {
        "nelder-mead"
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let batch = match &self.phase {
            Phase::Simplex { keep_best } => {
                let skip = usize::from(*keep_best);
                self.simplex[skip..].to_vec()
            }
            Phase::Trials { points } | Phase::Shrink { points } => points.clone(),
            Phase::Contract { point, .. } => vec![point.clone()],
        };
        self.pending = batch.len();
        batch
    }

    fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.pending, "tell follows ask");
        let phase = std::mem::replace(&mut self.phase, Phase::Simplex { keep_best: false });
        match phase {
            Phase::Simplex { keep_best } => {
                if !keep_best {
                    self.values.clear();
                }
                self.values.extend_from_slice(values);
                self.next_iteration();
            }
            Phase::Trials { points } => self.tell_trials(points, values),
            Phase::Contract {
                point,
                outside,
                reflected,
            } => self.tell_contraction(point, outside, reflected, values[0]),
            Phase::Shrink { points } => {
                for (i, (x, &v)) in points.into_iter().zip(values).enumerate() {
                    self.simplex[i + 1] = x;
                    self.values[i + 1] = v;
                }
                self.next_iteration();
            }
        }
    }

    fn converged(&self) -> Option<String> {
        self.converged.clone()
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}
