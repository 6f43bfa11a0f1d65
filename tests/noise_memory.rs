//! The noise a run keeps stays within `--noise-memory`, measured as the process's own
//! peak resident memory, and keeping it never changes a result.

use std::io::Read;
use std::process::Stdio;

use crate::common::{Scratch, pegasus};

/// What the process holds besides the kept noise: the binary, its tables, the
/// allocator's slack. The budget may be exceeded by this much and no more.
const SLACK_BYTES: u64 = 64 << 20;

/// `pegasus ARGS`'s stdout and peak resident set, in bytes, from the kernel's own
/// account of the process (`wait4`'s `ru_maxrss`).
///
/// A process's account starts with the memory of the one it was forked from, so this
/// test process, which holds every test's memory, starts pegasus through a small one:
/// itself run again with only [`peak_of_child`].
fn peak_memory(args: &[&str]) -> (String, u64) {
    let output = std::process::Command::new(std::env::current_exe().expect("the test binary"))
        .args([
            "--exact",
            "noise_memory::peak_of_child",
            "--ignored",
            "--nocapture",
        ])
        .args(["--test-threads", "1", "-q"])
        .env(CHILD_ARGS, args.join("\u{1f}"))
        .output()
        .expect("the test binary runs");
    let stdout = String::from_utf8(output.stdout).expect("text");
    let stderr = String::from_utf8_lossy(&output.stderr);
    let peak = stdout
        .lines()
        .find_map(|line| line.strip_prefix("peak "))
        .unwrap_or_else(|| panic!("no peak measured: {stdout}{stderr}"));
    let json = stdout
        .lines()
        .find_map(|line| line.strip_prefix("stdout "))
        .unwrap_or_default();
    (json.to_string(), peak.parse().expect("a number"))
}

/// The arguments [`peak_of_child`] runs pegasus with, separated by U+001F.
const CHILD_ARGS: &str = "PEGASUS_TEST_PEAK_OF";

/// Not a test: the small process of [`peak_memory`], which runs pegasus with the
/// arguments in `PEGASUS_TEST_PEAK_OF` and prints its stdout's first line and its peak.
#[test]
#[ignore = "run by peak_memory, in a process of its own"]
#[expect(
    clippy::zombie_processes,
    reason = "reaped by wait4, which gives its rusage"
)]
fn peak_of_child() {
    let Ok(joined) = std::env::var(CHILD_ARGS) else {
        return;
    };
    let mut child = pegasus()
        .args(joined.split('\u{1f}'))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("pegasus starts");
    // Both pipes at once: a full stderr pipe would block pegasus while stdout is read.
    let mut errors = child.stderr.take().expect("piped");
    let stderr = std::thread::spawn(move || {
        let mut text = String::new();
        errors.read_to_string(&mut text).map(|_| text)
    });
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("piped")
        .read_to_string(&mut stdout)
        .expect("text");
    let stderr = stderr.join().expect("the reader").expect("text");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: `usage` is a plain struct the call fills; the pid is our own child,
    // reaped here instead of by `Child::wait`.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(reaped, pid, "wait4 reaps pegasus");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "pegasus {joined:?} failed: {stderr}"
    );
    println!("stdout {}", stdout.lines().next().unwrap_or_default());
    println!("peak {}", usage.ru_maxrss as u64 * 1024);
}

/// Two million one-step scenarios, where a kept scenario's struct is most of what it
/// holds: an evaluation is one pass over its scenarios and keeps nothing, at any
/// budget.
#[test]
fn an_evaluation_stays_within_its_noise_budget_at_every_budget() {
    let scratch = Scratch::new("noise-memory-eval");
    let policy = scratch.write(
        "policy.json",
        r#"{"kind":"linear","input_dim":4,"output_dim":1,"weights":[[0.02,-0.1,0.2,0.05]],"bias":[0.0],"env":"cartpole"}"#,
    );
    let mut values = Vec::new();
    let mut nothing_kept = None;
    for mib in ["0", "64", "256", "512", "2048"] {
        let (stdout, peak) = peak_memory(&[
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &policy,
            "--scenarios",
            "2000000",
            "--horizon",
            "1",
            "--seed",
            "7",
            "--noise-memory",
            mib,
            "--json",
            "--progress",
            "none",
        ]);
        let budget = mib.parse::<u64>().expect("a number") << 20;
        assert!(
            peak <= budget + SLACK_BYTES,
            "--noise-memory {mib}: peak {peak} bytes"
        );
        let without = *nothing_kept.get_or_insert(peak);
        assert!(
            peak <= without + (8 << 20),
            "--noise-memory {mib}: peak {peak} bytes against {without} keeping nothing"
        );
        let json: serde_json::Value = serde_json::from_str(&stdout).expect("one JSON object");
        values.push(json["objective"].as_f64().expect("an objective").to_bits());
    }
    assert!(values.windows(2).all(|w| w[0] == w[1]), "{values:?}");
}

/// Training passes over its scenarios batch after batch: the second keeps what fits,
/// the later ones replay it (Nelder–Mead's 24 evaluations take at least four batches). Pendulum's episodes all run their 200 steps, so every kept
/// scenario holds its whole tape.
#[test]
fn training_keeps_noise_up_to_its_budget_and_the_same_policy_comes_out() {
    let scratch = Scratch::new("noise-memory-train");
    let train = |mib: &str| {
        let out = scratch.join(&format!("run-{mib}"));
        let (_, peak) = peak_memory(&[
            "train",
            "--env",
            "pendulum",
            "--scenarios",
            "60000",
            "--horizon",
            "200",
            "--seed",
            "3",
            "--optimizer",
            "nelder-mead",
            "--budget",
            "8",
            "--noise-memory",
            mib,
            "--out",
            &out,
            "-q",
        ]);
        let policy = std::fs::read_to_string(format!("{out}/policy.json")).expect("a policy");
        (peak, policy)
    };
    let (without, policy) = train("0");
    let (with, kept_policy) = train("64");
    assert_eq!(policy, kept_policy, "keeping noise changed the policy");
    assert!(
        with <= (64 << 20) + SLACK_BYTES,
        "peak {with} bytes over 64 MiB"
    );
    // 60,000 scenarios of 1.6 kB each do not fit 64 MiB: the cache fills its budget.
    assert!(
        with >= without + (48 << 20),
        "the cache kept little: {with} against {without} bytes"
    );
}
