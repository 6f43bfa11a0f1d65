//! One file per subcommand, named after it.

pub(crate) mod bench;
pub(crate) mod compare;
pub(crate) mod envs;
pub(crate) mod eval;
pub(crate) mod kernels;
pub(crate) mod landscape;
pub(crate) mod lqg_optimum;
pub(crate) mod plot;
pub(crate) mod sim;
pub(crate) mod train;
