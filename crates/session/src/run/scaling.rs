//! Searching in natural units: without `--step`, the optimizer works on `u` with
//! θ = D ⊙ u, where D holds each parameter's natural scale
//! ([`PolicyClass::parameter_scale`]). A unit step in `u` then moves every output by
//! about its action range whatever the observation's units: mountain car's speed of
//! 0.07 gets a gain scale of 16, its position of ±0.9 one of 1. D's entries are
//! powers of two, so θ → u → θ is exact and resuming gives the same bits. With
//! `--step`, D is all ones and the search is in θ itself, as the step's user asked.

use pegasus_core::{PolicyClass, Simulator};

use crate::run::optimizer_choice::Hyperparameters;

/// The map between the optimizer's `u` and the policy's θ.
#[derive(Clone, Debug, PartialEq)]
pub struct Scaling {
    /// D, or empty for the identity.
    factors: Vec<f64>,
}

impl Scaling {
    /// θ = u.
    pub fn identity() -> Scaling {
        Scaling {
            factors: Vec::new(),
        }
    }

    /// The scaling a run with `settings` uses for policies of `class` on `sim`.
    pub fn for_run(
        settings: &Hyperparameters,
        class: &PolicyClass,
        sim: &dyn Simulator,
    ) -> Scaling {
        if settings.step.is_some() {
            return Scaling::identity();
        }
        let factors = class.parameter_scale(&sim.observation_scale());
        match factors.iter().all(|f| *f == 1.0) {
            true => Scaling::identity(),
            false => Scaling { factors },
        }
    }

    /// θ of `u` (one point, or a flat batch of points).
    pub fn to_theta(&self, u: &[f64]) -> Vec<f64> {
        self.apply(u, |x, d| x * d)
    }

    /// `u` of θ.
    pub fn to_search(&self, theta: &[f64]) -> Vec<f64> {
        self.apply(theta, |x, d| x / d)
    }

    fn apply(&self, points: &[f64], op: fn(f64, f64) -> f64) -> Vec<f64> {
        if self.factors.is_empty() {
            return points.to_vec();
        }
        points
            .iter()
            .zip(self.factors.iter().cycle())
            .map(|(x, d)| op(*x, *d))
            .collect()
    }
}
