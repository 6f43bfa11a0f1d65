//! The LQG environment against its closed-form theory.

use crate::common::{Scratch, assert_user_error, number, run, run_json};

#[test]
fn the_double_integrator_optimum_is_the_lectures() {
    let optimum = run_json(&["lqg-optimum", "--json"]);
    assert_eq!(
        format!("{:.6}", number(&optimum, "optimal_average_cost")),
        "0.508713"
    );
    let gain = &optimum["optimal_gain"][0];
    assert_eq!(
        format!(
            "{:.4} {:.4}",
            gain[0].as_f64().unwrap(),
            gain[1].as_f64().unwrap()
        ),
        "2.5857 3.4434"
    );
    let l = &optimum["kalman_gain"];
    assert_eq!(
        format!(
            "{:.4} {:.4}",
            l[0][0].as_f64().unwrap(),
            l[1][0].as_f64().unwrap()
        ),
        "0.3316 0.2585"
    );
    assert_eq!(
        format!("{:.6}", number(&optimum, "lqr_average_cost")),
        "0.179207"
    );
}

/// A random stabilizable system: 3 states (one unstable mode, |λ| = 1.05), 2 inputs,
/// 2 outputs, positive definite costs and covariances (numpy seed 2026).
const SYSTEM: &str = r#"{
  "A": [[-0.5157, 0.1564, -1.233], [0.9075, 0.415, -0.1899], [-0.2028, 0.1976, -0.174]],
  "B": [[-0.2259, 0.7201], [0.5147, -0.0641], [-0.0855, 0.1609]],
  "C": [[-0.614, -0.4038, 0.5483], [-0.1305, -1.3744, -0.4773]],
  "Q": [[0.6691, 0.0346, 0.3816], [0.0346, 1.9166, -0.5013], [0.3816, -0.5013, 1.6204]],
  "R": [[2.0971, 0.2811], [0.2811, 1.4949]],
  "W": [[0.0304, 0.0049, -0.003], [0.0049, 0.0256, -0.0189], [-0.003, -0.0189, 0.0236]],
  "V": [[0.1419, 0.1168], [0.1168, 0.2843]]}"#;

#[test]
fn the_exact_cost_of_the_optimal_gain_matches_a_long_monte_carlo_average() {
    let dir = Scratch::new("lqg-monte-carlo");
    let system = dir.write("system.json", SYSTEM);
    let optimum = run_json(&["lqg-optimum", "--env-config", &system, "--json"]);
    let j_star = number(&optimum, "optimal_average_cost");
    let policy = dir.write("optimal.json", &optimum["optimal_policy"].to_string());

    // The Lyapunov equation gives the closed form back for the optimal gain.
    let exact = run_json(&[
        "lqg-optimum",
        "--env-config",
        &system,
        "--policy",
        &policy,
        "--json",
    ]);
    assert!((number(&exact, "policy_average_cost") - j_star).abs() < 1e-12 * j_star);

    // 200 scenarios of 20 000 steps: the payoff is minus the average stage cost.
    let monte_carlo = run_json(&[
        "eval",
        "--env",
        "lqg",
        "--env-config",
        &system,
        "--policy",
        &policy,
        "--scenarios",
        "200",
        "--seed",
        "3",
        "--horizon",
        "20000",
        "--workers",
        "2",
        "--json",
    ]);
    let average_cost = -number(&monte_carlo, "objective");
    let standard_error = number(&monte_carlo, "standard_error");
    assert!(
        (average_cost - j_star).abs() <= 3.0 * standard_error,
        "Monte Carlo {average_cost} ± {standard_error} vs J* {j_star}"
    );
}

#[test]
fn a_gain_that_destabilizes_has_no_finite_cost() {
    let dir = Scratch::new("lqg-unstable");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 2, "output_dim": 1, "weights": [[5.0, 0.0]]}"#,
    );
    let report = run_json(&["lqg-optimum", "--policy", &policy, "--json"]);
    assert_eq!(report["policy_closed_loop_stable"], false);
    assert!(report["policy_average_cost"].is_null());
}

#[test]
fn bad_matrices_are_refused_with_their_name() {
    let dir = Scratch::new("lqg-bad");
    let cases = [
        (
            r#"{"B": [[0.005, 1.0], [0.1]]}"#,
            "matrix B: row 1 has 1 entries",
        ),
        (r#"{"V": [[-0.1]]}"#, "matrix V is not positive definite"),
        (
            r#"{"W": [[0.01, 0.002], [0.0, 0.01]]}"#,
            "matrix W is not symmetric",
        ),
        (
            r#"{"B": [[0.0], [0.0]]}"#,
            "matrix B: the pair (A, B) is not stabilizable",
        ),
        (
            r#"{"C": [[0.0, 1.0]]}"#,
            "matrix C: the pair (A, C) is not detectable",
        ),
        (
            r#"{"A": [[1.0, 0.1], [0.0, 1.0]], "C": [[1.0]]}"#,
            "matrix C has 1 columns, expected 2",
        ),
    ];
    for (i, (config, needle)) in cases.into_iter().enumerate() {
        let path = dir.write(&format!("c{i}.json"), config);
        assert_user_error(run(&["lqg-optimum", "--env-config", &path]), needle);
    }
}
