//! Random search around the best point so far: the floor every other optimizer must
//! beat.
//!
//! Each batch samples `batch` points `θ* + σ·N(0, I)` around the best point `θ*`; the
//! first batch also evaluates the start. `σ` grows by 1.25 after a batch that found a
//! better point and shrinks by 0.8 after one that did not (a 1/5th-success-like rule).

use serde::{Deserialize, Serialize};

use crate::Optimizer;
use crate::random::Random;
use crate::validate::{Check, MAX_POPULATION, StateError};

/// Hyperparameters of [`RandomSearch`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RandomSearchConfig {
    /// Initial sampling standard deviation σ (default 1).
    pub sigma: f64,
    /// Samples per batch (default 16).
    pub batch: usize,
    /// Seed of the samples' stream.
    pub seed: u64,
}

impl Default for RandomSearchConfig {
    fn default() -> Self {
        RandomSearchConfig {
            sigma: 1.0,
            batch: 16,
            seed: 0,
        }
    }
}

/// Random search; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RandomSearch {
    config: RandomSearchConfig,
    start: Vec<f64>,
    best: Vec<f64>,
    #[serde(with = "crate::real::option")]
    best_value: Option<f64>,
    sigma: f64,
    random: Random,
    pending: Vec<Vec<f64>>,
    note: String,
}

impl RandomSearch {
    /// A search around `start`.
    pub fn new(start: Vec<f64>, config: RandomSearchConfig) -> RandomSearch {
        RandomSearch {
            best: start.clone(),
            start,
            best_value: None,
            sigma: config.sigma,
            random: Random::new(config.seed),
            pending: Vec::new(),
            note: String::new(),
            config,
        }
    }
}

impl RandomSearch {
    /// Checks every field of a loaded state (see
    /// [`AnyOptimizer::validate`](crate::AnyOptimizer::validate)'s rule): the best
    /// point and the pending batch have n finite entries, the batch is bounded and
    /// not empty, σ is positive, and the pending batch has the size last asked for
    /// (`batch`, plus the start in the first).
    pub fn validate(&self) -> Result<(), StateError> {
        let check = Check::new("random-search");
        let n = self.start.len();
        check.finite("start", &self.start)?;

        let config = &self.config;
        check.positive("config.sigma", config.sigma)?;
        if config.batch == 0 {
            return check.out_of_range("config.batch", 0, "at least 1");
        }
        check.at_most(
            "config.batch",
            config.batch as u64,
            (MAX_POPULATION - 1) as u64,
            "batch (with the start, in the first)",
        )?;
        check.batch("config.batch", config.batch + 1, n)?;

        check.point("best", &self.best, n)?;
        if let Some(value) = self.best_value {
            check.value("best_value", value)?;
        }
        check.positive("sigma", self.sigma)?;
        self.random.validate(check, "random", config.seed)?;
        if !self.pending.is_empty() {
            let sizes = [config.batch, config.batch + 1];
            if !sizes.contains(&self.pending.len()) {
                check.length(
                    "pending",
                    self.pending.len(),
                    "candidates",
                    config.batch,
                    "`config.batch`, or one more with the start in the first batch",
                )?;
            }
            for (i, point) in self.pending.iter().enumerate() {
                check.point(&format!("pending[{i}]"), point, n)?;
            }
        }
        check.text("note", &self.note)
    }
}

impl Optimizer for RandomSearch {
    fn name(&self) -> &'static str {
        "random-search"
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let mut batch = Vec::new();
        if self.best_value.is_none() {
            batch.push(self.best.clone());
        }
        for _ in 0..self.config.batch {
            let z = self.random.normals(self.best.len());
            batch.push(
                self.best
                    .iter()
                    .zip(&z)
                    .map(|(b, z)| b + self.sigma * z)
                    .collect(),
            );
        }
        self.pending = batch.clone();
        batch
    }

    fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.pending.len(), "tell follows ask");
        let (i, &value) =
            values
                .iter()
                .enumerate()
                .fold((0, &f64::NEG_INFINITY), |best, (i, v)| {
                    if *v > *best.1 { (i, v) } else { best }
                });
        if self.best_value.is_none_or(|b| value > b) {
            let first = self.best_value.is_none();
            self.best = self.pending[i].clone();
            self.best_value = Some(value);
            if !first {
                self.sigma *= 1.25;
            }
        } else {
            self.sigma *= 0.8;
        }
        self.note = format!(
            "best V̂ = {}, σ = {:.3e}",
            self.best_value.unwrap_or(f64::NAN),
            self.sigma
        );
    }

    fn converged(&self) -> Option<String> {
        let scale = self.best.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        (self.sigma < 1e-12 * scale).then(|| format!("converged: σ = {:e}", self.sigma))
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}
