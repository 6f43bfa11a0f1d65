//! CMA-ES, the covariance matrix adaptation evolution strategy.
//!
//! Hansen, "The CMA Evolution Strategy: A Tutorial" (arXiv:1604.00772), with its
//! default constants: `λ = 4 + ⌊3 ln n⌋`, `μ = ⌊λ/2⌋`, `wᵢ ∝ ln((λ+1)/2) − ln i`,
//! `c_σ = (μ_eff + 2)/(n + μ_eff + 5)`,
//! `d_σ = 1 + 2 max(0, √((μ_eff − 1)/(n + 1)) − 1) + c_σ`,
//! `c_c = (4 + μ_eff/n)/(n + 4 + 2μ_eff/n)`, `c₁ = 2/((n + 1.3)² + μ_eff)`,
//! `c_μ = min(1 − c₁, 2(μ_eff − 2 + 1/μ_eff)/((n + 2)² + μ_eff))`.
//!
//! Each generation asks for λ samples `xₖ = m + σ B D zₖ` (one batch), ranks them by
//! value, and moves the mean, the evolution paths, the covariance `C = B D² B'` and the
//! step size `σ`. Stops when `σ·max √Cᵢᵢ` falls below `tol_x`, when `C` becomes
//! ill-conditioned (10¹⁴), or when the best values of the last `10 + 30n/λ`
//! generations lie within `tol_fun` of each other.

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::Optimizer;
use crate::random::Random;

/// Hyperparameters of [`CmaEs`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CmaEsConfig {
    /// Initial step size σ₀ (default 1).
    pub sigma: f64,
    /// Population λ [default: 4 + ⌊3 ln n⌋].
    pub population: Option<usize>,
    /// Stop when `σ·max √Cᵢᵢ` is below this (default 10⁻¹¹).
    pub tol_x: f64,
    /// Stop when recent best values lie within this, relative (default 10⁻¹²).
    pub tol_fun: f64,
    /// Seed of the sampling stream.
    pub seed: u64,
}

impl Default for CmaEsConfig {
    fn default() -> Self {
        CmaEsConfig {
            sigma: 1.0,
            population: None,
            tol_x: 1e-11,
            tol_fun: 1e-12,
            seed: 0,
        }
    }
}

/// The strategy parameters that follow from n and λ.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CmaConstants {
    /// Population λ.
    pub lambda: usize,
    /// Parents μ.
    pub mu: usize,
    /// Recombination weights, positive, summing to 1.
    pub weights: Vec<f64>,
    /// Variance-effective selection mass `1/Σwᵢ²`.
    pub mu_eff: f64,
    /// Step-size path learning rate.
    pub c_sigma: f64,
    /// Step-size damping.
    pub d_sigma: f64,
    /// Covariance path learning rate.
    pub c_c: f64,
    /// Rank-one learning rate.
    pub c_1: f64,
    /// Rank-μ learning rate.
    pub c_mu: f64,
    /// `E‖N(0, I)‖`.
    pub chi_n: f64,
}

impl CmaConstants {
    /// The defaults for dimension `n` and population `lambda`.
    pub fn new(n: usize, lambda: Option<usize>) -> CmaConstants {
        let nf = n as f64;
        let lambda = lambda
            .unwrap_or(4 + (3.0 * nf.ln()).floor() as usize)
            .max(2);
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let total: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / total).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu =
            (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        CmaConstants {
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }
}

/// CMA-ES maximization; see the module documentation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CmaEs {
    config: CmaEsConfig,
    constants: CmaConstants,
    start: Vec<f64>,
    mean: Vec<f64>,
    sigma: f64,
    /// Covariance C, row-major.
    covariance: Vec<f64>,
    /// Eigenvectors B (columns), row-major, and the square roots of the eigenvalues D.
    basis: Vec<f64>,
    scales: Vec<f64>,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    generation: usize,
    random: Random,
    /// The standard normal draws z of the pending samples.
    pending: Vec<Vec<f64>>,
    #[serde(with = "crate::real::vec")]
    recent_best: Vec<f64>,
    note: String,
    converged: Option<String>,
}

fn to_matrix(n: usize, rows: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(n, n, rows)
}

fn to_rows(m: &DMatrix<f64>) -> Vec<f64> {
    m.transpose().as_slice().to_vec()
}

impl CmaEs {
    /// A search from the mean `start`.
    pub fn new(start: Vec<f64>, config: CmaEsConfig) -> CmaEs {
        let n = start.len();
        let constants = CmaConstants::new(n.max(1), config.population);
        let identity = to_rows(&DMatrix::identity(n, n));
        CmaEs {
            sigma: config.sigma,
            random: Random::new(config.seed),
            constants,
            mean: start.clone(),
            start,
            covariance: identity.clone(),
            basis: identity,
            scales: vec![1.0; n],
            p_sigma: vec![0.0; n],
            p_c: vec![0.0; n],
            generation: 0,
            pending: Vec::new(),
            recent_best: Vec::new(),
            note: String::new(),
            converged: None,
            config,
        }
    }

    /// `B D z`.
    fn transform(&self, z: &[f64]) -> Vec<f64> {
        let n = z.len();
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| self.basis[i * n + j] * self.scales[j] * z[j])
                    .sum()
            })
            .collect()
    }

    /// `C^(−1/2) y = B D⁻¹ B' y`.
    fn whiten(&self, y: &[f64]) -> Vec<f64> {
        let n = y.len();
        let projected: Vec<f64> = (0..n)
            .map(|j| (0..n).map(|i| self.basis[i * n + j] * y[i]).sum::<f64>() / self.scales[j])
            .collect();
        (0..n)
            .map(|i| (0..n).map(|j| self.basis[i * n + j] * projected[j]).sum())
            .collect()
    }

    fn decompose(&mut self) -> Result<(), String> {
        let n = self.mean.len();
        let mut c = to_matrix(n, &self.covariance);
        c = (&c + c.transpose()) * 0.5;
        self.covariance = to_rows(&c);
        let eigen = c.symmetric_eigen();
        let smallest = eigen.eigenvalues.min();
        let largest = eigen.eigenvalues.max();
        if smallest.is_nan() || smallest <= 0.0 || largest / smallest > 1e14 {
            return Err(format!(
                "converged: the covariance is ill-conditioned (eigenvalues {smallest:e} … {largest:e})"
            ));
        }
        self.basis = to_rows(&eigen.eigenvectors);
        self.scales = eigen.eigenvalues.iter().map(|l| l.sqrt()).collect();
        Ok(())
    }

    fn tell_generation(&mut self, values: &[f64]) {
        let n = self.mean.len();
        let k = &self.constants;
        let mut order: Vec<usize> = (0..values.len()).collect();
        order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));

        // Steps y = B D z of the μ best, and their weighted mean.
        let steps: Vec<Vec<f64>> = order[..k.mu]
            .iter()
            .map(|&i| self.transform(&self.pending[i]))
            .collect();
        let mut y_w = vec![0.0; n];
        for (w, y) in k.weights.iter().zip(&steps) {
            for (acc, yi) in y_w.iter_mut().zip(y) {
                *acc += w * yi;
            }
        }
        for (m, y) in self.mean.iter_mut().zip(&y_w) {
            *m += self.sigma * y;
        }

        let whitened = self.whiten(&y_w);
        let ps_scale = (k.c_sigma * (2.0 - k.c_sigma) * k.mu_eff).sqrt();
        for (p, w) in self.p_sigma.iter_mut().zip(&whitened) {
            *p = (1.0 - k.c_sigma) * *p + ps_scale * w;
        }
        let ps_norm = self.p_sigma.iter().map(|p| p * p).sum::<f64>().sqrt();
        let generations = (self.generation + 1) as i32;
        let h_sigma = ps_norm / (1.0 - (1.0 - k.c_sigma).powi(2 * generations)).sqrt()
            < (1.4 + 2.0 / (n as f64 + 1.0)) * k.chi_n;
        let h = if h_sigma { 1.0 } else { 0.0 };
        let pc_scale = (k.c_c * (2.0 - k.c_c) * k.mu_eff).sqrt();
        for (p, y) in self.p_c.iter_mut().zip(&y_w) {
            *p = (1.0 - k.c_c) * *p + h * pc_scale * y;
        }

        let delta = (1.0 - h) * k.c_c * (2.0 - k.c_c);
        let keep = 1.0 - k.c_1 - k.c_mu;
        for i in 0..n {
            for j in 0..n {
                let rank_mu: f64 = k
                    .weights
                    .iter()
                    .zip(&steps)
                    .map(|(w, y)| w * y[i] * y[j])
                    .sum();
                let c = &mut self.covariance[i * n + j];
                *c =
                    keep * *c + k.c_1 * (self.p_c[i] * self.p_c[j] + delta * *c) + k.c_mu * rank_mu;
            }
        }
        self.sigma *= ((k.c_sigma / k.d_sigma) * (ps_norm / k.chi_n - 1.0)).exp();
        self.generation += 1;

        let best = values[order[0]];
        let window = 10 + (30.0 * n as f64 / k.lambda as f64).ceil() as usize;
        self.recent_best.push(best);
        if self.recent_best.len() > window {
            self.recent_best.remove(0);
        }
        self.note = format!(
            "generation {} best V̂ = {best}, σ = {:.3e}",
            self.generation, self.sigma
        );

        let spread = self
            .covariance
            .iter()
            .step_by(n + 1)
            .fold(0.0f64, |m, c| m.max(c.sqrt()));
        if self.sigma * spread < self.config.tol_x {
            self.converged = Some(format!(
                "converged: σ·max √Cᵢᵢ = {:e} < tol_x",
                self.sigma * spread
            ));
            return;
        }
        if self.recent_best.len() == window {
            let hi = self
                .recent_best
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            let lo = self
                .recent_best
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            if hi - lo <= self.config.tol_fun * hi.abs().max(1.0) {
                self.converged = Some(format!(
                    "converged: the last {window} best values lie within tol_fun"
                ));
                return;
            }
        }
        if let Err(reason) = self.decompose() {
            self.converged = Some(reason);
        }
    }
}

impl Optimizer for CmaEs {
    fn name(&self) -> &'static str {
        "cmaes"
    }

    fn start(&self) -> &[f64] {
        &self.start
    }

    fn ask(&mut self) -> Vec<Vec<f64>> {
        let n = self.mean.len();
        self.pending = (0..self.constants.lambda)
            .map(|_| self.random.normals(n))
            .collect();
        self.pending
            .iter()
            .map(|z| {
                let y = self.transform(z);
                self.mean
                    .iter()
                    .zip(&y)
                    .map(|(m, yi)| m + self.sigma * yi)
                    .collect()
            })
            .collect()
    }

    fn tell(&mut self, values: &[f64]) {
        assert_eq!(values.len(), self.pending.len(), "tell follows ask");
        self.tell_generation(values);
    }

    fn converged(&self) -> Option<String> {
        self.converged.clone()
    }

    fn recommendation(&self) -> Option<Vec<f64>> {
        Some(self.mean.clone())
    }

    fn note(&self) -> String {
        self.note.clone()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_constants_for_n_10_are_hansens() {
        let k = CmaConstants::new(10, None);
        assert_eq!((k.lambda, k.mu), (10, 5));
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() < tol;
        assert!(close(k.mu_eff, 3.1673, 5e-5), "{}", k.mu_eff);
        assert!(close(k.c_c, 0.29499, 5e-6), "{}", k.c_c);
        assert!(close(k.c_1, 0.015284, 5e-7), "{}", k.c_1);
        assert!(close(k.c_sigma, 0.2844, 5e-5), "{}", k.c_sigma);
        assert!(close(k.c_mu, 0.02015, 5e-6), "{}", k.c_mu);
        assert!(close(k.weights.iter().sum::<f64>(), 1.0, 1e-15));
    }

    #[test]
    fn state_round_trips_through_json() {
        let mut cma = CmaEs::new(vec![1.0, 2.0], CmaEsConfig::default());
        let batch = cma.ask();
        cma.tell(
            &batch
                .iter()
                .map(|x| -x[0] * x[0] - x[1] * x[1])
                .collect::<Vec<_>>(),
        );
        let saved = serde_json::to_string(&cma).unwrap();
        let mut back: CmaEs = serde_json::from_str(&saved).unwrap();
        assert_eq!(back.ask(), cma.ask());
    }
}
