//! What a run prints while it works: a bar on a terminal (driven here through a
//! pseudo-terminal), a line per batch anywhere else, nothing with `--quiet`.

use std::io::Read;
use std::process::Stdio;

use crate::common::pseudo_terminal::pseudo_terminal;
use crate::common::{Scratch, pegasus, run};

/// A short cmaes run into `out`, with `extra` flags (later flags win).
fn train_args(out: &str, extra: &[&str]) -> Vec<String> {
    let args = "train --env cartpole --scenarios 16 --seed 1 --optimizer cmaes --budget 400 --heldout-scenarios 50";
    let args = args
        .split_whitespace()
        .chain(["--out", out])
        .chain(extra.iter().copied());
    args.map(String::from).collect()
}

fn run_train(out: &str, extra: &[&str]) -> std::process::Output {
    run(&train_args(out, extra)
        .iter()
        .map(String::as_str)
        .collect::<Vec<_>>())
}

#[test]
fn on_a_terminal_train_draws_a_bar_with_evaluations_best_rate_and_eta() {
    let dir = Scratch::new("progress-pty");
    let (mut terminal, child_side) = pseudo_terminal();
    // Long enough for several redraws at ten a second.
    let longer = ["--budget", "3000", "--heldout-every", "5"];
    let args = train_args(&dir.join("run"), &longer);
    let mut child = pegasus()
        .args(&args)
        .stdout(Stdio::piped())
        .stderr(Stdio::from(child_side))
        .spawn()
        .expect("spawn pegasus");
    // Read as it is written: a full terminal buffer would block the child.
    let reader = std::thread::spawn(move || {
        let mut screen = Vec::new();
        let mut chunk = [0u8; 4096];
        // Reading ends with EIO once the child's side is closed and drained.
        while let Ok(n) = terminal.read(&mut chunk) {
            if n == 0 {
                break;
            }
            screen.extend_from_slice(&chunk[..n]);
        }
        screen
    });
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("stdout")
        .read_to_string(&mut stdout)
        .expect("read stdout");
    assert!(child.wait().expect("wait for pegasus").success());
    let screen = reader.join().expect("terminal reader");
    let screen = String::from_utf8_lossy(&screen);
    for needle in [
        "/3,000 evaluations",
        "best V̂",
        "held-out V̂",
        "rollouts/s",
        "ETA",
    ] {
        assert!(
            screen.contains(needle),
            "`{needle}` not on the terminal: {screen:?}"
        );
    }
    assert!(screen.contains('█'), "a bar is drawn: {screen:?}");
    assert!(
        !screen.contains("batch    1"),
        "no plain lines on a terminal"
    );
    // The result goes to stdout, which is not the terminal.
    assert!(stdout.contains("cmaes on cartpole"), "{stdout}");

    // The bar changes nothing about the run.
    let out = dir.join("plain");
    assert!(
        run_train(&out, &[&longer[..], &["--progress", "plain"]].concat())
            .status
            .success()
    );
    let policy = |dir: &str| std::fs::read(format!("{dir}/policy.json")).unwrap();
    assert_eq!(policy(&dir.join("run")), policy(&out));
}

#[test]
fn off_a_terminal_train_prints_a_line_per_batch_and_quiet_prints_nothing() {
    let dir = Scratch::new("progress-plain");
    let output = run_train(&dir.join("plain"), &[]);
    assert!(output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    let batches = stderr.lines().filter(|l| l.starts_with("batch ")).count();
    assert!(batches > 5, "a line per batch: {stderr}");
    let all = stderr.lines().count();
    assert_eq!(batches, all, "nothing but batch lines: {stderr}");
    assert!(!stderr.contains('\x1b'), "no terminal codes in a log");

    let output = run_train(&dir.join("quiet"), &["--quiet"]);
    assert!(output.status.success());
    let silent = output.stdout.is_empty() && output.stderr.is_empty();
    assert!(silent, "{output:?}");
    assert!(std::path::Path::new(&dir.join("quiet/report.html")).is_file());

    let output = run_train(&dir.join("none"), &["--progress", "none"]);
    assert!(output.stderr.is_empty() && !output.stdout.is_empty());
}
