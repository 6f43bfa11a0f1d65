//! [`ShowArgs`]: the flags every long command shares for its output, and the printing
//! they choose.

use clap::Args;
use pegasus_session::{ProgressMode, SessionError};

use crate::progress_mode;

/// How a long command shows its progress on stderr and its result on stdout.
#[derive(Debug, Args)]
pub struct ShowArgs {
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// auto: a bar on a terminal, a line per batch otherwise; plain: a line per batch;
    /// none: no progress, warnings still (`--progress` alone: plain).
    #[arg(long, value_name = "HOW", default_value = "auto", num_args = 0..=1, default_missing_value = "plain", value_parser = progress_mode())]
    pub progress: ProgressMode,
    /// Print nothing but errors: no progress, no warnings, no result on stdout (train's
    /// run directory holds its result; compare --svg and landscape --svg their plot).
    #[arg(long, short, conflicts_with = "json")]
    pub quiet: bool,
}

impl ShowArgs {
    /// The progress mode, `--quiet` winning.
    pub fn mode(&self) -> ProgressMode {
        if self.quiet {
            ProgressMode::Quiet
        } else {
            self.progress
        }
    }

    /// Prints `report` as `--json` says, unless `--quiet`.
    pub fn print<T: serde::Serialize + std::fmt::Display>(
        &self,
        report: &T,
    ) -> Result<(), SessionError> {
        match self.quiet {
            true => Ok(()),
            false => pegasus_session::show(report, self.json),
        }
    }
}
