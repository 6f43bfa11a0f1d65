//! The core of pegasus-farm: scenarios, deterministic simulators, policies and the
//! PEGASUS objective, with no I/O and no processes.
//!
//! PEGASUS (Ng & Jordan, UAI 2000) fixes a simulator's random numbers in advance, as
//! `m` *scenarios*, so that the averaged payoff `V̂(θ) = (1/m) Σ_i payoff(θ, scenario i)`
//! is a deterministic function of the policy parameters θ.
//!
//! - [`ScenarioSet`]: `m` scenarios from a seed; scenario `i`'s numbers depend only on
//!   (seed, split, i, step).
//! - [`Simulator`]: `s' = g(s, a, p)` as a pure function of state, action and draws.
//! - [`PolicyClass`]: how a flat θ and an observation become an action.
//! - [`Task`]: simulator + policy class + [`Horizon`]; [`Task::payoffs`] is the one
//!   code path that computes payoffs, for every backend.
//! - [`TaskSpec`]: the task as data, the one message every worker and rank receives.
//! - [`Evaluator`]: the backend interface; [`reduction`] is the one reduction (a fixed
//!   binary tree over the scenarios), so every backend gives the same bits.
//!
//! ```
//! use std::sync::Arc;
//! use pegasus_core::{
//!     ActionSpace, Draws, Evaluation, Horizon, NoiseCache, PolicyClass, PolicyKind,
//!     ScenarioSet, Simulator, Task, Transition,
//! };
//!
//! /// A point pushed by the action and jostled by noise; reward −x².
//! struct Drift;
//! impl Simulator for Drift {
//!     fn id(&self) -> &'static str { "drift" }
//!     fn state_dim(&self) -> usize { 1 }
//!     fn observation_dim(&self) -> usize { 1 }
//!     fn action_space(&self) -> ActionSpace {
//!         ActionSpace::Continuous { low: vec![-1.0], high: vec![1.0] }
//!     }
//!     fn default_horizon(&self) -> usize { 50 }
//!     fn reset_draws(&self) -> Draws { Draws::uniforms(1) }
//!     fn step_draws(&self) -> Draws { Draws::normals(1) }
//!     fn reset(&self, noise: &[f64], state: &mut [f64]) { state[0] = 2.0 * noise[0] - 1.0 }
//!     fn observe(&self, state: &[f64], obs: &mut [f64]) { obs[0] = state[0] }
//!     fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
//!         state[0] += action[0] + 0.1 * noise[0];
//!         Transition { reward: -state[0] * state[0], terminated: false }
//!     }
//! }
//!
//! let policy = PolicyClass::new(PolicyKind::Linear, 1, Drift.action_space(), false).unwrap();
//! let horizon = Horizon { steps: 50, discount: 1.0 };
//! let task = Task::new(Arc::new(Drift), policy, horizon).unwrap();
//! let scenarios = ScenarioSet::training(1, 8);
//! let thetas = [0.0, -0.5, -1.0]; // three candidate gains, one parameter each
//! let mut payoffs = vec![0.0; 3 * 8];
//! let steps = task.payoffs(&scenarios, &thetas, 0..8, &mut NoiseCache::new(0), &mut payoffs);
//! let values = Evaluation::from_payoffs(8, payoffs, steps);
//! let v = values.values().unwrap();
//! assert!(v[1] > v[0], "pushing back toward 0 beats doing nothing");
//! ```

#![deny(missing_docs)]

mod chacha;
mod evaluation;
mod foreign;
mod lane_refill;
mod lane_rollout;
mod lane_workspace;
mod noise_cache;
mod normal;
mod policy;
pub mod reduction;
mod rollout;
mod scenario;
pub mod schedule;
mod simulator;
mod spec;
mod statistics;
mod stop;
mod task;

pub use evaluation::{
    BackendInfo, BatchTiming, EvalError, Evaluation, Evaluator, Fault, Quantity, check_batch,
    check_candidate,
};
pub use foreign::{
    FOREIGN_DEFAULT_HORIZON, ForeignActions, ForeignSpaces, GYM_PREFIX, interface_numbers,
    is_foreign,
};
pub use lane_rollout::InLanes;
pub use noise_cache::NoiseCache;
pub use normal::standard_normal_quantile;
pub use pegasus_lanes::{Isa, Lane};
pub use policy::{
    LayerFile, MAX_LAYERS, MAX_WIDTH, PolicyClass, PolicyError, PolicyFile, PolicyKind, StepView,
    logistic, softmax,
};
pub use reduction::{Cell, NodeId, Reduced, TreeMerger, piece_level, pieces};
pub use rollout::{Episode, Horizon, Workspace, rollout, rollout_observed};
pub use scenario::{
    Channel, Draws, MAX_SCENARIOS, NoiseShape, NoiseTape, ScenarioNoise, ScenarioSet, Split, slices,
};
pub use schedule::PieceQueues;
pub use simulator::{
    ActionSpace, InputError, LaneSimulator, LaneTransition, Payoff, Simulator, Transition,
    validate_action, validate_state_numbers,
};
pub use spec::{PolicySpec, SpecError, TaskSpec};
pub use statistics::ObservationStatistics;
pub use stop::{CleanupGuard, cleanup_pending, request_stop, stop_requested, take_stop};
pub use task::{BatchRange, Environment, Task, TaskError};
