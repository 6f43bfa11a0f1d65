//! The simulators of pegasus-farm, one file each, and the registry that builds them
//! from an id and an optional JSON configuration.
//!
//! Every simulator is a deterministic function of (state, action, the scenario's
//! draws); see [`pegasus_core::Simulator`]. Each file opens with its source, its
//! state and action tables, its noise model and its defaults.
//!
//! ```
//! let env = pegasus_envs::build("cartpole", None).unwrap();
//! assert_eq!(env.simulator().observation_dim(), 4);
//! let Err(err) = pegasus_envs::build("cartpol", None) else { panic!("no such env") };
//! assert!(err.to_string().starts_with("unknown environment `cartpol`"));
//! ```

#![deny(missing_docs)]

mod acrobot;
mod bicycle;
mod cartpole;
mod gym;
mod helicopter;
mod lqg;
mod mountain_car;
mod pendulum;

use std::sync::Arc;

use pegasus_core::{Environment, InLanes, LaneSimulator};
use serde::de::DeserializeOwned;

pub use acrobot::{Acrobot, AcrobotConfig};
pub use bicycle::{Bicycle, BicycleConfig};
pub use cartpole::{BALANCING_POLICY, CartPole, CartPoleConfig};
pub use gym::Gym;
pub use helicopter::{
    CRASH_STEP_PENALTY, EPISODE_STEPS, HOVERING_POLICY, Helicopter, HelicopterConfig,
};
pub use lqg::{GainError, Lqg, LqgConfig, LqgError, LqgOptimum, RiccatiFailure};
pub use mountain_car::{MountainCar, MountainCarConfig};
pub use pendulum::{Pendulum, PendulumConfig};

/// One line of the registry: everything the rest of the workspace knows of an
/// environment, and how to build it.
#[derive(Clone, Copy, Debug)]
pub struct EnvInfo {
    /// The id used on the command line.
    pub id: &'static str,
    /// What it is, in a few words.
    pub summary: &'static str,
    /// Whether its default linear policy has an offset (a pure gain otherwise).
    pub default_bias: bool,
    /// Builds it from its JSON configuration (`None`: the defaults).
    build: Builder,
}

type Builder =
    fn(&'static str, Option<&serde_json::Value>) -> Result<Arc<dyn Environment>, EnvError>;

/// A simulator the registry can hold: built from a configuration of named fields, and
/// stepping in lanes. The registry builds every entry through [`in_lanes`], so an
/// environment without lanes cannot be registered, and none runs the scalar path by
/// mistake.
pub trait Configured: LaneSimulator + Sized + 'static {
    /// Its configuration, a JSON object of named fields, each with a default.
    type Config: DeserializeOwned + Default;
    /// The simulator, or the field of `config` that does not make one.
    fn from_config(config: Self::Config) -> Result<Self, ConfigError>;
}

/// Builds `S` from `config` over its defaults, in lanes: the builder of every
/// registry row, and of an environment kept outside the registry
/// (`examples/custom_environment.rs`).
pub fn in_lanes<S: Configured>(
    env: &'static str,
    config: Option<&serde_json::Value>,
) -> Result<Arc<dyn Environment>, EnvError> {
    let simulator =
        S::from_config(parse(env, config)?).map_err(|error| EnvError::Config { env, error })?;
    Ok(Arc::new(InLanes(simulator)))
}

/// Every environment, in the order `pegasus envs` lists them.
pub const ENVIRONMENTS: &[EnvInfo] = &[
    EnvInfo {
        id: "cartpole",
        summary: "CartPole-v1 (gymnasium 1.4.0) with wind gusts",
        default_bias: true,
        build: in_lanes::<CartPole>,
    },
    EnvInfo {
        id: "pendulum",
        summary: "Pendulum-v1 (gymnasium 1.4.0) with a disturbance torque",
        default_bias: true,
        build: in_lanes::<Pendulum>,
    },
    EnvInfo {
        id: "mountaincar-continuous",
        summary: "MountainCarContinuous-v0 (gymnasium 1.4.0, float32) with a force disturbance",
        default_bias: true,
        build: in_lanes::<MountainCar>,
    },
    EnvInfo {
        id: "acrobot",
        summary: "Acrobot-v1 (gymnasium 1.4.0) with a torque disturbance",
        default_bias: true,
        build: in_lanes::<Acrobot>,
    },
    EnvInfo {
        id: "lqg",
        summary: "linear-quadratic-Gaussian POMDP with a steady-state Kalman filter",
        default_bias: false,
        build: in_lanes::<Lqg>,
    },
    EnvInfo {
        id: "helicopter-hover",
        summary: "RL-Competition 2008 helicopter hover (XCell Tempest) in wind",
        default_bias: true,
        build: in_lanes::<Helicopter>,
    },
    EnvInfo {
        id: "bicycle",
        summary: "Randløv & Alstrøm bicycle: balance and ride to a goal",
        default_bias: true,
        build: in_lanes::<Bicycle>,
    },
];

/// What every `gym:ID` is (a linear policy has an offset).
const GYM_INFO: EnvInfo = EnvInfo {
    id: "gym:ID",
    summary: "a gymnasium environment, stepped by Python farm workers (--backend farm)",
    default_bias: true,
    build: |id, _| Err(EnvError::Foreign { id: id.to_string() }),
};

/// Why an environment could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// No environment has this id.
    #[error("unknown environment `{id}` (known: {known})")]
    Unknown {
        /// The id asked for.
        id: String,
        /// The ids there are, comma-separated.
        known: String,
    },
    /// The configuration is not a JSON object of the environment's fields (an
    /// unknown field, a number where a list belongs, ...).
    #[error("bad configuration for {env}: {error}")]
    Parse {
        /// The environment id.
        env: &'static str,
        /// What serde found, naming the field.
        error: serde_json::Error,
    },
    /// The configuration is not a JSON object (serde would read a list as the
    /// fields in order, silently).
    #[error("bad configuration for {env}: it must be a JSON object of named fields, not {found}")]
    NotAnObject {
        /// The environment id.
        env: &'static str,
        /// What it is, shortened.
        found: String,
    },
    /// The configuration parsed but its values do not make an environment.
    #[error("bad configuration for {env}: {error}")]
    Config {
        /// The environment id.
        env: &'static str,
        /// What is wrong, naming the field.
        error: ConfigError,
    },
    /// A `gym:` environment asked of something that steps environments in Rust.
    #[error(
        "{id} is a gymnasium environment: only Python farm workers step it (train or eval it with --backend farm)"
    )]
    Foreign {
        /// The id asked for.
        id: String,
    },
    /// A task spec out of range.
    #[error(transparent)]
    Spec(pegasus_core::SpecError),
    /// The spec's policy class does not fit the environment.
    #[error("the policy class does not fit {env}: {error}")]
    Policy {
        /// The environment id.
        env: &'static str,
        /// Why.
        error: pegasus_core::PolicyError,
    },
    /// The task could not be put together.
    #[error(transparent)]
    Task(pegasus_core::TaskError),
}

/// Why an environment's constructor refused its configuration; the message names
/// the field.
#[derive(Clone, Debug, thiserror::Error, PartialEq)]
#[non_exhaustive]
pub enum ConfigError {
    /// A number outside the range the field allows.
    #[error("`{field}` must be {requirement}, not {value}")]
    Field {
        /// The field, as in the JSON configuration.
        field: &'static str,
        /// The value given.
        value: f64,
        /// What it must be (`"a finite number ≥ 0"`, `"finite"`).
        requirement: &'static str,
    },
    /// The LQG system's matrices do not make a solvable system.
    #[error(transparent)]
    Lqg(#[from] LqgError),
}

/// The registry entry for `id`.
pub fn info(id: &str) -> Result<&'static EnvInfo, EnvError> {
    if pegasus_core::is_foreign(id) {
        return Ok(&GYM_INFO);
    }
    ENVIRONMENTS
        .iter()
        .find(|e| e.id == id)
        .ok_or_else(|| EnvError::Unknown {
            id: id.to_string(),
            known: ENVIRONMENTS
                .iter()
                .map(|e| e.id)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// Builds environment `id`, with `config` (a JSON object of its parameters) over
/// its defaults.
pub fn build(
    id: &str,
    config: Option<&serde_json::Value>,
) -> Result<Arc<dyn Environment>, EnvError> {
    if pegasus_core::is_foreign(id) {
        return Err(EnvError::Foreign { id: id.to_string() });
    }
    let info = info(id)?;
    (info.build)(info.id, config)
}

/// The LQG system of `config` (the double integrator by default), validated and solved.
pub fn lqg(config: Option<&serde_json::Value>) -> Result<Lqg, EnvError> {
    Lqg::from_config(parse("lqg", config)?).map_err(|error| EnvError::Config { env: "lqg", error })
}

fn parse<C: DeserializeOwned + Default>(
    env: &'static str,
    config: Option<&serde_json::Value>,
) -> Result<C, EnvError> {
    match config {
        None => Ok(C::default()),
        Some(value) if !value.is_object() => {
            let text = value.to_string();
            let found = match text.char_indices().nth(40) {
                Some((cut, _)) => format!("{}…", &text[..cut]),
                None => text,
            };
            Err(EnvError::NotAnObject { env, found })
        }
        Some(value) => C::deserialize(value).map_err(|error| EnvError::Parse { env, error }),
    }
}

/// Refuses negative or non-finite scales, naming the field.
fn check_non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Field {
            field,
            value,
            requirement: "a finite number ≥ 0",
        })
    }
}

/// The environment of a spec: built over its config, or for a `gym:` id the
/// interface the spec holds.
pub fn build_of_spec(spec: &pegasus_core::TaskSpec) -> Result<Arc<dyn Environment>, EnvError> {
    Ok(match &spec.spaces {
        Some(spaces) => Arc::new(Gym::new(&spec.env, spaces.clone())),
        None => build(&spec.env, spec.env_config.as_ref())?,
    })
}

/// The task a spec describes: its environment built over its config, its policy class
/// for that environment, its horizon. Coordinators, farm workers and MPI ranks all
/// build their task here, so they build the same one.
pub fn build_task(spec: &pegasus_core::TaskSpec) -> Result<pegasus_core::Task, EnvError> {
    spec.validate().map_err(EnvError::Spec)?;
    task_of(spec, build_of_spec(spec)?)
}

/// The task of `spec` on the environment `env` (built from the spec's id and config
/// by the caller): its policy class, horizon and discount, checked.
pub fn task_of(
    spec: &pegasus_core::TaskSpec,
    env: Arc<dyn Environment>,
) -> Result<pegasus_core::Task, EnvError> {
    spec.validate().map_err(EnvError::Spec)?;
    let sim = env.simulator();
    let class = pegasus_core::PolicyClass::new(
        spec.policy.kind,
        sim.observation_dim(),
        sim.action_space(),
        spec.policy.bias,
    )
    .and_then(|class| class.with_hidden(&spec.policy.hidden))
    .map_err(|error| EnvError::Policy {
        env: sim.id(),
        error,
    })?;
    let horizon = pegasus_core::Horizon {
        steps: spec.horizon,
        discount: spec.discount,
    };
    pegasus_core::Task::new(env, class, horizon).map_err(EnvError::Task)
}
