//! The invariant: the same inputs give the same f64, whatever the thread count or run.

use crate::common::{Scratch, number, run_json};

/// A pendulum policy whose scenarios all pay differently.
const PENDULUM_POLICY: &str = r#"{"kind": "linear", "input_dim": 3, "output_dim": 1,
    "weights": [[-1.3, 0.4, -0.7]], "bias": [0.05]}"#;
/// A cartpole policy that balances some scenarios and drops others.
const WOBBLY_CARTPOLE: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1,
    "weights": [[0.0, 0.0, 1.0, 0.1]], "bias": [0.01]}"#;

fn eval(env: &str, policy: &str, workers: usize) -> serde_json::Value {
    let workers = workers.to_string();
    run_json(&[
        "eval",
        "--env",
        env,
        "--policy",
        policy,
        "--scenarios",
        "97",
        "--seed",
        "5",
        "--workers",
        &workers,
        "--payoffs",
        "--json",
    ])
}

fn bits(value: &serde_json::Value) -> (u64, Vec<u64>) {
    let payoffs = value["payoffs"].as_array().unwrap();
    (
        number(value, "objective").to_bits(),
        payoffs
            .iter()
            .map(|p| p.as_f64().unwrap().to_bits())
            .collect(),
    )
}

#[test]
fn eval_is_identical_for_1_2_3_and_7_threads_and_repeated_runs() {
    let dir = Scratch::new("threads");
    for (env, text) in [("pendulum", PENDULUM_POLICY), ("cartpole", WOBBLY_CARTPOLE)] {
        let policy = dir.write(&format!("{env}.json"), text);
        let reference = eval(env, &policy, 1);
        let (objective, payoffs) = bits(&reference);
        let distinct: std::collections::BTreeSet<_> = payoffs.iter().collect();
        assert!(
            distinct.len() > 10,
            "{env}: payoffs should differ between scenarios"
        );
        for workers in [1, 2, 3, 7] {
            let again = eval(env, &policy, workers);
            assert_eq!(
                bits(&again),
                (objective, payoffs.clone()),
                "{env}, {workers} threads"
            );
            assert_eq!(again["workers"], workers);
        }
    }
}

#[test]
fn a_scenario_pays_the_same_in_any_set_size() {
    let dir = Scratch::new("set-size");
    let policy = dir.write("p.json", PENDULUM_POLICY);
    let small = run_json(&[
        "eval",
        "--env",
        "pendulum",
        "--policy",
        &policy,
        "--scenarios",
        "5",
        "--seed",
        "5",
        "--payoffs",
        "--json",
    ]);
    let large = eval("pendulum", &policy, 3);
    let small = small["payoffs"].as_array().unwrap();
    let large = large["payoffs"].as_array().unwrap();
    assert_eq!(small[..], large[..5]);
}

#[test]
fn heldout_scenarios_differ_from_training_ones() {
    let dir = Scratch::new("heldout");
    let policy = dir.write("p.json", PENDULUM_POLICY);
    let args = |heldout: bool| {
        let mut a = vec![
            "eval",
            "--env",
            "pendulum",
            "--policy",
            &policy,
            "--scenarios",
            "16",
            "--seed",
            "5",
            "--json",
        ];
        if heldout {
            a.push("--heldout");
        }
        run_json(&a)
    };
    let training = args(false);
    let heldout = args(true);
    assert_eq!(heldout["split"], "heldout");
    assert_ne!(
        number(&training, "objective"),
        number(&heldout, "objective")
    );
}
