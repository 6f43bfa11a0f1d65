//! A run directory's history and checkpoint, written after every batch, and the
//! atomic write every artifact goes through.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};

use pegasus_core::PolicyClass;
use pegasus_optim::{AnyOptimizer, RunState};

use crate::artifacts::checkpoint::Checkpoint;
use crate::process::error::SessionError;
use crate::run::scaling::Scaling;

/// A run directory's history and checkpoint, written after every batch.
pub struct RunDir {
    history_path: PathBuf,
    history: BufWriter<File>,
    /// `history.csv`, row for line.
    csv: crate::artifacts::history_csv::CsvHistory,
    checkpoint: PathBuf,
    identity: String,
    /// The class and environment of `best_policy.json`, and the bits last written.
    best: Option<(PolicyClass, String, Scaling, Vec<u64>)>,
    /// Wall time spent by the run's earlier invocations (resumed runs).
    pub(crate) seconds_before: f64,
}

/// Writes `bytes` to `path` through a temporary file and a rename, so a run killed
/// mid-write leaves the previous file intact; a failed write leaves no temporary.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), SessionError> {
    let mut temporary = path.as_os_str().to_owned();
    temporary.push(".partial");
    let temporary = PathBuf::from(temporary);
    let written = std::fs::write(&temporary, bytes)
        .map_err(SessionError::io("write", &temporary))
        .and_then(|()| {
            std::fs::rename(&temporary, path).map_err(SessionError::io("replace", path))
        });
    if written.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
    written
}

impl RunDir {
    /// The history file name in a run directory.
    pub const HISTORY: &str = "history.jsonl";
    /// The checkpoint file name in a run directory.
    pub const CHECKPOINT: &str = "checkpoint.bin";
    /// The best policy so far, rewritten whenever it improves: what survives a run
    /// that cannot finish (a full disk, a kill).
    pub const BEST_POLICY: &str = "best_policy.json";

    /// Opens the history of the run in `dir` for `identity`: a new one, or (resuming
    /// after `(batches, seconds)`) the old one cut back to those batches, so that
    /// history and checkpoint agree, with its clock going on from those seconds.
    pub fn open(
        dir: &Path,
        identity: String,
        resume_after: Option<(usize, f64)>,
    ) -> Result<RunDir, SessionError> {
        let history_path = dir.join(Self::HISTORY);
        let (kept, seconds_before) = match resume_after {
            Some((iterations, seconds)) => (history_prefix(&history_path, iterations)?, seconds),
            None => (String::new(), 0.0),
        };
        let mut file = OpenOptions::new()
            .create(true)
            .write(true)
            .truncate(true)
            .open(&history_path)
            .map_err(SessionError::io("write", &history_path))?;
        file.write_all(kept.as_bytes())
            .map_err(SessionError::io("write", &history_path))?;
        let csv = crate::artifacts::history_csv::CsvHistory::create(dir, &kept)?;
        Ok(RunDir {
            history: BufWriter::new(file),
            csv,
            history_path,
            checkpoint: dir.join(Self::CHECKPOINT),
            identity,
            best: None,
            seconds_before,
        })
    }

    /// Keeps `best_policy.json` up to date with the run's best point, a policy of
    /// `class` for environment `env`.
    pub fn track_best_policy(&mut self, class: PolicyClass, env: &str, scaling: Scaling) {
        self.best = Some((class, env.to_string(), scaling, Vec::new()));
    }

    /// Appends one line to the history (and its row to `history.csv`), flushed.
    pub fn append(&mut self, line: &serde_json::Value) -> Result<(), SessionError> {
        writeln!(self.history, "{line}")
            .and_then(|()| self.history.flush())
            .map_err(SessionError::io("write", &self.history_path))?;
        self.csv.append(line)
    }

    /// Records a batch: its history line, then the checkpoint after it.
    pub(crate) fn record(
        &mut self,
        line: &serde_json::Value,
        optimizer: &AnyOptimizer,
        state: &RunState,
        faulted: usize,
        seconds: f64,
    ) -> Result<(), SessionError> {
        self.append(line)?;
        if let Some((class, env, scaling, written)) = &mut self.best {
            let bits: Vec<u64> = state.best.iter().map(|x| x.to_bits()).collect();
            if !state.best.is_empty() && bits != *written {
                let file = class.to_file(&scaling.to_theta(&state.best), env);
                let text = serde_json::to_string_pretty(&file).expect("a policy serializes") + "\n";
                let path = self.checkpoint.with_file_name(Self::BEST_POLICY);
                write_atomically(&path, text.as_bytes())?;
                *written = bits;
            }
        }
        self.save(optimizer, state, faulted, None, seconds)
    }

    /// Writes the checkpoint; `finished` marks the end of the run.
    pub(crate) fn save(
        &self,
        optimizer: &AnyOptimizer,
        state: &RunState,
        faulted: usize,
        finished: Option<String>,
        seconds: f64,
    ) -> Result<(), SessionError> {
        let checkpoint = Checkpoint {
            identity: self.identity.clone(),
            optimizer: optimizer.clone(),
            state: state.clone(),
            faulted,
            finished,
            seconds,
        };
        write_atomically(&self.checkpoint, &checkpoint.encode())
    }
}

/// The history lines of the first `iterations` batches.
fn history_prefix(path: &Path, iterations: usize) -> Result<String, SessionError> {
    let file = match File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(String::new()),
        Err(e) => return Err(SessionError::io("read", path)(e)),
    };
    let mut kept = String::new();
    for line in BufReader::new(file).lines() {
        let line = line.map_err(SessionError::io("read", path))?;
        let iteration = serde_json::from_str::<serde_json::Value>(&line)
            .ok()
            .and_then(|v| v["iteration"].as_u64());
        match iteration {
            Some(i) if i as usize <= iterations => {
                kept.push_str(&line);
                kept.push('\n');
            }
            _ => break,
        }
    }
    Ok(kept)
}
