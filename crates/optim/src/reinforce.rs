//! REINFORCE's update (Williams, "Simple statistical gradient-following algorithms for
//! connectionist reinforcement learning", Machine Learning 1992): the stochastic
//! baseline PEGASUS is measured against.
//!
//! From a batch of episodes, each with its return `Gᵢ` and its score
//! `sᵢ = Σ_t ∇θ log π(a_t | x_t)`, the likelihood-ratio gradient with the batch-mean
//! baseline `ĝ = (1/N) Σ (Gᵢ − Ḡ) sᵢ`, followed by an Adam ascent step (Kingma & Ba
//! 2015; β₁ 0.9, β₂ 0.999, ε 10⁻⁸). The episodes themselves, with fresh random numbers
//! each, are the caller's: this module knows nothing of simulators.

use serde::{Deserialize, Serialize};

/// Hyperparameters of [`Reinforce`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReinforceConfig {
    /// Adam's learning rate (default 0.05).
    pub learning_rate: f64,
    /// Episodes per update (default 16).
    pub batch: usize,
}

impl Default for ReinforceConfig {
    fn default() -> Self {
        ReinforceConfig {
            learning_rate: 0.05,
            batch: 16,
        }
    }
}

/// REINFORCE with a baseline and Adam.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reinforce {
    config: ReinforceConfig,
    theta: Vec<f64>,
    m: Vec<f64>,
    v: Vec<f64>,
    updates: i32,
}

/// What one update did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReinforceUpdate {
    /// The batch's mean return.
    pub mean_return: f64,
    /// ‖ĝ‖.
    pub gradient_norm: f64,
}

impl Reinforce {
    /// Ascent from `start`.
    pub fn new(start: Vec<f64>, config: ReinforceConfig) -> Reinforce {
        let n = start.len();
        Reinforce {
            config,
            theta: start,
            m: vec![0.0; n],
            v: vec![0.0; n],
            updates: 0,
        }
    }

    /// The current parameters.
    pub fn theta(&self) -> &[f64] {
        &self.theta
    }

    /// One step from the returns and scores of a batch of episodes.
    pub fn update(&mut self, returns: &[f64], scores: &[Vec<f64>]) -> ReinforceUpdate {
        assert_eq!(returns.len(), scores.len());
        let n = returns.len() as f64;
        let baseline = returns.iter().sum::<f64>() / n;
        let mut gradient = vec![0.0; self.theta.len()];
        for (g_i, score) in returns.iter().zip(scores) {
            for (g, s) in gradient.iter_mut().zip(score) {
                *g += (g_i - baseline) * s / n;
            }
        }
        let gradient_norm = gradient.iter().map(|g| g * g).sum::<f64>().sqrt();
        if gradient_norm.is_finite() {
            self.updates += 1;
            let (beta1, beta2, epsilon) = (0.9, 0.999, 1e-8);
            let t = self.updates;
            let moments = self.m.iter_mut().zip(self.v.iter_mut());
            for ((theta, g), (m, v)) in self.theta.iter_mut().zip(&gradient).zip(moments) {
                *m = beta1 * *m + (1.0 - beta1) * g;
                *v = beta2 * *v + (1.0 - beta2) * g * g;
                let m_hat = *m / (1.0 - beta1.powi(t));
                let v_hat = *v / (1.0 - beta2.powi(t));
                *theta += self.config.learning_rate * m_hat / (v_hat.sqrt() + epsilon);
            }
        }
        ReinforceUpdate {
            mean_return: baseline,
            gradient_norm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-parameter Gaussian bandit: reward −(a − 3)², a ~ N(θ, 1), score a − θ.
    #[test]
    fn climbs_a_gaussian_bandit() {
        let mut random = crate::random::Random::new(1);
        let mut reinforce = Reinforce::new(
            vec![0.0],
            ReinforceConfig {
                learning_rate: 0.1,
                batch: 32,
            },
        );
        for _ in 0..400 {
            let (mut returns, mut scores) = (Vec::new(), Vec::new());
            for _ in 0..32 {
                let epsilon = random.normal();
                let a = reinforce.theta()[0] + epsilon;
                returns.push(-(a - 3.0) * (a - 3.0));
                scores.push(vec![epsilon]);
            }
            reinforce.update(&returns, &scores);
        }
        assert!(
            (reinforce.theta()[0] - 3.0).abs() < 0.3,
            "{}",
            reinforce.theta()[0]
        );
    }
}
