//! The one run loop around a PEGASUS optimizer: ask → evaluate → tell → record →
//! checkpoint → stop?, with the run directory it records into.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use pegasus_core::{Evaluator, Fault, PolicyClass, ScenarioSet};
use pegasus_optim::{AnyOptimizer, InputStatistics, Progress, RunState, Stop};
use serde_json::json;

use crate::checkpoint::Checkpoint;
use crate::error::SessionError;
use crate::scaling::Scaling;

/// What a training run produced.
#[derive(Clone, Debug)]
pub struct Trained {
    /// The best parameters found, for `class`.
    pub theta: Vec<f64>,
    /// Their policy class (the deterministic mean policy for reinforce).
    pub class: PolicyClass,
    /// Objective evaluations (reinforce: episodes).
    pub evaluations: usize,
    /// Rollouts spent.
    pub rollouts: usize,
    /// Batches (reinforce: updates).
    pub iterations: usize,
    /// Why it ended.
    pub stop: String,
    /// Wall time.
    pub seconds: f64,
    /// Candidates with a non-finite payoff.
    pub faulted: usize,
    /// V̂ of `theta` as the run evaluated it (PEGASUS runs; reinforce never does).
    pub best_value: Option<f64>,
    /// (rollouts spent, best V̂ so far; reinforce: the batch's mean return) after each
    /// batch of this invocation.
    pub curve: Vec<(usize, f64)>,
}

/// Held-out checks during a run: V̂ of the best point so far on `scenarios`, after
/// every `every` batches. The optimizer never sees them.
#[derive(Clone, Copy, Debug)]
pub struct HeldoutChecks {
    /// The held-out scenarios.
    pub scenarios: ScenarioSet,
    /// Batches between checks (0: none).
    pub every: usize,
}

/// A run directory's history and checkpoint, written after every batch.
pub struct RunDir {
    history_path: PathBuf,
    history: BufWriter<File>,
    /// `history.csv`, row for line.
    csv: crate::history_csv::CsvHistory,
    checkpoint: PathBuf,
    identity: String,
    /// The class and environment of `best_policy.json`, and the bits last written.
    best: Option<(PolicyClass, String, Scaling, Vec<u64>)>,
    /// Wall time spent by the run's earlier invocations (resumed runs).
    seconds_before: f64,
}

/// Writes a line for the user on stderr. A closed or full stderr (`2>/dev/full`) must
/// not stop a run: the line is dropped.
pub(crate) fn tell_user(line: std::fmt::Arguments<'_>) {
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// The number as JSON, or null when it is not finite.
pub(crate) fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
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
        let csv = crate::history_csv::CsvHistory::create(dir, &kept)?;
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
    fn record(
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
    fn save(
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

/// Runs a PEGASUS optimizer from (`optimizer`, `state`) on the training scenarios
/// through `evaluator` within `budget` evaluations, recording every batch in `run_dir`
/// (if any), shown on `progress`, with the best point checked on held-out scenarios as
/// `checks` says. The optimizer searches `u`, with θ = `scaling`(u).
/// ARS V2's observation statistics come from the evaluator too, so under the farm the
/// workers compute them.
#[allow(clippy::too_many_arguments)]
pub fn optimize(
    evaluator: &mut dyn Evaluator,
    training: &ScenarioSet,
    scaling: &Scaling,
    mut optimizer: AnyOptimizer,
    mut state: RunState,
    faulted: usize,
    budget: usize,
    mut run_dir: Option<&mut RunDir>,
    checks: Option<HeldoutChecks>,
    progress: &mut crate::progress::ProgressView,
) -> Result<Trained, SessionError> {
    let started = Instant::now();
    let mut curve = Vec::new();
    if state.evaluations > 0 {
        progress.resume_at(state.evaluations as u64);
    }
    let before = run_dir.as_deref().map_or(0.0, |d| d.seconds_before);
    let seconds = || before + started.elapsed().as_secs_f64();
    let class = evaluator.task().policy().clone();
    if let Some(dir) = run_dir.as_deref_mut() {
        dir.track_best_policy(
            class.clone(),
            evaluator.task().simulator().id(),
            scaling.clone(),
        );
    }
    let mut faulted = faulted;
    let mut first_fault: Option<Fault> = None;
    let stop = {
        let evaluator = std::cell::RefCell::new(&mut *evaluator);
        let faults = std::cell::RefCell::new((&mut faulted, &mut first_fault));
        let mut evaluate = |points: &[f64]| -> Result<Vec<f64>, SessionError> {
            let evaluation = evaluator
                .borrow_mut()
                .evaluate(training, &scaling.to_theta(points))
                .map_err(|e| crate::signals::stopped_in_batch(e.into()))?;
            let mut faults = faults.borrow_mut();
            *faults.0 += evaluation.faults().len();
            if faults.1.is_none() {
                *faults.1 = evaluation.faults().first().copied();
            }
            Ok(evaluation.values_or(f64::NEG_INFINITY))
        };
        let mut inputs = |point: &[f64]| -> Result<InputStatistics, SessionError> {
            let s = evaluator
                .borrow_mut()
                .observation_statistics(training, &scaling.to_theta(point))?;
            Ok(InputStatistics {
                count: s.count,
                sum: s.sum,
                sum_squares: s.sum_squares,
            })
        };
        let mut observe = |p: &Progress, state: &RunState, optimizer: &AnyOptimizer| {
            let heldout = match checks {
                Some(c)
                    if c.every > 0
                        && p.iteration.is_multiple_of(c.every)
                        && !state.best.is_empty() =>
                {
                    let evaluation = (evaluator.borrow_mut())
                        .evaluate(&c.scenarios, &scaling.to_theta(&state.best))
                        .map_err(|e| crate::signals::stopped_in_batch(e.into()))?;
                    evaluation.values().ok().map(|v| v[0])
                }
                _ => None,
            };
            if let Some(value) = heldout {
                progress.heldout(value);
            }
            let line = json!({
                "iteration": p.iteration,
                "evaluations": p.evaluations,
                "batch_best": finite(p.batch_best),
                "best": finite(p.best_value),
                "heldout": heldout.map_or(serde_json::Value::Null, finite),
                "seconds": seconds(),
                "note": p.note,
            });
            if let Some(dir) = run_dir.as_deref_mut() {
                let faulted = *faults.borrow().0;
                dir.record(&line, optimizer, state, faulted, seconds())?;
            }
            curve.push((p.evaluations * training.count, p.best_value));
            progress.batch(
                p.iteration,
                p.evaluations as u64,
                "best V̂",
                p.best_value,
                format_args!(
                    "batch {:>4}  evaluations {:>7}  best V̂ {:<14}  {}",
                    p.iteration,
                    p.evaluations,
                    crate::human::significant(p.best_value, 8),
                    p.note
                ),
            );
            crate::signals::check()
        };
        pegasus_optim::run(
            &mut optimizer,
            &mut state,
            &mut evaluate,
            Some(&mut inputs),
            budget,
            &mut observe,
        )?
    };
    let stop = match stop {
        Stop::Budget => "evaluation budget reached".to_string(),
        Stop::Converged(reason) => reason,
    };
    if state.iterations == 0 {
        return Err(SessionError::BudgetTooSmall { budget });
    }
    if let Some(dir) = run_dir {
        dir.save(&optimizer, &state, faulted, Some(stop.clone()), seconds())?;
    }
    if !state.best_value.is_finite()
        && let Some(fault) = first_fault
    {
        return Err(SessionError::AllFaulted(fault));
    }
    if let Some(fault) = first_fault {
        progress.warn(format_args!(
            "warning: {faulted} candidates had non-finite payoffs and were ranked last (first: {fault})"
        ));
    }
    Ok(Trained {
        theta: scaling.to_theta(&state.best),
        class,
        evaluations: state.evaluations,
        rollouts: state.evaluations * training.count,
        iterations: state.iterations,
        stop,
        seconds: seconds(),
        faulted,
        best_value: Some(state.best_value),
        curve,
    })
}

impl Trained {
    /// The result of a run that had already finished when it was resumed.
    pub fn finished(
        class: PolicyClass,
        scaling: &Scaling,
        state: RunState,
        faulted: usize,
        stop: String,
        scenarios: usize,
        seconds: f64,
    ) -> Trained {
        Trained {
            rollouts: state.evaluations * scenarios,
            evaluations: state.evaluations,
            iterations: state.iterations,
            best_value: Some(state.best_value),
            theta: scaling.to_theta(&state.best),
            class,
            stop,
            seconds,
            faulted,
            curve: Vec::new(),
        }
    }
}

/// V̂ with standard errors on the training and held-out scenarios.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    /// On the training scenarios.
    pub objective: f64,
    /// Its standard error.
    pub standard_error: Option<f64>,
    /// On the held-out scenarios.
    pub heldout_objective: f64,
    /// Its standard error.
    pub heldout_standard_error: Option<f64>,
}

/// Evaluates θ on both scenario sets.
pub fn report(
    evaluator: &mut dyn Evaluator,
    training: &ScenarioSet,
    heldout: &ScenarioSet,
    theta: &[f64],
) -> Result<Report, SessionError> {
    let on_training = evaluator.evaluate(training, theta)?;
    let objective = on_training.values().map_err(SessionError::Undefined)?[0];
    let on_heldout = evaluator.evaluate(heldout, theta)?;
    let heldout_objective = on_heldout.values().map_err(SessionError::Undefined)?[0];
    Ok(Report {
        objective,
        standard_error: on_training.standard_error(0),
        heldout_objective,
        heldout_standard_error: on_heldout.standard_error(0),
    })
}
