//! `plot`: a finished run directory's pictures and page, drawn from the files the run
//! left: `curve.svg` from its history, `heldout.svg` from its policy replayed on the
//! held-out scenarios, and `report.html` holding both with the summary, the
//! optimizer's notes, the task and the config; and the writing of the SVGs other
//! commands are asked for (`--svg`).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use pegasus_core::{ScenarioSet, TaskSpec};
use pegasus_report::{Bin, CurvePoint, Figure, LearningCurve, PayoffHistogram, ReportPage};
use serde::Serialize;
use serde_json::Value;

use crate::artifacts::run_dir::{RunDir, write_atomically};
use crate::process::error::SessionError;

/// The learning curve's file in a run directory.
pub const CURVE: &str = "curve.svg";
/// The held-out histogram's file.
pub const HELDOUT_PLOT: &str = "heldout.svg";
/// The page.
pub const REPORT: &str = "report.html";

/// Held-out payoffs kept in memory for the histogram; more are replayed twice.
const KEPT_PAYOFFS: usize = 1 << 20;

/// Notes shown on the page at most: the first half and the last half of them.
const MOST_NOTES: usize = 200;

/// What `plot` drew.
#[derive(Clone, Debug, Serialize)]
pub struct Plotted {
    /// The files written.
    pub files: Vec<PathBuf>,
    /// Why a plot was left out, if one was.
    pub left_out: Option<String>,
}

impl std::fmt::Display for Plotted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let files: Vec<String> = self.files.iter().map(|p| p.display().to_string()).collect();
        write!(f, "drew {}", files.join(", "))?;
        if let Some(why) = &self.left_out {
            write!(f, "\n{why}")?;
        }
        Ok(())
    }
}

/// Draws `curve.svg`, `heldout.svg` and `report.html` into the finished run in `dir`.
pub fn plot_run(dir: &Path) -> Result<Plotted, SessionError> {
    let run = FinishedRun::read(dir)?;
    let mut files = Vec::new();
    let mut figures = Vec::new();
    let mut write = |name: &str, text: &str| -> Result<(), SessionError> {
        let path = dir.join(name);
        write_atomically(&path, text.as_bytes())?;
        files.push(path);
        Ok(())
    };
    let curve = run.learning_curve()?;
    write(CURVE, &curve)?;
    figures.push((
        "The learning curve: V̂ against evaluations and against wall time",
        curve,
    ));
    let left_out = if pegasus_core::is_foreign(&run.spec.env) {
        Some(format!(
            "{HELDOUT_PLOT} left out: {} runs in Python workers, and the histogram replays every held-out scenario in this process",
            run.spec.env
        ))
    } else {
        let histogram = run.heldout_histogram()?;
        write(HELDOUT_PLOT, &histogram)?;
        figures.push((
            "The held-out payoffs, with V̂ and its standard error",
            histogram,
        ));
        None
    };
    let figures: Vec<Figure<'_>> = (figures.iter())
        .map(|(caption, svg)| Figure { caption, svg })
        .collect();
    let mut summary = run.summary_rows();
    if let Some(why) = &left_out {
        summary.push(("held-out histogram".into(), why.clone()));
    }
    let page = pegasus_report::report_page(&ReportPage {
        title: &run.title(),
        summary: &summary,
        figures: &figures,
        notes: &run.notes,
        task: &serde_json::to_string_pretty(&run.spec).expect("a task spec serializes"),
        config: run.config.as_deref(),
    });
    write(REPORT, &page)?;
    Ok(Plotted { files, left_out })
}

/// Refuses an SVG path whose directory is missing before any work is done, so that a
/// typo costs nothing.
pub(crate) fn check_svg_path(path: &std::path::Path) -> Result<(), SessionError> {
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    match parent {
        Some(dir) if !dir.is_dir() => Err(SessionError::setting(
            "--svg",
            format!(
                "{}: the directory {} does not exist",
                path.display(),
                dir.display()
            ),
        )),
        _ => Ok(()),
    }
}

/// Writes an SVG the user named: in place, not through a rename, since the path may be
/// a device, a pipe or a link that must stay what it is.
pub(crate) fn write_svg(
    path: &std::path::Path,
    svg: Result<String, pegasus_report::PlotError>,
) -> Result<(), SessionError> {
    let svg = svg.map_err(|source| SessionError::Plot {
        path: path.to_path_buf(),
        source,
    })?;
    std::fs::write(path, svg).map_err(SessionError::io("write --svg", path))
}

/// The files of a finished run, read.
struct FinishedRun {
    dir: PathBuf,
    spec: TaskSpec,
    summary: Value,
    /// The best training V̂ (or, for reinforce, the batch's mean return) after each batch.
    training: Vec<CurvePoint>,
    /// The held-out V̂ of the best point where the run checked it (`--heldout-every`).
    heldout: Vec<CurvePoint>,
    /// Whether `training` counts episodes of reinforce rather than evaluations.
    episodes: bool,
    notes: Vec<(usize, String)>,
    config: Option<String>,
}

impl FinishedRun {
    fn read(dir: &Path) -> Result<FinishedRun, SessionError> {
        let not_a_run = |problem: String| SessionError::NotARun {
            dir: dir.to_path_buf(),
            problem,
        };
        if !dir.is_dir() {
            return Err(not_a_run("the directory does not exist".into()));
        }
        if !dir.join("summary.json").is_file() {
            return Err(not_a_run(
                "no summary.json (a run writes it when it finishes; resume an unfinished one with train --resume)".into(),
            ));
        }
        let spec: TaskSpec = crate::read_json(&dir.join("task.json"), "task spec")?;
        let summary: Value = crate::read_json(&dir.join("summary.json"), "run summary")?;
        let history = dir.join(RunDir::HISTORY);
        let file = std::fs::File::open(&history).map_err(SessionError::io("read", &history))?;
        let (mut training, mut heldout) = (Vec::new(), Vec::new());
        let (mut notes, mut episodes) = (Vec::new(), false);
        for (number, line) in BufReader::new(file).lines().enumerate() {
            let line = line.map_err(SessionError::io("read", &history))?;
            let entry: Value = serde_json::from_str(&line).map_err(|e| {
                not_a_run(format!(
                    "line {} of {} is not JSON: {e}",
                    number + 1,
                    RunDir::HISTORY
                ))
            })?;
            let number_of = |key: &str| entry[key].as_f64().unwrap_or(f64::NAN);
            // PEGASUS runs record the best V̂; reinforce its batch's mean return.
            let (count, value) = if entry.get("episodes").is_some() {
                episodes = true;
                (number_of("episodes"), number_of("mean_return"))
            } else {
                (number_of("evaluations"), number_of("best"))
            };
            let point = |value| CurvePoint {
                evaluations: count,
                seconds: number_of("seconds"),
                value,
            };
            training.push(point(value));
            if let Some(checked) = entry["heldout"].as_f64() {
                heldout.push(point(checked));
            }
            let note = entry["note"].as_str().unwrap_or_default();
            if !note.is_empty() && notes.last().is_none_or(|(_, last)| last != note) {
                let batch = entry["iteration"].as_u64().unwrap_or(number as u64 + 1);
                notes.push((batch as usize, note.to_string()));
            }
        }
        if notes.len() > MOST_NOTES {
            let skipped = notes.len() - MOST_NOTES;
            let tail = notes.split_off(notes.len() - MOST_NOTES / 2);
            notes.truncate(MOST_NOTES / 2);
            let from = notes.last().map_or(0, |(batch, _)| *batch);
            notes.push((
                from,
                format!("… {skipped} more changes of note, left out here"),
            ));
            notes.extend(tail);
        }
        let config_path = dir.join("config.toml");
        let config = match std::fs::read_to_string(&config_path) {
            Ok(text) => Some(text),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(SessionError::io("read", &config_path)(e)),
        };
        Ok(FinishedRun {
            dir: dir.to_path_buf(),
            spec,
            summary,
            training,
            heldout,
            episodes,
            notes,
            config,
        })
    }

    fn number(&self, key: &str) -> f64 {
        self.summary[key].as_f64().unwrap_or(f64::NAN)
    }

    fn count(&self, key: &str) -> usize {
        self.summary[key].as_u64().unwrap_or(0) as usize
    }

    fn text(&self, key: &str) -> String {
        match &self.summary[key] {
            Value::String(s) => s.clone(),
            Value::Null => "—".into(),
            other => other.to_string(),
        }
    }

    fn title(&self) -> String {
        format!("{} on {}", self.text("optimizer"), self.spec.env)
    }

    fn plot_error(&self, name: &str) -> impl FnOnce(pegasus_report::PlotError) -> SessionError {
        let path = self.dir.join(name);
        move |source| SessionError::Plot { path, source }
    }

    fn learning_curve(&self) -> Result<String, SessionError> {
        let m = self.spec.scenarios.count;
        let (count_label, training_label) = if self.episodes {
            (
                "episodes (fresh random numbers each)".to_string(),
                "mean return of the batch's episodes".to_string(),
            )
        } else {
            (
                format!("evaluations of V̂ ({m} rollouts each)"),
                format!("best V̂ on the {m} training scenarios"),
            )
        };
        let mut heldout = self.heldout.clone();
        heldout.push(CurvePoint {
            evaluations: self.number("evaluations"),
            seconds: self.number("seconds"),
            value: self.number("heldout_objective"),
        });
        pegasus_report::learning_curve(&LearningCurve {
            title: &self.title(),
            count_label: &count_label,
            training_label: &training_label,
            heldout_scenarios: self.count("heldout_scenarios"),
            training: &self.training,
            heldout: &heldout,
        })
        .map_err(self.plot_error(CURVE))
    }

    /// Replays the policy on every held-out scenario, a window at a time: the payoffs
    /// are kept up to [`KEPT_PAYOFFS`], beyond that a first pass finds their range and
    /// a second counts them into bins, so memory stays flat.
    fn heldout_histogram(&self) -> Result<String, SessionError> {
        let policy = self.dir.join("policy.json");
        let env = pegasus_envs::build_of_spec(&self.spec)?;
        let (class, theta) =
            crate::artifacts::input_files::policy_from_file(&policy, env.as_ref())?;
        let spec = TaskSpec {
            policy: class,
            ..self.spec.clone()
        };
        let task = pegasus_envs::build_task(&spec)?;
        let scenarios =
            ScenarioSet::heldout(self.spec.scenarios.seed, self.count("heldout_scenarios"));
        let each_payoff = |visit: &mut dyn FnMut(f64)| {
            crate::commands::eval::each_episode(&task, &scenarios, &theta, &mut |e| {
                visit(e.payoff)
            });
        };
        let mut kept = Vec::with_capacity(scenarios.count.min(KEPT_PAYOFFS));
        let (mut low, mut high) = (f64::INFINITY, f64::NEG_INFINITY);
        each_payoff(&mut |payoff| {
            if payoff.is_finite() {
                (low, high) = (low.min(payoff), high.max(payoff));
            }
            if scenarios.count <= KEPT_PAYOFFS {
                kept.push(payoff);
            }
        });
        let mut bins = bins(low, high, scenarios.count);
        let mut count = |payoff| {
            if let Some(bin) = bin_of(&bins, payoff) {
                bins[bin].count += 1;
            }
        };
        if scenarios.count <= KEPT_PAYOFFS {
            kept.into_iter().for_each(&mut count);
        } else {
            each_payoff(&mut count);
        }
        let title = format!("{} on {} held-out scenarios", self.title(), scenarios.count);
        pegasus_report::payoff_histogram(&PayoffHistogram {
            title: &title,
            bins: &bins,
            mean: self.number("heldout_objective"),
            standard_error: self.summary["heldout_standard_error"].as_f64(),
        })
        .map_err(self.plot_error(HELDOUT_PLOT))
    }

    fn summary_rows(&self) -> Vec<(String, String)> {
        let estimate = |value: &str, error: &str| {
            crate::process::human::estimate(self.number(value), self.summary[error].as_f64())
        };
        let training = ScenarioSet::training(self.spec.scenarios.seed, self.count("scenarios"));
        let heldout =
            ScenarioSet::heldout(self.spec.scenarios.seed, self.count("heldout_scenarios"));
        [
            ("environment", self.spec.env.clone()),
            ("optimizer", self.text("optimizer")),
            ("policy", self.text("policy_kind")),
            (
                "training V̂ ± s.e.",
                format!("{} on {training}", estimate("objective", "standard_error")),
            ),
            (
                "held-out V̂ ± s.e.",
                format!(
                    "{} on {heldout}",
                    estimate("heldout_objective", "heldout_standard_error")
                ),
            ),
            ("evaluations", self.text("evaluations")),
            ("batches", self.text("iterations")),
            ("rollouts", self.text("rollouts")),
            ("wall time (s)", format!("{:.2}", self.number("seconds"))),
            ("stopped because", self.text("stop")),
            (
                "backend",
                format!(
                    "{} ({} workers)",
                    self.text("backend"),
                    self.text("workers")
                ),
            ),
            (
                "candidates with non-finite payoffs",
                self.text("faulted_candidates"),
            ),
            ("worker failures recovered", self.text("worker_failures")),
        ]
        .into_iter()
        .map(|(what, value)| (what.to_string(), value))
        .collect()
    }
}

/// Bins of equal width over `[low, high]`, about √n of them (5 to 40).
fn bins(low: f64, high: f64, n: usize) -> Vec<Bin> {
    let (low, high) = match (low.is_finite(), high > low) {
        (false, _) => return Vec::new(),
        (true, true) => (low, high),
        // Every payoff equal: one bin around it.
        (true, false) => (low - 0.5, high + 0.5),
    };
    let count = ((n as f64).sqrt().round() as usize).clamp(5, 40);
    let width = (high - low) / count as f64;
    (0..count)
        .map(|i| Bin {
            low: low + i as f64 * width,
            high: if i + 1 == count {
                high
            } else {
                low + (i + 1) as f64 * width
            },
            count: 0,
        })
        .collect()
}

/// The bin `x` falls in; the last bin holds its top edge.
fn bin_of(bins: &[Bin], x: f64) -> Option<usize> {
    let (first, last) = (bins.first()?, bins.last()?);
    if !x.is_finite() || x < first.low || x > last.high {
        return None;
    }
    let width = (last.high - first.low) / bins.len() as f64;
    Some((((x - first.low) / width) as usize).min(bins.len() - 1))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_payoff_falls_in_one_bin_and_the_edges_close_the_range() {
        let bins = bins(-2.0, 3.0, 100);
        assert_eq!(bins.len(), 10);
        assert_eq!((bins[0].low, bins[9].high), (-2.0, 3.0));
        assert_eq!(bin_of(&bins, -2.0), Some(0));
        assert_eq!(bin_of(&bins, 3.0), Some(9));
        assert_eq!(bin_of(&bins, 0.49), Some(4));
        assert_eq!(bin_of(&bins, 3.5), None);
        assert_eq!(bin_of(&bins, f64::NAN), None);
    }

    #[test]
    fn equal_payoffs_get_one_range_around_them() {
        let bins = bins(500.0, 500.0, 16);
        assert_eq!((bins[0].low, bins.last().unwrap().high), (499.5, 500.5));
        assert!(bin_of(&bins, 500.0).is_some());
    }
}
