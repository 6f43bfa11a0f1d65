//! The optimizers through the command line: LQG to within 1% of its optimum, PEGASUS
//! against REINFORCE, the same policy on every backend, and resuming a killed run.

use std::process::Stdio;

use crate::common::{Scratch, eventually, finish, number, pegasus, run_json};

/// The exact average cost of a trained LQG policy, relative to J*.
fn cost_over_optimum(policy: &str) -> f64 {
    let report = run_json(&["lqg-optimum", "--policy", policy, "--json"]);
    number(&report, "policy_average_cost") / number(&report, "optimal_average_cost")
}

#[test]
fn nelder_mead_cmaes_and_fd_reach_the_lqg_optimum_within_one_percent() {
    let dir = Scratch::new("lqg-optimizers");
    for optimizer in ["nelder-mead", "cmaes", "fd"] {
        let out = dir.join(optimizer);
        let summary = run_json(&[
            "train",
            "--env",
            "lqg",
            "--optimizer",
            optimizer,
            "--scenarios",
            "100",
            "--seed",
            "1",
            "--horizon",
            "400",
            "--budget",
            "1500",
            "--heldout-scenarios",
            "100",
            "--workers",
            "2",
            "--out",
            &out,
            "--json",
        ]);
        let ratio = cost_over_optimum(&format!("{out}/policy.json"));
        assert!(ratio < 1.01, "{optimizer}: J(F̂) = {ratio} J* ({summary})");
    }
}

#[test]
fn reinforce_at_the_same_rollout_budget_is_measurably_worse_on_lqg() {
    let report = run_json(&[
        "compare",
        "--env",
        "lqg",
        "--scenarios",
        "50",
        "--seed",
        "2",
        "--rollouts",
        "40000",
        "--optimizers",
        "fd,nelder-mead,cmaes,reinforce",
        "--heldout-scenarios",
        "400",
        "--workers",
        "2",
        "--json",
    ]);
    let results = report["results"].as_array().unwrap();
    let row = |name: &str| results.iter().find(|r| r["optimizer"] == name).unwrap();
    let reinforce = row("reinforce");
    assert_eq!(reinforce["rollouts"], 40000);
    for name in ["fd", "nelder-mead", "cmaes"] {
        let pegasus = row(name);
        assert!(pegasus["rollouts"].as_u64().unwrap() <= 40000);
        let gap = number(pegasus, "heldout_objective") - number(reinforce, "heldout_objective");
        let se = number(pegasus, "heldout_standard_error")
            .hypot(number(reinforce, "heldout_standard_error"));
        assert!(
            gap > 3.0 * se,
            "{name} beats reinforce by {gap} only (s.e. {se})"
        );
    }
}

#[test]
fn the_same_optimizer_seed_and_budget_give_the_same_policy_on_every_backend() {
    let dir = Scratch::new("backends");
    for optimizer in ["cmaes", "ars", "spsa", "random-search", "nelder-mead"] {
        let mut policies = Vec::new();
        for (name, backend) in [
            ("serial", &["--backend", "inproc", "--workers", "1"][..]),
            ("threads", &["--backend", "inproc", "--workers", "3"][..]),
            ("farm", &["--backend", "farm", "--workers", "2"][..]),
        ] {
            let out = dir.join(&format!("{optimizer}-{name}"));
            let mut args = vec![
                "train",
                "--env",
                "pendulum",
                "--optimizer",
                optimizer,
                "--scenarios",
                "12",
                "--seed",
                "7",
                "--budget",
                "120",
                "--heldout-scenarios",
                "10",
                "--step",
                "0.3",
                "--out",
                &out,
                "--json",
            ];
            args.extend_from_slice(backend);
            run_json(&args);
            policies.push(std::fs::read(format!("{out}/policy.json")).unwrap());
        }
        assert!(
            policies.windows(2).all(|w| w[0] == w[1]),
            "{optimizer}: policies differ between backends"
        );
    }
}

#[test]
fn a_training_run_killed_and_resumed_ends_with_the_uninterrupted_policy() {
    let dir = Scratch::new("resume");
    let args = |out: &str| -> Vec<String> {
        [
            "train",
            "--env",
            "pendulum",
            "--optimizer",
            "cmaes",
            "--scenarios",
            "200",
            "--seed",
            "5",
            "--budget",
            "400",
            "--heldout-scenarios",
            "20",
            "--step",
            "0.5",
            "--out",
            out,
            "--json",
        ]
        .map(String::from)
        .to_vec()
    };
    let whole = dir.join("whole");
    let reference = run_json(&args(&whole).iter().map(String::as_str).collect::<Vec<_>>());

    let struck = dir.join("struck");
    let mut child = pegasus()
        .args(args(&struck))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn pegasus");
    let history = format!("{struck}/history.jsonl");
    let under_way = eventually(60.0, || {
        std::fs::read_to_string(&history).is_ok_and(|h| h.lines().count() >= 3)
    });
    assert!(under_way, "training did not get under way");
    child.kill().expect("kill the run");
    let status = child.wait().expect("reap the run");
    // The kill landed mid-run: by the signal, before the end, after a checkpoint.
    use std::os::unix::process::ExitStatusExt;
    assert_eq!(status.signal(), Some(libc::SIGKILL), "{status}");
    assert!(!std::path::Path::new(&format!("{struck}/policy.json")).exists());
    let batches_before_the_kill = std::fs::read_to_string(&history).unwrap().lines().count();
    assert!(batches_before_the_kill < number(&reference, "iterations") as usize);
    assert!(std::path::Path::new(&format!("{struck}/checkpoint.bin")).exists());

    let mut resume = args(&struck);
    resume.push("--resume".into());
    let output = finish(crate::common::spawn(&resume), 120);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let resumed: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(
        number(&resumed, "objective").to_bits(),
        number(&reference, "objective").to_bits()
    );
    assert_eq!(
        std::fs::read(format!("{struck}/policy.json")).unwrap(),
        std::fs::read(format!("{whole}/policy.json")).unwrap()
    );

    // A checkpoint is refused for a different run.
    let mut other = args(&struck);
    other[6] = "100".into(); // --scenarios
    other.push("--resume".into());
    let output = pegasus().args(&other).output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("belongs to another run")
            && stderr.contains("task.scenarios.count 100 (checkpoint: 200)"),
        "{stderr}"
    );
}

#[test]
fn the_landscape_is_a_curve_on_fixed_scenarios_and_a_cloud_on_fresh_ones() {
    let dir = Scratch::new("landscape");
    let svg = dir.join("line.svg");
    // A line through the optimal gain, where every point is a stable controller.
    let optimum = run_json(&["lqg-optimum", "--json"]);
    let center = dir.write("optimal.json", &optimum["optimal_policy"].to_string());
    let report = run_json(&[
        "landscape",
        "--env",
        "lqg",
        "--scenarios",
        "8",
        "--seed",
        "3",
        "--points",
        "15",
        "--span",
        "1",
        "--from",
        &center,
        "--svg",
        &svg,
        "--json",
    ]);
    let points = report["points"].as_array().unwrap();
    assert_eq!(points.len(), 15);
    let fixed: Vec<f64> = points
        .iter()
        .map(|p| p["fixed"].as_f64().unwrap())
        .collect();
    let fresh: Vec<f64> = points
        .iter()
        .map(|p| p["fresh"].as_f64().unwrap())
        .collect();
    // Roughness: the mean squared second difference, noisy dots far above the curve.
    let roughness = |v: &[f64]| {
        v.windows(3)
            .map(|w| (w[0] - 2.0 * w[1] + w[2]).powi(2))
            .sum::<f64>()
    };
    assert!(
        roughness(&fresh) > 10.0 * roughness(&fixed),
        "fixed {fixed:?} fresh {fresh:?}"
    );
    let drawing = std::fs::read_to_string(&svg).unwrap();
    assert!(drawing.starts_with("<svg") && drawing.contains("<polyline"));
    assert_eq!(drawing.matches("<circle").count(), 15);
}
