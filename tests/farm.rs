//! The farm backend: worker processes through iceoryx2 give the in-process bits, and
//! survive workers that crash or hang.

use std::process::Stdio;

use crate::common::{
    Scratch, assert_no_farm_leftovers, assert_user_error, children_of, eventually, finish,
    is_running, number, pegasus, run_json,
};

const PENDULUM_POLICY: &str = r#"{"kind": "linear", "input_dim": 3, "output_dim": 1,
    "weights": [[-1.3, 0.4, -0.7]], "bias": [0.05]}"#;
const WOBBLY_CARTPOLE: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1,
    "weights": [[0.0, 0.0, 1.0, 0.1]], "bias": [0.01]}"#;

/// Runs `pegasus args…` to completion and returns (stdout JSON, coordinator pid).
fn run_farm(args: &[&str]) -> (serde_json::Value, u32) {
    let child = crate::common::spawn(args);
    let pid = child.id();
    let output = finish(child, 120);
    assert!(
        output.status.success(),
        "pegasus {args:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        output.stderr.is_empty(),
        "stderr not quiet: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        children_of(pid).is_empty(),
        "workers outlived their coordinator"
    );
    assert_no_farm_leftovers(pid);
    (
        serde_json::from_slice(&output.stdout).expect("one JSON object"),
        pid,
    )
}

fn payoff_bits(value: &serde_json::Value) -> Vec<u64> {
    value["payoffs"]
        .as_array()
        .expect("payoffs")
        .iter()
        .map(|p| p.as_f64().unwrap().to_bits())
        .collect()
}

#[test]
fn farm_eval_gives_the_in_process_bits_for_1_to_4_workers() {
    let dir = Scratch::new("farm-identity");
    for (env, text) in [("cartpole", WOBBLY_CARTPOLE), ("pendulum", PENDULUM_POLICY)] {
        let policy = dir.write(&format!("{env}.json"), text);
        let common = [
            "eval",
            "--env",
            env,
            "--policy",
            &policy,
            "--scenarios",
            "103",
            "--seed",
            "9",
            "--payoffs",
            "--json",
        ];
        let inproc = run_json(&common);
        for workers in ["1", "2", "3", "4"] {
            let mut args = common.to_vec();
            args.extend(["--backend", "farm", "--workers", workers]);
            let (farm, _) = run_farm(&args);
            assert_eq!(farm["backend"], "farm");
            assert_eq!(
                number(&farm, "objective").to_bits(),
                number(&inproc, "objective").to_bits(),
                "{env} with {workers} workers"
            );
            assert_eq!(
                payoff_bits(&farm),
                payoff_bits(&inproc),
                "{env} with {workers} workers"
            );
        }
    }
}

/// A pendulum training run long enough (several seconds, batches of ~50 ms) to strike
/// in the middle of.
fn training_args<'a>(out: &'a str, backend: &'a str) -> Vec<&'a str> {
    vec![
        "train",
        "--env",
        "pendulum",
        "--scenarios",
        "400",
        "--seed",
        "4",
        "--budget",
        "500",
        "--heldout-scenarios",
        "50",
        "--out",
        out,
        "--backend",
        backend,
        "--workers",
        "2",
        "--stall-timeout",
        "0.5",
        "--json",
    ]
}

/// Trains on the farm, does `strike` to one worker once training is under way, and
/// checks the run ends with the policy and objective of an undisturbed run.
fn survives(name: &str, strike: impl FnOnce(u32)) {
    let dir = Scratch::new(name);
    let reference_out = dir.join("reference");
    let reference = run_json(&training_args(&reference_out, "inproc"));

    let out = dir.join("struck");
    let child = crate::common::spawn(training_args(&out, "farm"));
    let coordinator = child.id();
    let history = format!("{out}/history.jsonl");
    let started = eventually(60.0, || {
        std::fs::read_to_string(&history).is_ok_and(|h| h.lines().count() >= 5)
    });
    assert!(started, "training did not get under way");
    let workers = children_of(coordinator);
    assert_eq!(workers.len(), 2, "two workers: {workers:?}");
    strike(workers[0]);
    let output = finish(child, 120);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();

    assert!(
        summary["worker_failures"].as_u64().unwrap() >= 1,
        "no failure was seen: {summary}"
    );
    assert!(!is_running(workers[0]), "the struck worker is still there");
    assert_eq!(
        number(&summary, "objective").to_bits(),
        number(&reference, "objective").to_bits(),
        "{summary}\nvs\n{reference}"
    );
    let policy = std::fs::read(format!("{out}/policy.json")).unwrap();
    let reference_policy = std::fs::read(format!("{reference_out}/policy.json")).unwrap();
    assert_eq!(policy, reference_policy, "the final policies differ");
    assert!(children_of(coordinator).is_empty());
    assert_no_farm_leftovers(coordinator);
}

#[test]
fn a_worker_killed_mid_training_changes_nothing() {
    survives("sigkill", |pid| unsafe {
        libc::kill(pid as i32, libc::SIGKILL);
    });
}

#[test]
fn a_worker_that_hangs_mid_training_is_replaced_and_changes_nothing() {
    survives("sigstop", |pid| unsafe {
        libc::kill(pid as i32, libc::SIGSTOP);
    });
}

#[test]
fn workers_exit_when_the_coordinator_dies_and_the_next_run_cleans_up() {
    let dir = Scratch::new("coordinator-kill");
    let out = dir.join("run");
    let mut child = pegasus()
        .args(training_args(&out, "farm"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn pegasus");
    let coordinator = child.id();
    let history = format!("{out}/history.jsonl");
    assert!(eventually(60.0, || std::fs::read_to_string(&history)
        .is_ok_and(|h| h.lines().count() >= 2)));
    let workers = children_of(coordinator);
    assert_eq!(workers.len(), 2);
    child.kill().expect("kill the coordinator");
    child.wait().expect("reap the coordinator");
    let gone = eventually(2.0, || workers.iter().all(|&w| !is_running(w)));
    assert!(
        gone,
        "workers {workers:?} outlived their coordinator by 2 s"
    );

    // The crashed run's files are removed when the next run starts.
    let policy = dir.write("p.json", PENDULUM_POLICY);
    run_farm(&[
        "eval",
        "--env",
        "pendulum",
        "--policy",
        &policy,
        "--scenarios",
        "4",
        "--seed",
        "1",
        "--backend",
        "farm",
        "--workers",
        "1",
        "--json",
    ]);
    assert_no_farm_leftovers(coordinator);
}

#[test]
fn a_worker_of_another_protocol_version_is_refused() {
    let dir = Scratch::new("version");
    let policy = dir.write("p.json", PENDULUM_POLICY);
    let output = pegasus()
        .args([
            "eval",
            "--env",
            "pendulum",
            "--policy",
            &policy,
            "--scenarios",
            "4",
            "--seed",
            "1",
            "--backend",
            "farm",
            "--workers",
            "2",
            "--json",
        ])
        .env("PEGASUS_FARM_ANNOUNCE_VERSION", "999")
        .output()
        .expect("run pegasus");
    assert_user_error(output, "speaks farm protocol 999");
}

#[test]
fn a_non_finite_payoff_is_reported_with_its_scenario_on_every_backend() {
    let dir = Scratch::new("nan");
    // A gain so large that the closed loop overflows within a few dozen steps.
    let policy = dir.write(
        "blow-up.json",
        r#"{"kind": "linear", "input_dim": 2, "output_dim": 1, "weights": [[-1e6, -1e6]]}"#,
    );
    for backend in [
        &["--backend", "inproc"][..],
        &["--backend", "farm", "--workers", "2"][..],
    ] {
        let mut args = vec![
            "eval",
            "--env",
            "lqg",
            "--policy",
            &policy,
            "--scenarios",
            "5",
            "--seed",
            "1",
        ];
        args.extend_from_slice(backend);
        let output = pegasus().args(&args).output().expect("run pegasus");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{backend:?}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
        assert!(
            stderr.contains("non-finite payoff NaN on scenario 0"),
            "{stderr}"
        );
    }
}

/// A 32-state LQG system (32 inputs, 32 outputs) whose config is larger than one
/// command-line argument may be (128 KiB): the task reaches workers through shared
/// memory, not their command lines.
#[test]
fn an_env_config_larger_than_an_argument_runs_on_the_farm_with_the_in_process_bits() {
    let n = 32;
    let matrix = |scale: f64, diagonal: f64, phase: f64| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        let wobble = scale * ((i + j) as f64 + phase).sin();
                        if i == j { diagonal + wobble } else { wobble }
                    })
                    .collect()
            })
            .collect()
    };
    let config = serde_json::json!({
        "A": matrix(1e-3, 0.9, 0.1), "B": matrix(1e-3, 0.1, 0.2), "C": matrix(1e-3, 1.0, 0.3),
        "Q": matrix(1e-3, 1.0, 0.4), "R": matrix(1e-3, 1.0, 0.5),
        "W": matrix(1e-5, 0.01, 0.6), "V": matrix(1e-5, 0.1, 0.7),
    });
    let config = serde_json::to_string_pretty(&config).unwrap();
    // Linux's limit on one argument (MAX_ARG_STRLEN) is 128 KiB.
    assert!(config.len() > 169_000, "{} bytes", config.len());
    let dir = Scratch::new("big-config");
    let config_path = dir.write("lqg32.json", &config);
    let weights: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { -0.5 } else { 0.0 }).collect())
        .collect();
    let policy = serde_json::json!({"kind": "linear", "input_dim": n, "output_dim": n,
        "weights": weights});
    let policy_path = dir.write("gain.json", &policy.to_string());
    let args = |backend: &str| {
        [
            "eval",
            "--env",
            "lqg",
            "--env-config",
            &config_path,
            "--policy",
            &policy_path,
            "--scenarios",
            "6",
            "--seed",
            "3",
            "--horizon",
            "50",
            "--backend",
            backend,
            "--workers",
            "2",
            "--payoffs",
            "--json",
        ]
        .map(String::from)
    };
    let inproc = run_json(&args("inproc").each_ref().map(String::as_str));
    let (farm, _) = run_farm(&args("farm").each_ref().map(String::as_str));
    assert_eq!(payoff_bits(&farm), payoff_bits(&inproc));
    assert_eq!(farm["backend"], "farm");
}

/// As many workers as a large host has cores: 100 here (the limit is 256), with the
/// in-process bits; more than 256 are refused.
#[test]
fn a_farm_of_100_workers_gives_the_in_process_bits() {
    let dir = Scratch::new("farm-100");
    let policy = dir.write("p.json", WOBBLY_CARTPOLE);
    let args = |backend: &str, workers: &str| {
        [
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &policy,
            "--scenarios",
            "1000",
            "--seed",
            "3",
            "--backend",
            backend,
            "--workers",
            workers,
            "--payoffs",
            "--json",
        ]
        .map(String::from)
    };
    let inproc = run_json(&args("inproc", "1").each_ref().map(String::as_str));
    let (farm, _) = run_farm(&args("farm", "100").each_ref().map(String::as_str));
    assert_eq!(farm["workers"], 100);
    assert_eq!(payoff_bits(&farm), payoff_bits(&inproc));
    assert_user_error(
        crate::common::run(&args("farm", "257").each_ref().map(String::as_str)),
        "at most 256 farm workers, not 257",
    );
}
