//! Simultaneous perturbation stochastic approximation (Spall, "Multivariate stochastic
//! approximation using a simultaneous perturbation gradient approximation", IEEE TAC
//! 1992): two evaluations a step, whatever the dimension.
//!
//! Each step draws a Rademacher `Δ`, evaluates `θ ± c_k Δ` in one batch and moves
//! `θ += a_k ĝ` with `ĝᵢ = (y⁺ − y⁻)/(2c_kΔᵢ)`, `a_k = a/(A + k + 1)^α`,
//! `c_k = c/(k + 1)^γ`, α = 0.602, γ = 0.101 (Spall's practical values) and
//! `A` about a tenth of the iterations. The gain `a` is calibrated as Spall
//! ("Implementation of the simultaneous perturbation algorithm for stochastic
//! optimization", IEEE TAES 1998) recommends, from the first gradient estimates, so
//! that a step moves the largest coordinate by `initial_step`: from the smallest of
//! the first [`CALIBRATION`] estimates' largest components rather than from the
//! first alone, because one perturbed point of an unstable system can be 10⁴⁹ times
//! worse than the other and would freeze the search with a gain of 10⁻⁵⁰. θ stays
//! put while the gain is calibrated, and no step moves a coordinate by more than
//! twice `initial_step` (Spall's blocking of wild steps), so the boldest of the
//! calibrated gains cannot throw θ off.

use serde::{Deserialize, Serialize};

use crate::Optimizer;
use crate::random::Random;
use crate::validate::{Check, StateError};

/// Hyperparameters of [`Spsa`], named as Spall's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SpsaConfig {
    /// Perturbation size c (default 0.1).
    pub perturbation: f64,
    /// How far the first step moves the largest coordinate (sets a; default 0.1).
    pub initial_step: f64,
    /// Stability constant A (default 10; about a tenth of the iterations is usual).
    pub stability: f64,
    /// Gain decay α (default 0.602).
    pub alpha: f64,
    /// Perturbation decay γ (default 0.101).
    pub gamma: f64,
    /// Seed of the perturbations' stream.
    pub seed: u64,
}

impl Default for SpsaConfig {
    fn default() -> Self {
        SpsaConfig {
            perturbation: 0.1,
            initial_step: 0.1,
            stability: 10.0,
            alpha: 0.602,
            gamma: 0.101,
            seed: 0,
        }
    }
}

/// Gradient estimates whose smallest calibrates the gain.
pub const CALIBRATION: usize = 5;

/// SPSA ascent; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spsa {
    config: SpsaConfig,
    start: Vec<f64>,
    theta: Vec<f64>,
    k: usize,
    gain: Option<f64>,
    /// The largest component of each gradient estimate before the gain is set.
    #[serde(with = "crate::real::vec")]
    calibration: Vec<f64>,
    random: Random,
    delta: Vec<f64>,
    note: String,
}

impl Spsa {
    /// Ascent from `start`.
    pub fn new(start: Vec<f64>, config: SpsaConfig) -> Spsa {
        Spsa {
            theta: start.clone(),
            start,
            k: 0,
            gain: None,
            calibration: Vec::new(),
            random: Random::new(config.seed),
            delta: Vec::new(),
            note: String::new(),
            config,
        }
    }

    fn c_k(&self) -> f64 {
        self.config.perturbation / ((self.k + 1) as f64).powf(self.config.gamma)
    }
}

impl Spsa {
    /// Checks every field of a loaded state (see
    /// [`AnyOptimizer::validate`](crate::AnyOptimizer::validate)'s rule): θ has n
    /// finite entries, Δ is empty or n signs ±1 (ĝ divides by them), the gain is
    /// positive, the gains' constants are finite and non-negative, and the step count
    /// is bounded.
    pub fn validate(&self) -> Result<(), StateError> {
        let check = Check::new("spsa");
        let n = self.start.len();
        check.finite("start", &self.start)?;

        let config = &self.config;
        check.positive("config.perturbation", config.perturbation)?;
        check.positive("config.initial_step", config.initial_step)?;
        check.non_negative("config.stability", config.stability)?;
        check.non_negative("config.alpha", config.alpha)?;
        check.non_negative("config.gamma", config.gamma)?;

        check.point("theta", &self.theta, n)?;
        check.count("k", self.k)?;
        if let Some(gain) = self.gain {
            check.positive("gain", gain)?;
        }
        check.at_most(
            "calibration",
            self.calibration.len() as u64,
            CALIBRATION as u64 - 1,
            "calibration estimates",
        )?;
        check.all_positive("calibration", &self.calibration)?;
        if self.gain.is_some() && !self.calibration.is_empty() {
            return check.inconsistent("calibration", "is kept after the gain was set");
        }
        self.random.validate(check, "random", config.seed)?;
        if !self.delta.is_empty() {
            check.length(
                "delta",
                self.delta.len(),
                "signs",
                n,
                "the length of `start`",
            )?;
            if let Some(i) = self.delta.iter().position(|d| d.abs() != 1.0) {
                return check.out_of_range(&format!("delta[{i}]"), self.delta[i], "1 or -1");
            }
        }
        check.text("note", &self.note)
    }
}

impl Optimizer for Spsa {
    fn name(&self) -> &'static str {
        "spsa"
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        self.delta = (0..self.theta.len()).map(|_| self.random.sign()).collect();
        let c = self.c_k();
        [1.0, -1.0]
            .iter()
            .map(|sign| {
                self.theta
                    .iter()
                    .zip(&self.delta)
                    .map(|(t, d)| t + sign * c * d)
                    .collect()
            })
            .collect()
    }

    fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), 2, "tell follows ask");
        let (plus, minus) = (values[0], values[1]);
        let c = self.c_k();
        self.k += 1;
        if !(plus.is_finite() && minus.is_finite()) {
            self.note = "a perturbed point failed; no step".into();
            return;
        }
        let gradient: Vec<f64> = self
            .delta
            .iter()
            .map(|d| (plus - minus) / (2.0 * c * d))
            .collect();
        let largest = gradient.iter().fold(0.0f64, |m, g| m.max(g.abs()));
        let config = &self.config;
        let a = match self.gain {
            Some(a) => a,
            None => {
                if largest > 0.0 && largest.is_finite() {
                    self.calibration.push(largest);
                }
                if self.calibration.len() < CALIBRATION {
                    self.note = format!(
                        "calibrating the gain: {} of {CALIBRATION} estimates",
                        self.calibration.len()
                    );
                    return;
                }
                let smallest = std::mem::take(&mut self.calibration)
                    .into_iter()
                    .fold(f64::INFINITY, f64::min);
                let a =
                    config.initial_step * (config.stability + 1.0).powf(config.alpha) / smallest;
                *self.gain.insert(a)
            }
        };
        if !largest.is_finite() {
            self.note = "the difference overflowed; no step".into();
            return;
        }
        let a_k = a / (config.stability + self.k as f64).powf(config.alpha);
        let widest = a_k * largest;
        let blocked = (2.0 * config.initial_step / widest).min(1.0);
        for (t, g) in self.theta.iter_mut().zip(&gradient) {
            *t += blocked * a_k * g;
        }
        self.note = format!("y± = {plus}, {minus}; a_k = {a_k:.3e}, c_k = {c:.3e}");
    }

    fn converged(&self) -> Option<String> {
        None
    }

    fn recommendation(&self) -> Option<Vec<f64>> {
        Some(self.theta.clone())
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}
