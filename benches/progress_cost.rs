//! What the progress bar costs a run: the README's cartpole example and a long run of
//! many small batches, each timed with the bar on a pseudo-terminal, with nothing shown
//! on the same kind of terminal, and with a line per batch into a pipe; interleaved
//! round by round, each mode first in turn, so that drift of the machine's speed hits
//! every mode alike. Prints the medians of the wall time and of the CPU time the run
//! used (user + system, from wait4), and the bar's cost against showing nothing, as
//! the median of the two's ratio within each round (the bar: under 1%).
//!
//! `cargo bench --bench progress_cost` (the release `pegasus` binary; `ROUNDS=N` rounds,
//! default 15).

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::Instant;

#[path = "../tests/common/pseudo_terminal.rs"]
mod pseudo_terminal;
use pseudo_terminal::pseudo_terminal;

#[derive(Clone, Copy, PartialEq)]
enum Shown {
    Bar,
    Lines,
    Nothing,
}

/// Drains `from` on a thread of its own; the bytes read, once it ends.
fn drain(mut from: impl Read + Send + 'static) -> std::thread::JoinHandle<usize> {
    std::thread::spawn(move || {
        let (mut total, mut chunk) = (0, [0u8; 8192]);
        while let Ok(n) = from.read(&mut chunk) {
            if n == 0 {
                break;
            }
            total += n;
        }
        total
    })
}

/// One run of `args` into a fresh `out`: its wall time, its CPU time and the bytes it
/// showed.
#[allow(
    clippy::zombie_processes,
    reason = "the child is reaped by wait4, for its rusage"
)]
fn run(args: &[&str], out: &std::path::Path, shown: Shown) -> (f64, f64, usize) {
    let _ = std::fs::remove_dir_all(out);
    let mut command = Command::new(env!("CARGO_BIN_EXE_pegasus"));
    command
        .args(args)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null());
    // The bar and nothing both on a terminal: the difference is the bar's alone.
    let (terminal, progress) = match shown {
        Shown::Lines => {
            command.stderr(Stdio::piped());
            (None, "plain")
        }
        Shown::Bar | Shown::Nothing => {
            let (terminal, child_side) = pseudo_terminal();
            command.stderr(Stdio::from(child_side));
            (
                Some(terminal),
                if shown == Shown::Bar { "auto" } else { "none" },
            )
        }
    };
    command.args(["--progress", progress]);
    let started = Instant::now();
    let mut child = command.spawn().expect("spawn pegasus");
    // The terminal's writing side must close here too, or its reader never ends.
    drop(command);
    let reader = match terminal {
        Some(terminal) => drain(terminal),
        None => drain(child.stderr.take().expect("stderr")),
    };
    let (mut status, mut usage) = (0, unsafe { std::mem::zeroed::<libc::rusage>() });
    // SAFETY: waits for our own child, writing its status and resource usage.
    let waited = unsafe { libc::wait4(child.id() as i32, &mut status, 0, &mut usage) };
    let seconds = started.elapsed().as_secs_f64();
    assert!(
        waited > 0 && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "pegasus {args:?} failed"
    );
    let time = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let cpu = time(usage.ru_utime) + time(usage.ru_stime);
    (seconds, cpu, reader.join().expect("reader"))
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    xs[xs.len() / 2]
}

fn main() {
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(15);
    let scratch =
        std::env::temp_dir().join(format!("pegasus-progress-bench-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch dir");
    let workloads = [
        (
            "README example (fd, m = 64)",
            "train --env cartpole --scenarios 64 --seed 1",
        ),
        (
            "cmaes, m = 16, 10,000 evaluations",
            "train --env cartpole --scenarios 16 --seed 1 --optimizer cmaes --budget 10000",
        ),
    ];
    println!("{rounds} rounds; medians of wall time and of the run's CPU time (user + system)");
    println!(
        "{:<34} {:>8} {:>8} {:>8} {:>9}   {:>8} {:>8} {:>8} {:>9} {:>9}",
        "workload",
        "none s",
        "lines s",
        "bar s",
        "bar/none",
        "none cpu",
        "lines",
        "bar",
        "bar/none",
        "bar bytes"
    );
    for (name, args) in workloads {
        let args: Vec<&str> = args.split_whitespace().collect();
        let out = scratch.join("run");
        let modes = [Shown::Nothing, Shown::Lines, Shown::Bar];
        let (mut wall, mut cpu) = (vec![Vec::new(); modes.len()], vec![Vec::new(); modes.len()]);
        let mut bar_bytes = 0;
        run(&args, &out, Shown::Nothing); // warm-up: page cache, CPU frequency
        for round in 0..rounds {
            // Each mode first in turn: no mode always follows another.
            for i in (0..modes.len()).map(|k| (k + round) % modes.len()) {
                let (seconds, cpu_seconds, bytes) = run(&args, &out, modes[i]);
                wall[i].push(seconds);
                cpu[i].push(cpu_seconds);
                if modes[i] == Shown::Bar {
                    bar_bytes = bytes;
                }
            }
        }
        let [none, lines, bar] = [0, 1, 2].map(|i| median(wall[i].clone()));
        let [none_cpu, lines_cpu, bar_cpu] = [0, 1, 2].map(|i| median(cpu[i].clone()));
        // The bar's cost: the median over rounds of bar / none within a round, which
        // cancels the drift between rounds.
        let cost = |times: &[Vec<f64>]| {
            let ratios = times[2].iter().zip(&times[0]).map(|(b, n)| b / n - 1.0);
            format!("{:+.2}%", 100.0 * median(ratios.collect()))
        };
        println!(
            "{name:<34} {none:>8.4} {lines:>8.4} {bar:>8.4} {:>9}   {none_cpu:>8.4} {lines_cpu:>8.4} {bar_cpu:>8.4} {:>9} {bar_bytes:>9}",
            cost(&wall),
            cost(&cpu)
        );
    }
    let _ = std::fs::remove_dir_all(&scratch);
}
