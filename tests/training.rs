//! `pegasus train` finds good policies, and what it writes evaluates to what it reported.

use crate::common::{Scratch, number, run_json};

#[test]
fn cartpole_fd_balances_every_training_scenario_and_eval_reproduces_it() {
    let dir = Scratch::new("train-cartpole");
    let out = dir.join("run");
    let summary = run_json(&[
        "train",
        "--env",
        "cartpole",
        "--optimizer",
        "fd",
        "--scenarios",
        "64",
        "--seed",
        "1",
        "--out",
        &out,
        "--json",
    ]);
    assert_eq!(number(&summary, "objective"), 500.0, "{summary}");
    let heldout = number(&summary, "heldout_objective");
    assert!(heldout > 400.0 && heldout <= 500.0, "{summary}");
    assert!(summary["heldout_standard_error"].is_number());
    assert_eq!(summary["heldout_scenarios"], 1000);

    let policy = format!("{out}/policy.json");
    let eval = run_json(&[
        "eval",
        "--env",
        "cartpole",
        "--policy",
        &policy,
        "--scenarios",
        "64",
        "--seed",
        "1",
        "--workers",
        "2",
        "--json",
    ]);
    assert_eq!(number(&eval, "objective").to_bits(), 500f64.to_bits());
    let heldout_eval = run_json(&[
        "eval",
        "--env",
        "cartpole",
        "--policy",
        &policy,
        "--scenarios",
        "1000",
        "--seed",
        "1",
        "--heldout",
        "--json",
    ]);
    assert_eq!(
        number(&heldout_eval, "objective").to_bits(),
        heldout.to_bits()
    );

    let history = std::fs::read_to_string(format!("{out}/history.jsonl")).unwrap();
    assert_eq!(
        history.lines().count() as u64,
        summary["iterations"].as_u64().unwrap()
    );
}

#[test]
fn pendulum_training_improves_and_eval_reproduces_the_objective_bit_for_bit() {
    let dir = Scratch::new("train-pendulum");
    let out = dir.join("run");
    let summary = run_json(&[
        "train",
        "--env",
        "pendulum",
        "--scenarios",
        "16",
        "--seed",
        "3",
        "--out",
        &out,
        "--budget",
        "300",
        "--heldout-scenarios",
        "32",
        "--json",
    ]);
    let zero = dir.write(
        "zero.json",
        r#"{"kind": "linear", "input_dim": 3, "output_dim": 1, "weights": [[0, 0, 0]], "bias": [0]}"#,
    );
    let eval = |policy: &str| {
        run_json(&[
            "eval",
            "--env",
            "pendulum",
            "--policy",
            policy,
            "--scenarios",
            "16",
            "--seed",
            "3",
            "--workers",
            "3",
            "--json",
        ])
    };
    let trained = number(&summary, "objective");
    assert!(
        trained > number(&eval(&zero), "objective") + 50.0,
        "{summary}"
    );
    let policy = format!("{out}/policy.json");
    assert_eq!(
        number(&eval(&policy), "objective").to_bits(),
        trained.to_bits()
    );
    assert!(summary["evaluations"].as_u64().unwrap() <= 300);
}
