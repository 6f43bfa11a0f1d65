//! Policies trained by the commands in the README do what the environments issue
//! asks, on held-out scenarios they never saw. The helicopter's commands give its file
//! bit for bit; the bicycle's file predates its step in lanes (our `atan` and `asin`
//! for libm's), where the same command now forks to another policy.

use pegasus_envs::CRASH_STEP_PENALTY;

use crate::common::{Scratch, fixture, number, run_json};

/// Per held-out scenario: (steps, terminated, final reward).
fn episodes(env: &str, policy: &str, extra: &[&str]) -> Vec<(u64, bool, f64)> {
    let mut args = vec![
        "eval",
        "--env",
        env,
        "--policy",
        policy,
        "--scenarios",
        "100",
        "--seed",
        "1",
        "--heldout",
        "--episodes",
        "--workers",
        "2",
        "--json",
    ];
    args.extend_from_slice(extra);
    let report = run_json(&args);
    report["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["steps"].as_u64().unwrap(),
                e["terminated"].as_bool().unwrap(),
                number(e, "final_reward"),
            )
        })
        .collect()
}

#[test]
fn the_trained_helicopter_flies_6000_steps_without_a_crash_on_99_of_100_heldout_scenarios() {
    let policy = fixture("policies/helicopter-hover.json");
    let flights = episodes("helicopter-hover", policy.to_str().unwrap(), &[]);
    // The 6000th step ends every flight and pays 0, crashed or not, as in the 2008
    // competition's code: a flight that got there flew without a crash.
    let flown = flights
        .iter()
        .filter(|(steps, ended, _)| *steps == 6000 && *ended)
        .count();
    assert!(flown >= 99, "{flown} of 100 flew all 6000 steps");
    // A crash costs the worst per-step reward for every step not flown, the crashing
    // one included among those flown. All-zero gains (no collective) fall out of the
    // sky within a second, so the penalty is checked even when the policy never crashes.
    let dir = Scratch::new("heli-zero");
    let zero = dir.write(
        "zero.json",
        &serde_json::json!({
            "kind": "linear", "input_dim": 12, "output_dim": 4,
            "weights": vec![vec![0.0; 12]; 4], "bias": vec![0.0; 4],
        })
        .to_string(),
    );
    let falls = episodes("helicopter-hover", &zero, &[]);
    for (steps, ended, last) in flights.into_iter().chain(falls).filter(|e| e.0 < 6000) {
        assert!(ended, "only a crash ends a flight early");
        assert_eq!(last, -CRASH_STEP_PENALTY * (6000.0 - steps as f64));
    }
}

#[test]
fn the_trained_bicycle_stays_up_for_100_seconds_on_99_of_100_heldout_scenarios() {
    let dir = Scratch::new("bicycle");
    let policy = fixture("policies/bicycle.json");
    let policy = policy.to_str().unwrap();
    // Randløv & Alstrøm's own goal, 1 km away: out of reach in 100 s, so every episode
    // tests balance for its whole length.
    let far = dir.write("far-goal.json", r#"{"goal_distance": 1000}"#);
    let rides = episodes("bicycle", policy, &["--env-config", &far]);
    let upright = rides
        .iter()
        .filter(|(steps, fell, _)| *steps == 10_000 && !fell)
        .count();
    assert!(upright >= 99, "{upright} of 100 stayed up for 100 s");

    // With the default goal, 100 m ahead, how often it gets there.
    let rides = episodes("bicycle", policy, &[]);
    let arrived = rides
        .iter()
        .filter(|(_, ended, last)| *ended && *last > 0.0)
        .count();
    let fell = rides
        .iter()
        .filter(|(_, ended, last)| *ended && *last == -1.0)
        .count();
    assert!(
        arrived >= 90,
        "{arrived} of 100 reached the goal ({fell} fell)"
    );
}

#[test]
fn training_the_helicopter_from_zero_learns_to_hover() {
    let dir = Scratch::new("heli-train");
    let out = dir.join("run");
    // The first of the README's stages: from all-zero gains (an immediate crash) to a
    // hover of 20 s on every training scenario.
    let summary = run_json(&[
        "train",
        "--env",
        "helicopter-hover",
        "--optimizer",
        "cmaes",
        "--scenarios",
        "10",
        "--seed",
        "1",
        "--horizon",
        "200",
        "--budget",
        "6000",
        "--step",
        "0.1",
        "--heldout-scenarios",
        "20",
        "--workers",
        "2",
        "--out",
        &out,
        "--json",
    ]);
    // A crash within the first 200 steps would cost at least 1748.78 × 5800.
    assert!(
        number(&summary, "objective") > -CRASH_STEP_PENALTY * 10.0,
        "{summary}"
    );
}
