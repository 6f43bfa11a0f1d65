//! Ask/tell optimizers for PEGASUS's deterministic objective. They know nothing of
//! simulators: each asks for a batch of candidate parameter vectors (so a backend can
//! evaluate them in parallel), is told their values (larger is better), and draws
//! any randomness from its own seeded stream.
//!
//! - [`Optimizer`]: the ask/tell interface.
//! - [`run`]: the one loop (ask → evaluate → tell → record → stop?), keeping the best
//!   candidate ever evaluated.
//! - [`FiniteDifference`]: gradient ascent by finite differences with a batched
//!   backtracking line search.
//!
//! ```
//! use pegasus_optim::{FiniteDifference, FiniteDifferenceConfig, run};
//!
//! // Maximize −‖x − (1, 2)‖², optimum at (1, 2).
//! let mut fd = FiniteDifference::new(vec![0.0, 0.0], FiniteDifferenceConfig::default());
//! let mut f = |flat: &[f64]| -> Result<Vec<f64>, ()> {
//!     Ok(flat.chunks(2).map(|x| -((x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2))).collect())
//! };
//! let outcome = run(&mut fd, &mut f, 500, &mut |_| {}).unwrap();
//! assert!((outcome.best[0] - 1.0).abs() < 1e-6 && (outcome.best[1] - 2.0).abs() < 1e-6);
//! ```

#![deny(missing_docs)]

mod fd;
mod run;

pub use fd::{FiniteDifference, FiniteDifferenceConfig, Scheme};
pub use run::{BatchObjective, Outcome, Progress, Stop, run};

/// An ask/tell optimizer that maximizes.
pub trait Optimizer {
    /// The name used for `--optimizer`.
    fn name(&self) -> &'static str;
    /// The point the search started from.
    fn start(&self) -> &[f64];
    /// The next batch of candidates. Each `ask` is followed by exactly one `tell`.
    fn ask(&mut self) -> Vec<Vec<f64>>;
    /// The values of the last batch asked for, in the same order (−∞ for a candidate
    /// whose evaluation failed).
    fn tell(&mut self, values: &[f64]);
    /// `Some(reason)` once the optimizer has converged.
    fn converged(&self) -> Option<String>;
    /// What the last `tell` did, for logs and plots.
    fn note(&self) -> String;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn maximize(
        optimizer: &mut dyn Optimizer,
        f: impl Fn(&[f64]) -> f64,
        dim: usize,
        budget: usize,
    ) -> Outcome {
        let mut evaluate =
            |flat: &[f64]| -> Result<Vec<f64>, ()> { Ok(flat.chunks(dim).map(&f).collect()) };
        run(optimizer, &mut evaluate, budget, &mut |p| {
            if std::env::var("TRACE").is_ok() {
                eprintln!(
                    "{} {} {:.3e} {}",
                    p.iteration, p.evaluations, p.best_value, p.note
                )
            }
        })
        .unwrap()
    }

    fn rosenbrock(x: &[f64]) -> f64 {
        -x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum::<f64>()
    }

    #[test]
    fn fd_reaches_the_optimum_of_a_shifted_ellipsoid() {
        let f = |x: &[f64]| {
            -x.iter()
                .enumerate()
                .map(|(i, xi)| (i + 1) as f64 * (xi - 0.5 * i as f64).powi(2))
                .sum::<f64>()
        };
        let mut fd = FiniteDifference::new(vec![0.0; 5], FiniteDifferenceConfig::default());
        let outcome = maximize(&mut fd, f, 5, 5_000);
        for (i, xi) in outcome.best.iter().enumerate() {
            assert!((xi - 0.5 * i as f64).abs() < 1e-5, "x[{i}] = {xi}");
        }
    }

    #[test]
    fn fd_reaches_the_optimum_of_rosenbrock_in_2d() {
        let mut fd = FiniteDifference::new(vec![-1.2, 1.0], FiniteDifferenceConfig::default());
        let outcome = maximize(&mut fd, rosenbrock, 2, 20_000);
        assert!(outcome.best_value > -1e-6, "V = {}", outcome.best_value);
        assert!((outcome.best[0] - 1.0).abs() < 1e-3 && (outcome.best[1] - 1.0).abs() < 1e-3);
    }

    #[test]
    fn the_budget_is_never_exceeded_and_the_best_is_kept() {
        let mut fd = FiniteDifference::new(vec![3.0], FiniteDifferenceConfig::default());
        let outcome = maximize(&mut fd, |x| -x[0] * x[0], 1, 10);
        // First batch: θ and θ ± h (3); line search: 8 trials. 3 + 8 > 10, so one batch.
        assert_eq!((outcome.evaluations, outcome.iterations), (3, 1));
        assert_eq!(outcome.stop, Stop::Budget);
        assert_eq!(outcome.best, vec![3.0 - 0.03]);
    }

    #[test]
    fn fd_stops_on_a_flat_objective() {
        let mut fd = FiniteDifference::new(vec![1.0, 1.0], FiniteDifferenceConfig::default());
        let outcome = maximize(&mut fd, |_| 500.0, 2, 1000);
        assert_eq!(outcome.evaluations, 5);
        assert!(matches!(outcome.stop, Stop::Converged(ref r) if r.contains("gradient is zero")));
    }
}
