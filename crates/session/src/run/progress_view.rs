//! How a long command shows that it is getting on: an indicatif bar on a terminal, a
//! line per batch anywhere else (a log, a pipe, CI), or nothing at all.
//!
//! The bar is drawn at most ten times a second and its message is rebuilt no more
//! often, so that a run of thousands of tiny batches pays for a few counters only.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How progress is shown on stderr.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ProgressMode {
    /// A bar when stderr is a terminal, a line per batch otherwise.
    #[default]
    Auto,
    /// A line per batch, terminal or not.
    Plain,
    /// No progress; warnings and errors still.
    Off,
    /// Nothing but errors.
    Quiet,
}

impl ProgressMode {
    /// Whether warnings reach stderr: all but `Quiet`.
    pub fn shows_warnings(self) -> bool {
        self != ProgressMode::Quiet
    }
}

/// The longest the bar's message goes without being rebuilt.
const REDRAW: Duration = Duration::from_millis(100);

/// The progress of one command, shown as its mode says.
pub struct ProgressView {
    shown: Shown,
    started: Instant,
    /// Rollouts per unit of the bar's position (m for evaluations).
    rollouts_per_step: u64,
    /// Of the current part (one optimizer of a comparison): its start and its units per
    /// step of the bar.
    base: u64,
    scale: u64,
    /// The position the rate is measured from, at `started`.
    origin: u64,
    last_message: Option<Instant>,
    heldout: Option<f64>,
    /// The current part's name, before its bar and its lines.
    label: String,
    /// Whether warnings are shown (all but `Quiet`).
    warnings: bool,
}

enum Shown {
    Bar(ProgressBar),
    Lines,
    Nothing,
}

impl ProgressView {
    /// Progress towards `total` steps of `unit` ("evaluations"), each `rollouts_per_step`
    /// rollouts.
    pub fn new(mode: ProgressMode, total: u64, unit: &str, rollouts_per_step: u64) -> ProgressView {
        let shown = match mode {
            ProgressMode::Quiet | ProgressMode::Off => Shown::Nothing,
            ProgressMode::Plain => Shown::Lines,
            ProgressMode::Auto if !std::io::stderr().is_terminal() => Shown::Lines,
            ProgressMode::Auto => {
                let target = ProgressDrawTarget::stderr_with_hz(10);
                let bar = ProgressBar::with_draw_target(Some(total), target);
                let template = format!(
                    "{{prefix}}{{bar:28.cyan/blue}} {{human_pos}}/{{human_len}} {unit}  {{msg}}  [{{elapsed}}, ETA {{eta}}]"
                );
                let style = ProgressStyle::with_template(&template)
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("█▉▊▋▌▍▎▏ ");
                bar.set_style(style);
                Shown::Bar(bar)
            }
        };
        ProgressView {
            shown,
            started: Instant::now(),
            rollouts_per_step: rollouts_per_step.max(1),
            base: 0,
            scale: 1,
            origin: 0,
            last_message: None,
            heldout: None,
            label: String::new(),
            warnings: mode.shows_warnings(),
        }
    }

    /// A spinner with the elapsed time, for one long step of unknown length (`eval`'s
    /// one batch): on a terminal only, since a line per batch would say nothing the
    /// result does not.
    pub fn spinner(mode: ProgressMode, message: String) -> ProgressView {
        let mut view = ProgressView::new(ProgressMode::Quiet, 0, "", 1);
        if mode == ProgressMode::Auto && std::io::stderr().is_terminal() {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr_with_hz(10));
            let style = ProgressStyle::with_template("{spinner} {msg} [{elapsed}]")
                .unwrap_or_else(|_| ProgressStyle::default_spinner());
            bar.set_style(style);
            bar.set_message(message);
            bar.enable_steady_tick(REDRAW);
            view.shown = Shown::Bar(bar);
        }
        view
    }

    /// Starts a part of the work (one optimizer of a comparison) at `base` steps, its
    /// own counts `scale` steps each, its label before the bar.
    pub fn start_part(&mut self, label: &str, base: u64, scale: u64) {
        (self.base, self.scale, self.heldout) = (base, scale.max(1), None);
        (self.origin, self.started, self.last_message) = (base, Instant::now(), None);
        self.label = label.to_string();
        if let Shown::Bar(bar) = &self.shown {
            bar.set_prefix(format!("{label} "));
            bar.set_position(base);
        }
    }

    /// A resumed run starts at `done` units: its rate and ETA count from there.
    pub fn resume_at(&mut self, done: u64) {
        (self.origin, self.started) = (self.base + done * self.scale, Instant::now());
        if let Shown::Bar(bar) = &self.shown {
            bar.set_position(self.origin);
            bar.reset_eta();
        }
    }

    /// Batch `batch` ended with `done` of its part's units spent and `value` the best
    /// so far (`name`d: "best V̂"); `line` is what a line per batch prints.
    pub fn batch(
        &mut self,
        batch: usize,
        done: u64,
        name: &str,
        value: f64,
        line: std::fmt::Arguments<'_>,
    ) {
        let heldout = self.heldout;
        self.advance(done, line, |rate| {
            let heldout = heldout.map_or(String::new(), |v| {
                format!("  held-out V̂ {}", crate::process::human::significant(v, 6))
            });
            let value = crate::process::human::significant(value, 6);
            format!("batch {batch}  {name} {value}{heldout}  {rate} rollouts/s")
        });
    }

    /// Moves the bar to `done` units of the current part, its message from `message`
    /// of the rollout rate (at most every 100 ms); a line per batch prints `line`.
    pub fn advance(
        &mut self,
        done: u64,
        line: std::fmt::Arguments<'_>,
        message: impl FnOnce(&str) -> String,
    ) {
        match &self.shown {
            Shown::Nothing => {}
            Shown::Lines if self.label.is_empty() => crate::process::human::tell_user(line),
            Shown::Lines => {
                crate::process::human::tell_user(format_args!("{}: {line}", self.label))
            }
            Shown::Bar(bar) => {
                let position = self.base + done * self.scale;
                bar.set_position(position);
                if self.last_message.is_some_and(|t| t.elapsed() < REDRAW) {
                    return;
                }
                self.last_message = Some(Instant::now());
                let seconds = self.started.elapsed().as_secs_f64();
                let rollouts = position.saturating_sub(self.origin) * self.rollouts_per_step;
                bar.set_message(message(&per_second(rollouts as f64 / seconds.max(1e-9))));
            }
        }
    }

    /// The held-out V̂ of the best point, once checked.
    pub fn heldout(&mut self, value: f64) {
        self.heldout = Some(value);
        self.last_message = None;
    }

    /// A warning: printed above the bar, or as a line; nothing when quiet.
    pub fn warn(&self, line: std::fmt::Arguments<'_>) {
        match &self.shown {
            _ if !self.warnings => {}
            Shown::Bar(bar) => bar.suspend(|| crate::process::human::tell_user(line)),
            Shown::Lines | Shown::Nothing => crate::process::human::tell_user(line),
        }
    }
}

impl Drop for ProgressView {
    /// The bar leaves the terminal as it found it: the result prints where it was.
    fn drop(&mut self) {
        if let Shown::Bar(bar) = &self.shown {
            bar.finish_and_clear();
        }
    }
}

/// A rate for people: "28.6 k", "1.25 M".
fn per_second(rate: f64) -> String {
    let significant = |x: f64| crate::process::human::significant(x, 3);
    match rate {
        r if r >= 1e6 => format!("{} M", significant(r / 1e6)),
        r if r >= 1e3 => format!("{} k", significant(r / 1e3)),
        r => significant(r),
    }
}
