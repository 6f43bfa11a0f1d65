//! `gym:ID`: a gymnasium environment, stepped by Python farm workers
//! (`python/pegasus/gym`). Rust holds only its interface, from the task spec, so
//! that the policy class, its parameter count and the coordinator's checks are the
//! same as for any other environment; it never steps it.

use std::collections::HashSet;
use std::sync::{Mutex, OnceLock};

use pegasus_core::{ActionSpace, Draws, ForeignSpaces, Simulator, Transition};

/// The interface of a gymnasium environment.
#[derive(Clone, Debug)]
pub struct Gym {
    id: &'static str,
    spaces: ForeignSpaces,
}

impl Gym {
    /// The environment `id` (`gym:…`) with the interface `spaces`.
    pub fn new(id: &str, spaces: ForeignSpaces) -> Gym {
        Gym {
            id: intern(id),
            spaces,
        }
    }
}

/// `id` as a `&'static str`, as [`Simulator::id`] returns it: each distinct id is
/// kept once per process.
fn intern(id: &str) -> &'static str {
    static IDS: OnceLock<Mutex<HashSet<&'static str>>> = OnceLock::new();
    let mut ids = IDS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(known) = ids.get(id) {
        return known;
    }
    let leaked: &'static str = Box::leak(id.to_string().into_boxed_str());
    ids.insert(leaked);
    leaked
}

/// Rust never steps a foreign environment: every evaluator that would (in process,
/// `sim step`, per-scenario episodes) refuses `gym:` ids before it gets here.
fn foreign(id: &str) -> ! {
    panic!("{id} is stepped by Python workers only; this caller should have refused it")
}

impl Simulator for Gym {
    fn id(&self) -> &'static str {
        self.id
    }
    fn state_dim(&self) -> usize {
        self.spaces.observation_dim
    }
    fn observation_dim(&self) -> usize {
        self.spaces.observation_dim
    }
    fn action_space(&self) -> ActionSpace {
        self.spaces.action_space()
    }
    fn is_foreign(&self) -> bool {
        true
    }
    fn default_horizon(&self) -> usize {
        self.spaces.default_horizon()
    }
    fn reset_draws(&self) -> Draws {
        Draws::NONE
    }
    fn step_draws(&self) -> Draws {
        Draws::NONE
    }
    fn reset(&self, _: &[f64], _: &mut [f64]) {
        foreign(self.id)
    }
    fn observe(&self, _: &[f64], _: &mut [f64]) {
        foreign(self.id)
    }
    fn step(&self, _: &mut [f64], _: &[f64], _: &[f64]) -> Transition {
        foreign(self.id)
    }
}
