//! Where the rollouts run: the task spec from the flags, the one builder of the
//! evaluator, its guard, and the Python workers of `gym:` environments.

pub(crate) mod builder;
pub(crate) mod guard;
pub(crate) mod objective_spec;
pub(crate) mod python_workers;
