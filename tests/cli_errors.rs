//! Bad input exits non-zero with one line on stderr that names what was wrong.

use crate::common::{Scratch, assert_user_error, run, run_with_input};

const CARTPOLE_POLICY: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1,
    "weights": [[0.0, 0.5, 1.0, 4.0]], "bias": [0.0]}"#;

fn eval_args<'a>(policy: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "eval",
        "--env",
        "cartpole",
        "--policy",
        policy,
        "--scenarios",
        "8",
        "--seed",
        "1",
    ];
    args.extend_from_slice(extra);
    args
}

#[test]
fn unknown_environment() {
    let dir = Scratch::new("unknown-env");
    let policy = dir.write("p.json", CARTPOLE_POLICY);
    let mut args = eval_args(&policy, &[]);
    args[2] = "cartpol";
    assert_user_error(run(&args), "unknown environment `cartpol`");
    assert_user_error(
        run_with_input(&["sim", "step", "--env", "nope"], ""),
        "unknown environment `nope`",
    );
}

#[test]
fn malformed_policy_file() {
    let dir = Scratch::new("malformed");
    let policy = dir.write("p.json", r#"{"kind": "linear", "input_dim": 4,"#);
    assert_user_error(run(&eval_args(&policy, &[])), "p.json is malformed");
    let policy = dir.write("q.json", r#"{"kind": "quadratic", "input_dim": 4}"#);
    assert_user_error(run(&eval_args(&policy, &[])), "unknown variant `quadratic`");
    assert_user_error(
        run(&eval_args("/nonexistent/p.json", &[])),
        "cannot read policy file",
    );
}

#[test]
fn wrong_dimensions() {
    let dir = Scratch::new("dims");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 4, "output_dim": 1, "weights": [[1, 2, 3]], "bias": [0]}"#,
    );
    assert_user_error(
        run(&eval_args(&policy, &[])),
        "field `weights[0]` has length 3, expected 4",
    );
    let policy = dir.write(
        "q.json",
        r#"{"kind": "linear", "input_dim": 3, "output_dim": 1, "weights": [[1, 2, 3]], "bias": [0]}"#,
    );
    assert_user_error(
        run(&eval_args(&policy, &[])),
        "field `input_dim` has length 3, expected 4",
    );
    assert_user_error(
        run_with_input(
            &["sim", "step", "--env", "cartpole"],
            r#"{"state": [0, 0, 0], "action": 1}"#,
        ),
        "stdin line 1: state has 3 numbers, cartpole expects 4",
    );
    assert_user_error(
        run_with_input(
            &["sim", "step", "--env", "cartpole"],
            r#"{"state": [0, 0, 0, 0], "action": 2}"#,
        ),
        "action 2 is not one of the 2 discrete actions",
    );
    assert_user_error(
        run_with_input(
            &["sim", "step", "--env", "pendulum"],
            r#"{"state": [0, 0], "action": [1, 2]}"#,
        ),
        "action has 2 numbers, expected 1",
    );
}

#[test]
fn negative_or_zero_counts() {
    let dir = Scratch::new("counts");
    let policy = dir.write("p.json", CARTPOLE_POLICY);
    let mut args = eval_args(&policy, &[]);
    args[6] = "-5";
    assert_user_error(
        run(&args),
        "'--scenarios <M>': -5 is not a count of at least 1",
    );
    args[6] = "0";
    assert_user_error(run(&args), "0 is not a count of at least 1");
    assert_user_error(run(&eval_args(&policy, &["--horizon", "-1"])), "--horizon");
    assert_user_error(run(&eval_args(&policy, &["--workers", "0"])), "--workers");
}

#[test]
fn non_finite_numbers() {
    let dir = Scratch::new("non-finite");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 4, "output_dim": 1, "weights": [[1e999, 0, 0, 0]], "bias": [0]}"#,
    );
    assert_user_error(run(&eval_args(&policy, &[])), "p.json is malformed");
    let good = dir.write("good.json", CARTPOLE_POLICY);
    assert_user_error(
        run(&eval_args(&good, &["--discount", "NaN"])),
        "discount must lie in (0, 1], not NaN",
    );
    assert_user_error(run(&eval_args(&good, &["--discount", "1.5"])), "not 1.5");
    assert_user_error(
        run_with_input(
            &["sim", "step", "--env", "cartpole"],
            r#"{"state": [0, 0, 1e999, 0], "action": 1}"#,
        ),
        "stdin line 1",
    );
}

#[test]
fn bad_environment_config() {
    let dir = Scratch::new("env-config");
    let policy = dir.write("p.json", CARTPOLE_POLICY);
    let config = dir.write("c.json", r#"{"wind_stdev": 1.0}"#);
    assert_user_error(
        run(&eval_args(&policy, &["--env-config", &config])),
        "unknown field `wind_stdev`, expected `wind_std` or `initial_range`",
    );
    let config = dir.write("d.json", r#"{"wind_std": -1.0}"#);
    assert_user_error(
        run(&eval_args(&policy, &["--env-config", &config])),
        "`wind_std` must be a finite number ≥ 0, not -1",
    );
    let config = dir.write("e.json", "[1, 2");
    assert_user_error(
        run(&eval_args(&policy, &["--env-config", &config])),
        "e.json is malformed",
    );
}

#[test]
fn policy_for_another_environment() {
    let dir = Scratch::new("other-env");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 3, "output_dim": 1, "weights": [[1, 2, 3]], "bias": [0], "env": "pendulum"}"#,
    );
    assert_user_error(
        run(&eval_args(&policy, &[])),
        "made for env `pendulum`, not `cartpole`",
    );
}

#[test]
fn unknown_flag_and_kind_that_does_not_fit() {
    assert_user_error(run(&["eval", "--frobnicate"]), "--frobnicate");
    let dir = Scratch::new("kind");
    let out = dir.join("run");
    assert_user_error(
        run(&[
            "train",
            "--env",
            "pendulum",
            "--scenarios",
            "4",
            "--seed",
            "1",
            "--out",
            &out,
            "--policy-kind",
            "logistic",
        ]),
        "a logistic policy cannot drive 1 continuous actions",
    );
}

#[test]
fn every_environment_refuses_states_and_actions_of_the_wrong_length() {
    // (env, a valid state, a valid action)
    let cases = [
        ("cartpole", "[0, 0, 0, 0]", "1"),
        ("pendulum", "[0, 0]", "[0.5]"),
        ("mountaincar-continuous", "[-0.5, 0]", "[0.5]"),
        ("acrobot", "[0, 0, 0, 0]", "2"),
        ("lqg", "[0, 0, 0, 0]", "[0.1]"),
        (
            "helicopter-hover",
            "[0,0,0, 0,0,0, 0,0,0, 0,0,0,1, 0,0,0,0,0,0, 0,0, 0]",
            "[0, 0, 0, 0.2]",
        ),
        ("bicycle", "[0, 0, 0, 0, 0, 0, 0, 0]", "[0, 0]"),
    ];
    for (env, state, action) in cases {
        let good = format!(r#"{{"state": {state}, "action": {action}}}"#);
        let output = run_with_input(&["sim", "step", "--env", env], &good);
        assert!(
            output.status.success(),
            "{env}: {}",
            String::from_utf8_lossy(&output.stderr)
        );

        let mut short_state: Vec<f64> = serde_json::from_str(state).unwrap();
        short_state.pop();
        let bad = serde_json::json!({"state": short_state, "action": serde_json::from_str::<serde_json::Value>(action).unwrap()});
        assert_user_error(
            run_with_input(&["sim", "step", "--env", env], &bad.to_string()),
            "state has",
        );
        let mut long_action: Vec<f64> =
            match serde_json::from_str::<serde_json::Value>(action).unwrap() {
                serde_json::Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
                scalar => vec![scalar.as_f64().unwrap()],
            };
        long_action.push(0.0);
        let bad = serde_json::json!({"state": serde_json::from_str::<serde_json::Value>(state).unwrap(), "action": long_action});
        let bad = bad.to_string();
        assert_user_error(
            run_with_input(&["sim", "step", "--env", env], &bad),
            "action has",
        );
    }
}

/// A default build (no MPI) refuses `--backend mpi` with the way to get it; a build
/// with MPI run outside mpirun is a single rank of its own.
#[test]
fn the_mpi_backend_of_a_build_without_mpi_says_how_to_get_it() {
    let dir = Scratch::new("no-mpi");
    let policy = dir.write("p.json", CARTPOLE_POLICY);
    let output = run(&eval_args(&policy, &["--backend", "mpi", "--json"]));
    if cfg!(feature = "mpi") {
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        let json: serde_json::Value = serde_json::from_slice(&output.stdout).expect("json");
        assert_eq!(json["backend"], "mpi");
        assert_eq!(json["workers"], 1);
    } else {
        assert_user_error(output, "--features mpi");
    }
    assert_user_error(
        run(&eval_args(&policy, &["--backend", "mpi", "--local", "mpi"])),
        "--local",
    );
    assert_user_error(
        run(&eval_args(&policy, &["--local", "farm"])),
        "--local applies to --backend mpi only",
    );
}

/// Started by mpirun without `--backend mpi`, every rank would run the command alone
/// into the same files: refused, rank 0 saying why and the others saying nothing.
#[test]
fn a_command_under_mpirun_without_the_mpi_backend_is_refused() {
    let dir = Scratch::new("stray-rank");
    let policy = dir.write("p.json", CARTPOLE_POLICY);
    let as_rank = |rank: &str| {
        crate::common::pegasus()
            .args(eval_args(&policy, &[]))
            .env("OMPI_COMM_WORLD_SIZE", "3")
            .env("OMPI_COMM_WORLD_RANK", rank)
            .output()
            .expect("run pegasus")
    };
    assert_user_error(as_rank("0"), "add --backend mpi");
    let other = as_rank("2");
    assert_eq!(other.status.code(), Some(2));
    assert!(
        other.stderr.is_empty(),
        "{}",
        String::from_utf8_lossy(&other.stderr)
    );
}
