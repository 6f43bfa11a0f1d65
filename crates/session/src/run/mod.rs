//! The run loop and what it drives: the optimizer, the progress view, the scaling
//! of parameters, and REINFORCE's episodes.

pub(crate) mod optimizer_choice;
pub(crate) mod progress_view;
pub(crate) mod reinforce_episodes;
pub(crate) mod run_loop;
pub(crate) mod scaling;
