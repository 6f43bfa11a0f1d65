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
fn peak_memory(args: &[&str]) -> (String, u64) {
    let mut child = pegasus()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("pegasus starts");
    let mut stdout = String::new();
    child
        .stdout
        .take()
        .expect("piped")
        .read_to_string(&mut stdout)
        .expect("stdout is text");
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .expect("piped")
        .read_to_string(&mut stderr)
        .expect("stderr is text");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: `usage` is a plain struct the call fills; the pid is our own child,
    // reaped here instead of by `Child::wait`.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let reaped = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(reaped, pid, "wait4 reaps pegasus");
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "pegasus {args:?} failed: {stderr}"
    );
    (stdout, usage.ru_maxrss as u64 * 1024)
}

/// The issue's own case: two million one-step scenarios, which kept at 2.3 times
/// their budget. An evaluation is one pass over its scenarios and keeps nothing.
#[test]
fn an_evaluation_stays_within_its_noise_budget_at_every_budget() {
    let scratch = Scratch::new("noise-memory-eval");
    let policy = scratch.write(
        "policy.json",
        r#"{"kind":"linear","input_dim":4,"output_dim":1,"weights":[[0.02,-0.1,0.2,0.05]],"bias":[0.0],"env":"cartpole"}"#,
    );
    let mut values = Vec::new();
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
        let json: serde_json::Value = serde_json::from_str(&stdout).expect("one JSON object");
        values.push(json["objective"].as_f64().expect("an objective").to_bits());
    }
    assert!(values.windows(2).all(|w| w[0] == w[1]), "{values:?}");
}

/// Training passes over its scenarios batch after batch: from the second pass on it
/// keeps what fits. Pendulum's episodes all run their 200 steps, so every kept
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
