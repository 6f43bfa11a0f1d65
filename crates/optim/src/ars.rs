//! Augmented Random Search (Mania, Guy & Recht, "Simple random search of static linear
//! policies is competitive for reinforcement learning", NeurIPS 2018).
//!
//! Each iteration draws `N` directions `δₖ ~ N(0, I)`, evaluates `θ ± νδₖ` in one batch
//! of 2N, keeps the `b` directions with the largest `max(r⁺, r⁻)`, and steps
//! `θ += α/(b σ_R) Σ (r⁺ − r⁻) δₖ` with `σ_R` the standard deviation of the 2b returns
//! kept (V1). Directions with a failed (non-finite) return are left out.
//!
//! V2 normalizes the policy's inputs by their running mean μ and standard deviation σ.
//! For a linear policy that is an exact change of coordinates,
//! `W'(x − μ)/σ + b = (W'/σ)x + (b − W'μ/σ)`, so ARS keeps its parameters in the
//! normalized coordinates and asks for ordinary linear policies in the raw ones.
//! The statistics are those of the inputs the current policy visits (on PEGASUS's
//! fixed scenarios), merged into the running ones before every iteration. Without a
//! bias only the scale is normalized.

use serde::{Deserialize, Serialize};

use crate::random::Random;
use crate::validate::{Check, MAX_POPULATION, StateError};
use crate::{InputStatistics, Optimizer};

/// The layout of a linear policy's parameters: `outputs` rows of `inputs` weights,
/// then `outputs` biases if `bias`, then anything else (left as it is).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinearShape {
    /// Inputs per output.
    pub inputs: usize,
    /// Outputs.
    pub outputs: usize,
    /// Whether the biases follow the weights.
    pub bias: bool,
}

/// Hyperparameters of [`Ars`], named as in the paper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArsConfig {
    /// Step size α (default 0.02).
    pub step_size: f64,
    /// Exploration noise ν (default 0.03).
    pub exploration: f64,
    /// Directions N per iteration (default 8).
    pub directions: usize,
    /// Top directions b kept (default 4).
    pub top: usize,
    /// V2: normalize the inputs of a linear policy of this shape.
    pub normalize: Option<LinearShape>,
    /// Seed of the directions' stream.
    pub seed: u64,
}

impl Default for ArsConfig {
    fn default() -> Self {
        ArsConfig {
            step_size: 0.02,
            exploration: 0.03,
            directions: 8,
            top: 4,
            normalize: None,
            seed: 0,
        }
    }
}

/// Running mean and second moment of the inputs (Chan et al.'s pairwise update).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct Normalizer {
    shape: LinearShape,
    count: f64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Normalizer {
    fn merge(&mut self, stats: &InputStatistics) {
        if stats.count <= 0.0 {
            return;
        }
        let total = self.count + stats.count;
        for i in 0..self.mean.len() {
            let batch_mean = stats.sum[i] / stats.count;
            let batch_m2 = (stats.sum_squares[i] - stats.count * batch_mean * batch_mean).max(0.0);
            let delta = batch_mean - self.mean[i];
            self.mean[i] += delta * stats.count / total;
            self.m2[i] += batch_m2 + delta * delta * self.count * stats.count / total;
        }
        self.count = total;
    }

    /// σᵢ, with 1 for inputs that have not varied.
    fn std(&self) -> Vec<f64> {
        self.m2
            .iter()
            .map(|m2| {
                let var = if self.count > 1.0 {
                    m2 / self.count
                } else {
                    0.0
                };
                if var > 1e-12 { var.sqrt() } else { 1.0 }
            })
            .collect()
    }

    /// The raw-coordinate parameters of the normalized-coordinate `theta`.
    fn to_raw(&self, theta: &[f64]) -> Vec<f64> {
        let LinearShape {
            inputs,
            outputs,
            bias,
        } = self.shape;
        let std = self.std();
        let mut raw = theta.to_vec();
        for j in 0..outputs {
            let row = &theta[j * inputs..(j + 1) * inputs];
            let mut shift = 0.0;
            for i in 0..inputs {
                raw[j * inputs + i] = row[i] / std[i];
                shift += row[i] * self.mean[i] / std[i];
            }
            if bias {
                raw[outputs * inputs + j] = theta[outputs * inputs + j] - shift;
            }
        }
        raw
    }
}

/// Augmented Random Search; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ars {
    config: ArsConfig,
    start: Vec<f64>,
    center: Vec<f64>,
    normalizer: Option<Normalizer>,
    random: Random,
    pending: Vec<Vec<f64>>,
    note: String,
}

impl Ars {
    /// A search from `start` (raw coordinates; for V2 also the normalized ones, since
    /// the normalizer starts at μ = 0, σ = 1).
    pub fn new(start: Vec<f64>, config: ArsConfig) -> Ars {
        let normalizer = config.normalize.map(|shape| Normalizer {
            shape,
            count: 0.0,
            mean: vec![0.0; shape.inputs],
            m2: vec![0.0; shape.inputs],
        });
        let center = start.clone();
        let random = Random::new(config.seed);
        Ars {
            config,
            start,
            center,
            normalizer,
            random,
            pending: Vec::new(),
            note: String::new(),
        }
    }

    fn to_raw(&self, theta: &[f64]) -> Vec<f64> {
        match &self.normalizer {
            Some(normalizer) => normalizer.to_raw(theta),
            None => theta.to_vec(),
        }
    }
}

impl Ars {
    /// Checks every field of a loaded state (see
    /// [`AnyOptimizer::validate`](crate::AnyOptimizer::validate)'s rule): the centre
    /// and the pending directions have n finite entries, a batch of 2N candidates is
    /// bounded, 1 ≤ b ≤ N, and V2's normalizer has the shape of the configuration,
    /// fits in the n parameters, and holds finite moments (a non-negative count and
    /// second moments).
    pub fn validate(&self) -> Result<(), StateError> {
        let check = Check::new("ars");
        let n = self.start.len();
        check.finite("start", &self.start)?;

        let config = &self.config;
        check.positive("config.step_size", config.step_size)?;
        check.positive("config.exploration", config.exploration)?;
        if config.directions == 0 {
            return check.out_of_range("config.directions", 0, "at least 1");
        }
        check.at_most(
            "config.directions",
            config.directions as u64,
            (MAX_POPULATION / 2) as u64,
            "number of directions (two candidates each)",
        )?;
        check.batch("config.directions", 2 * config.directions, n)?;
        if config.top == 0 {
            return check.out_of_range("config.top", 0, "at least 1");
        }
        check.not_above(
            "config.top",
            config.top,
            "config.directions",
            config.directions,
        )?;

        check.point("center", &self.center, n)?;
        match (&config.normalize, &self.normalizer) {
            (None, None) => {}
            (Some(shape), Some(normalizer)) => {
                if normalizer.shape != *shape {
                    return check.inconsistent(
                        "normalizer.shape",
                        format!(
                            "is {:?}, but `config.normalize` is {shape:?}",
                            normalizer.shape
                        ),
                    );
                }
                normalizer.validate(check, n)?;
            }
            (Some(_), None) => {
                return check.inconsistent(
                    "normalizer",
                    "is missing, but `config.normalize` asks for V2",
                );
            }
            (None, Some(_)) => {
                return check
                    .inconsistent("normalizer", "is kept, but `config.normalize` is null (V1)");
            }
        }
        self.random.validate(check, "random", config.seed)?;
        if !self.pending.is_empty() {
            check.length(
                "pending",
                self.pending.len(),
                "directions",
                config.directions,
                "`config.directions`",
            )?;
            for (i, delta) in self.pending.iter().enumerate() {
                check.point(&format!("pending[{i}]"), delta, n)?;
            }
        }
        check.text("note", &self.note)
    }
}

impl Normalizer {
    /// The shape's weights and biases fit in the `n` parameters, and the moments are
    /// finite, one per input.
    fn validate(&self, check: Check, n: usize) -> Result<(), StateError> {
        let LinearShape {
            inputs,
            outputs,
            bias,
        } = self.shape;
        let used = inputs
            .checked_mul(outputs)
            .and_then(|w| w.checked_add(if bias { outputs } else { 0 }));
        if used.is_none_or(|used| used > n) {
            return check.inconsistent(
                "normalizer.shape",
                format!(
                    "({outputs} outputs × {inputs} inputs{}) does not fit in the {n} \
                     parameters of `start`",
                    if bias { " + biases" } else { "" }
                ),
            );
        }
        if !(self.count.is_finite() && self.count >= 0.0) {
            return check.out_of_range("normalizer.count", self.count, "a finite number ≥ 0");
        }
        let why = "`normalizer.shape.inputs`, one per input";
        check.length("normalizer.mean", self.mean.len(), "inputs", inputs, why)?;
        check.finite("normalizer.mean", &self.mean)?;
        check.length("normalizer.m2", self.m2.len(), "inputs", inputs, why)?;
        check.finite("normalizer.m2", &self.m2)?;
        if let Some(i) = self.m2.iter().position(|m2| *m2 < 0.0) {
            return check.out_of_range(
                &format!("normalizer.m2[{i}]"),
                self.m2[i],
                "≥ 0 (a sum of squared deviations)",
            );
        }
        Ok(())
    }
}

impl Optimizer for Ars {
    fn name(&self) -> &'static str {
        "ars"
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.center.len();
        let nu = self.config.exploration;
        self.pending = (0..self.config.directions)
            .map(|_| self.random.normals(n))
            .collect();
        let mut batch = Vec::with_capacity(2 * self.pending.len());
        for delta in &self.pending {
            for sign in [1.0, -1.0] {
                let point: Vec<f64> = self
                    .center
                    .iter()
                    .zip(delta)
                    .map(|(c, d)| c + sign * nu * d)
                    .collect();
                batch.push(self.to_raw(&point));
            }
        }
        batch
    }

    fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), 2 * self.pending.len(), "tell follows ask");
        let mut usable: Vec<(usize, f64, f64)> = (0..self.pending.len())
            .map(|k| (k, values[2 * k], values[2 * k + 1]))
            .filter(|(_, plus, minus)| plus.is_finite() && minus.is_finite())
            .collect();
        usable.sort_by(|a, b| b.1.max(b.2).total_cmp(&a.1.max(a.2)));
        usable.truncate(self.config.top);
        if usable.is_empty() {
            self.note = "no direction had finite returns; no step".into();
            return;
        }
        let returns: Vec<f64> = usable.iter().flat_map(|&(_, p, m)| [p, m]).collect();
        let mean = returns.iter().sum::<f64>() / returns.len() as f64;
        let sigma_r =
            (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / returns.len() as f64).sqrt();
        if sigma_r.is_nan() || sigma_r <= 0.0 {
            self.note = "every kept return is equal; no step".into();
            return;
        }
        let scale = self.config.step_size / (usable.len() as f64 * sigma_r);
        for &(k, plus, minus) in &usable {
            for (c, d) in self.center.iter_mut().zip(&self.pending[k]) {
                *c += scale * (plus - minus) * d;
            }
        }
        let best = returns.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        self.note = format!(
            "{} directions kept, best V̂ = {best}, σ_R = {sigma_r:.3e}",
            usable.len()
        );
    }

    fn converged(&self) -> Option<String> {
        None
    }

    fn recommendation(&self) -> Option<Vec<f64>> {
        Some(self.to_raw(&self.center))
    }

    fn note(&self) -> String {
        self.note.clone()
    }

    fn wants_input_statistics(&self) -> Option<Vec<f64>> {
        self.normalizer.as_ref().map(|_| self.to_raw(&self.center))
    }

    fn tell_input_statistics(&mut self, statistics: &InputStatistics) {
        if let Some(normalizer) = &mut self.normalizer {
            normalizer.merge(statistics);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalized_coordinates_map_to_the_same_policy() {
        let shape = LinearShape {
            inputs: 2,
            outputs: 1,
            bias: true,
        };
        let mut normalizer = Normalizer {
            shape,
            count: 0.0,
            mean: vec![0.0; 2],
            m2: vec![0.0; 2],
        };
        // Inputs (1, 10) and (3, 30): mean (2, 20), standard deviation (1, 10).
        normalizer.merge(&InputStatistics {
            count: 2.0,
            sum: vec![4.0, 40.0],
            sum_squares: vec![10.0, 1000.0],
        });
        let theta = [0.5, -2.0, 0.25];
        let raw = normalizer.to_raw(&theta);
        for x in [[1.0, 10.0], [3.0, 30.0], [-1.0, 4.0]] {
            let normalized = 0.5 * (x[0] - 2.0) / 1.0 - 2.0 * (x[1] - 20.0) / 10.0 + 0.25;
            let direct = raw[0] * x[0] + raw[1] * x[1] + raw[2];
            assert!((normalized - direct).abs() < 1e-12);
        }
    }
}
