//! What a run reads and writes: input files, the run directory, its history as
//! JSON lines and CSV, checkpoints and the config file.

pub(crate) mod checkpoint;
pub(crate) mod config_file;
pub(crate) mod history_csv;
pub(crate) mod input_files;
#[cfg(test)]
mod proptests;
pub(crate) mod run_dir;
