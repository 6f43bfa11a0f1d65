//! An environment of your own, outside the registry: a cart on a rail pushed toward
//! the origin, with a noisy push. It is all that `docs/adding-an-environment.md` asks
//! of a registry entry (the traits, a configuration, the lane step) and runs on the
//! serial, threaded and farm backends; this program is its own farm's worker.
//!
//! ```sh
//! cargo run --release --example custom_environment      # V̂ on each backend, the same bits
//! ```
//!
//! `tests/documentation.rs` runs it and checks that the backends agree bit for bit.

use std::sync::Arc;

use pegasus_core::{
    ActionSpace, Draws, Environment, Evaluator, Lane, LaneSimulator, LaneTransition, PolicyKind,
    PolicySpec, ScenarioSet, Simulator, Task, TaskSpec, Transition,
};
use pegasus_envs::{ConfigError, Configured, EnvError};
use pegasus_farm::{Farm, FarmOptions, InProcess, WorkerOptions};
use serde::Deserialize;

/// The environment's id in task specs.
const ID: &str = "example-rail";

/// Settable parameters, each with its default.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RailConfig {
    /// Standard deviation of the push's noise, as a fraction of the push.
    push_noise: f64,
}

impl Default for RailConfig {
    fn default() -> Self {
        RailConfig { push_noise: 0.1 }
    }
}

/// A cart on a rail: state `(x, v)`, observed whole; the action is a push in [−1, 1].
struct Rail {
    config: RailConfig,
}

impl Rail {
    fn new(config: RailConfig) -> Result<Rail, ConfigError> {
        if !(config.push_noise.is_finite() && config.push_noise >= 0.0) {
            return Err(ConfigError::Field {
                field: "push_noise",
                value: config.push_noise,
                requirement: "a finite number ≥ 0",
            });
        }
        Ok(Rail { config })
    }
}

/// Seconds per step.
const DT: f64 = 0.05;

impl Simulator for Rail {
    fn id(&self) -> &'static str {
        ID
    }
    fn state_dim(&self) -> usize {
        2
    }
    fn observation_dim(&self) -> usize {
        2
    }
    fn action_space(&self) -> ActionSpace {
        ActionSpace::Continuous {
            low: vec![-1.0],
            high: vec![1.0],
        }
    }
    fn default_horizon(&self) -> usize {
        200
    }
    fn reset_draws(&self) -> Draws {
        Draws::uniforms(2)
    }
    fn step_draws(&self) -> Draws {
        Draws::normals(1)
    }
    fn reset(&self, noise: &[f64], state: &mut [f64]) {
        // Start anywhere in x ∈ [−1, 1), v ∈ [−0.5, 0.5).
        state[0] = 2.0 * noise[0] - 1.0;
        state[1] = noise[1] - 0.5;
    }
    fn observe(&self, state: &[f64], observation: &mut [f64]) {
        self.observe_lanes(state, observation);
    }
    fn step(&self, state: &mut [f64], action: &[f64], noise: &[f64]) -> Transition {
        self.step_lanes(state, action, noise).into()
    }
}

impl LaneSimulator for Rail {
    fn observe_lanes<L: Lane>(&self, state: &[L], observation: &mut [L]) {
        observation.copy_from_slice(state);
    }

    fn step_lanes<L: Lane>(&self, state: &mut [L], action: &[L], noise: &[L]) -> LaneTransition<L> {
        let (x, v) = (state[0], state[1]);
        let push = action[0] * (L::splat(1.0) + L::splat(self.config.push_noise) * noise[0]);
        let v = v + L::splat(DT) * push;
        let x = x + L::splat(DT) * v;
        state[0] = x;
        state[1] = v;
        // Paid for distance from the origin and for effort; off the rail ends it.
        let reward = -(x * x + L::splat(0.1) * action[0] * action[0]);
        LaneTransition {
            reward,
            terminated: x.abs().gt(L::splat(3.0)),
        }
    }
}

impl Configured for Rail {
    type Config = RailConfig;

    fn from_config(config: RailConfig) -> Result<Rail, ConfigError> {
        Rail::new(config)
    }
}

/// The task of a spec for this environment: what the coordinator and every worker
/// build.
fn build_task(spec: &TaskSpec) -> Result<Task, EnvError> {
    let env: Arc<dyn Environment> = pegasus_envs::in_lanes::<Rail>(ID, spec.env_config.as_ref())?;
    pegasus_envs::task_of(spec, env)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).is_some_and(|a| a == "worker") {
        let options = WorkerOptions {
            build_task,
            ..WorkerOptions::from_args(&args)?
        };
        pegasus_farm::serve(&options)?;
        return Ok(());
    }
    let spec = TaskSpec {
        env: ID.into(),
        env_config: None,
        policy: PolicySpec {
            kind: PolicyKind::Linear,
            bias: false,
            hidden: vec![],
        },
        horizon: 200,
        discount: 1.0,
        scenarios: ScenarioSet::training(1, 64),
        spaces: None,
    };
    // Two candidates: do nothing, and push back toward the origin.
    let thetas = [0.0, 0.0, -2.0, -1.5];
    let task = build_task(&spec)?;
    let mut farm_options = FarmOptions::new(2, std::env::current_exe()?, vec!["worker".into()]);
    farm_options.build_task = build_task;
    let mut backends: Vec<(&str, Box<dyn Evaluator>)> = vec![
        ("serial", Box::new(InProcess::new(task.clone(), 1, 0))),
        ("threads", Box::new(InProcess::new(task, 2, 0))),
        ("farm", Box::new(Farm::start(&spec, farm_options)?)),
    ];
    let mut first: Option<Vec<u64>> = None;
    for (name, evaluator) in &mut backends {
        let values = evaluator.evaluate(&spec.scenarios, &thetas)?;
        let values = values.values().map_err(|e| format!("{e}"))?.to_vec();
        let bits: Vec<u64> = values.iter().map(|v| v.to_bits()).collect();
        println!("{name:<8} V̂ = {values:?}");
        if first.get_or_insert_with(|| bits.clone()) != &bits {
            return Err(format!("{name} gave other bits than serial").into());
        }
    }
    println!("the same bits on every backend");
    Ok(())
}
