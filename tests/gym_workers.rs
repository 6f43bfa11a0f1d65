//! `gym:ID`: gymnasium environments stepped by Python farm workers. A plain serial
//! loop over `gymnasium.make(ID)` (tests/python/reference.py, no farm) decides the
//! payoffs; the farm must give its objective bit for bit, for one worker or two,
//! through a worker's crash, and leave nothing behind when its coordinator dies.
//!
//! They need a Python with gymnasium[mujoco] 1.4.0 and iceoryx2 0.10: `scripts/test`
//! makes one in `target/py` (or use `PEGASUS_PYTHON`). Without one they say so and
//! pass, unless `PEGASUS_REQUIRE_PYTHON` is set, as `scripts/test` sets it.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use pegasus_core::{Reduced, ScenarioSet};

use crate::common::{
    Scratch, assert_no_farm_leftovers, assert_user_error, children_of, eventually, finish,
    is_running, number, run_json,
};

/// The interpreter of the tests' Python workers, if there is one.
fn python() -> Option<PathBuf> {
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/py/bin/python");
    let found = std::env::var_os("PEGASUS_PYTHON")
        .map(PathBuf::from)
        .or_else(|| venv.exists().then_some(venv));
    crate::common::or_skip(
        found,
        "PEGASUS_REQUIRE_PYTHON",
        "Python with gymnasium (target/py)",
    )
}

const CARTPOLE_POLICY: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1,
    "weights": [[0.1, 0.3, 1.0, 0.2]], "bias": [0.02]}"#;
const PENDULUM_POLICY: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1,
    "weights": [[0.4, 2.5, 0.3, 0.25]], "bias": [0.0]}"#;

/// The payoffs of the reference loop for the linear policy `theta` (with an offset)
/// on the scenarios `set`.
fn reference_payoffs(
    python: &Path,
    gym_id: &str,
    set: &ScenarioSet,
    theta: &[f64],
    hidden: &[usize],
    horizon: usize,
) -> Vec<f64> {
    let seeds: Vec<u64> = (0..set.count).map(|i| set.reset_seed(i)).collect();
    let input = serde_json::json!({
        "env": gym_id, "seeds": seeds, "theta": theta, "bias": true, "hidden": hidden,
        "horizon": horizon, "discount": 1.0,
    });
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/reference.py");
    let mut child = Command::new(python)
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run the reference");
    use std::io::Write;
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(input.to_string().as_bytes())
        .expect("write the task");
    let output = child.wait_with_output().expect("the reference's output");
    assert!(output.status.success(), "the reference failed");
    serde_json::from_slice(&output.stdout).expect("a list of payoffs")
}

/// `eval` of a policy on the farm of `workers` Python workers.
fn farm_eval(python: &Path, env: &str, policy: &str, workers: usize, heldout: bool) -> f64 {
    let workers = workers.to_string();
    let mut args = vec![
        "eval",
        "--env",
        env,
        "--policy",
        policy,
        "--scenarios",
        "7",
        "--seed",
        "3",
        "--backend",
        "farm",
        "--workers",
        &workers,
        "--json",
    ];
    if heldout {
        args.push("--heldout");
    }
    let python = python.to_str().expect("a UTF-8 path");
    args.extend(["--python", python]);
    number(&run_json(&args), "objective")
}

#[test]
fn the_objective_is_the_reference_loops_bit_for_bit_for_one_and_two_workers() {
    let Some(python) = python() else { return };
    let dir = Scratch::new("gym-bits");
    for (gym_id, policy, theta, horizon) in [
        (
            "CartPole-v1",
            CARTPOLE_POLICY,
            [0.1, 0.3, 1.0, 0.2, 0.02],
            500,
        ),
        (
            "InvertedPendulum-v5",
            PENDULUM_POLICY,
            [0.4, 2.5, 0.3, 0.25, 0.0],
            1000,
        ),
    ] {
        let file = dir.write(&format!("{gym_id}.json"), policy);
        let env = format!("gym:{gym_id}");
        for heldout in [false, true] {
            let set = if heldout {
                ScenarioSet::heldout(3, 7)
            } else {
                ScenarioSet::training(3, 7)
            };
            let payoffs = reference_payoffs(&python, gym_id, &set, &theta, &[], horizon);
            let distinct = payoffs
                .iter()
                .map(|p| p.to_bits())
                .collect::<std::collections::HashSet<_>>();
            assert!(
                distinct.len() > 1,
                "{gym_id}: the scenarios must differ: {payoffs:?}"
            );
            let expected = Reduced::of_table(1, 7, &payoffs).mean(0);
            for workers in [1, 2] {
                let objective = farm_eval(&python, &env, &file, workers, heldout);
                assert_eq!(
                    objective.to_bits(),
                    expected.to_bits(),
                    "{env}, W = {workers}, held-out {heldout}: {objective} vs {expected} from {payoffs:?}"
                );
            }
        }
    }
}

#[test]
fn an_mlp_policy_drives_a_gym_environment_as_the_reference_computes_it() {
    let Some(python) = python() else { return };
    let dir = Scratch::new("gym-mlp");
    // 4 → 3 tanh units → 1 output: rows of W₁, b₁, then W_out, b_out.
    let theta = [
        0.3, -0.2, 1.1, 0.4, -0.5, 0.7, 0.9, 0.1, 0.2, 0.6, -1.2, 0.8, 0.05, -0.1, 0.02, 1.5, -0.7,
        0.9, 0.01,
    ];
    let layers = serde_json::json!([
        {"weights": [&theta[0..4], &theta[4..8], &theta[8..12]], "bias": &theta[12..15]},
        {"weights": [&theta[15..18]], "bias": &theta[18..19]},
    ]);
    let policy = serde_json::json!({
        "kind": "mlp", "input_dim": 4, "output_dim": 1, "hidden": [3], "layers": layers,
    });
    let file = dir.write("mlp.json", &policy.to_string());
    let set = ScenarioSet::training(3, 7);
    let payoffs = reference_payoffs(&python, "CartPole-v1", &set, &theta, &[3], 500);
    let expected = Reduced::of_table(1, 7, &payoffs).mean(0);
    let objective = farm_eval(&python, "gym:CartPole-v1", &file, 2, false);
    assert_eq!(
        objective.to_bits(),
        expected.to_bits(),
        "{objective} vs {expected} from {payoffs:?}"
    );
}

#[test]
fn the_python_side_draws_pegasus_reset_seeds_and_mirrors_the_header_layouts() {
    let Some(python) = python() else { return };
    let package = Path::new(env!("CARGO_MANIFEST_DIR")).join("python");
    for (split, set) in [
        ("training", ScenarioSet::training(u64::MAX - 4, 5)),
        ("heldout", ScenarioSet::heldout(7, 5)),
    ] {
        let output = Command::new(&python)
            .args([
                "-m",
                "pegasus.gym",
                "seeds",
                "--split",
                split,
                "--count",
                "5",
            ])
            .args(["--seed", &set.seed.to_string()])
            .env("PYTHONPATH", &package)
            .output()
            .expect("run pegasus.gym seeds");
        let seeds: Vec<u64> = serde_json::from_slice(&output.stdout).expect("seeds");
        let ours: Vec<u64> = (0..5).map(|i| set.reset_seed(i)).collect();
        assert_eq!(seeds, ours, "{split}");
    }

    use pegasus_farm::protocol::{Assignment, RequestHeader, ResultHeader, TaskHeader};
    use std::mem::{align_of, offset_of, size_of};
    let output = Command::new(&python)
        .args([
            "-c",
            "import json; from pegasus.gym import protocol; print(json.dumps(protocol.layouts()))",
        ])
        .env("PYTHONPATH", &package)
        .output()
        .expect("run python");
    let theirs: serde_json::Value = serde_json::from_slice(&output.stdout).expect("layouts");
    let ours = serde_json::json!({
        "TaskHeader": [size_of::<TaskHeader>(), align_of::<TaskHeader>()],
        "Assignment": [size_of::<Assignment>(), align_of::<Assignment>()],
        "RequestHeader": [size_of::<RequestHeader>(), align_of::<RequestHeader>()],
        "ResultHeader": [size_of::<ResultHeader>(), align_of::<ResultHeader>()],
        "RequestHeader.piece_level": offset_of!(RequestHeader, piece_level),
        "RequestHeader.assignments": offset_of!(RequestHeader, assignments),
        "ResultHeader.probe": offset_of!(ResultHeader, probe),
        "ResultHeader.node_id": offset_of!(ResultHeader, node_id),
        "ResultHeader.message": offset_of!(ResultHeader, message),
        "PROTOCOL_VERSION": pegasus_farm::protocol::PROTOCOL_VERSION,
        "MAX_ASSIGNMENTS": pegasus_farm::protocol::MAX_ASSIGNMENTS,
        "MAX_MESSAGE": pegasus_farm::protocol::MAX_MESSAGE,
        "MAX_PIECE_LEVEL": pegasus_core::reduction::MAX_PIECE_LEVEL,
        "PROBE_SEED": pegasus_farm::protocol::PROBE_SEED,
    });
    assert_eq!(theirs, ours);
}

fn training_args(out: &str, python: &Path, workers: &str) -> Vec<String> {
    [
        "train",
        "--env",
        "gym:CartPole-v1",
        "--optimizer",
        "cmaes",
        "--scenarios",
        "16",
        "--seed",
        "2",
        "--budget",
        "150",
        "--backend",
        "farm",
        "--workers",
        workers,
        "--out",
        out,
        "--json",
        "--python",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([python.display().to_string()])
    .collect()
}

/// Starts a gym training run of 2 workers into `out` and waits until `batches` of
/// its batches are in the history; returns the coordinator and its workers' pids.
fn start_training(out: &str, python: &Path, batches: usize) -> (std::process::Child, Vec<u32>) {
    let child = crate::common::spawn(training_args(out, python, "2"));
    let history = format!("{out}/history.jsonl");
    let started = eventually(60.0, || {
        std::fs::read_to_string(&history).is_ok_and(|h| h.lines().count() >= batches)
    });
    assert!(started, "training did not get under way");
    let workers = children_of(child.id());
    assert_eq!(workers.len(), 2, "two workers: {workers:?}");
    (child, workers)
}

#[test]
fn a_python_worker_killed_mid_training_is_replaced_and_changes_nothing() {
    let Some(python) = python() else { return };
    let dir = Scratch::new("gym-kill");
    let reference_out = dir.join("reference");
    let reference = run_json(
        &training_args(&reference_out, &python, "1")
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );
    let out = dir.join("struck");
    let (child, workers) = start_training(&out, &python, 2);
    let coordinator = child.id();
    unsafe { libc::kill(workers[0] as i32, libc::SIGKILL) };
    let output = finish(child, 180);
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
    let policy = std::fs::read(format!("{out}/policy.json")).unwrap();
    let reference_policy = std::fs::read(format!("{reference_out}/policy.json")).unwrap();
    assert_eq!(policy, reference_policy, "the final policies differ");
    assert_eq!(
        number(&summary, "heldout_objective").to_bits(),
        number(&reference, "heldout_objective").to_bits()
    );
    assert!(children_of(coordinator).is_empty());
    assert_no_farm_leftovers(coordinator);
}

#[test]
fn python_workers_exit_within_two_seconds_of_their_coordinator_and_leave_no_files() {
    let Some(python) = python() else { return };
    let dir = Scratch::new("gym-orphans");
    let out = dir.join("run");
    let (mut child, workers) = start_training(&out, &python, 1);
    let coordinator = child.id();
    child.kill().expect("kill the coordinator");
    child.wait().expect("reap the coordinator");
    let gone = eventually(2.0, || workers.iter().all(|&w| !is_running(w)));
    assert!(
        gone,
        "workers {workers:?} outlived their coordinator by 2 s"
    );
    // The workers removed the run's files before they exited: no next run was needed.
    assert_no_farm_leftovers(coordinator);
}

/// Python workers train InvertedPendulum-v5 past gymnasium's threshold. The default
/// optimizer reaches V̂ = 1000 within 460 evaluations; its convergence checks after
/// that (1,600 evaluations, 4 min) are the README's figure, not this test's.
#[test]
fn python_workers_train_the_inverted_pendulum_past_its_reward_threshold() {
    let Some(python) = python() else { return };
    let dir = Scratch::new("gym-train");
    let out = dir.join("run");
    let python = python.display().to_string();
    let summary = run_json(&[
        "train",
        "--env",
        "gym:InvertedPendulum-v5",
        "--scenarios",
        "16",
        "--seed",
        "1",
        "--budget",
        "500",
        "--heldout-scenarios",
        "100",
        "--backend",
        "farm",
        "--workers",
        "2",
        "--python",
        &python,
        "--out",
        &out,
        "--json",
    ]);
    let heldout = number(&summary, "heldout_objective");
    assert!(heldout >= 950.0, "held-out V̂ {heldout} < 950: {summary}");
}

#[test]
fn gym_ids_are_refused_where_rust_would_step_them_and_bad_ids_are_named() {
    let Some(python) = python() else { return };
    let python = python.display().to_string();
    let dir = Scratch::new("gym-refusals");
    let policy = dir.write("p.json", CARTPOLE_POLICY);
    let wide = dir.write(
        "wide.json",
        r#"{"kind": "linear", "input_dim": 3, "output_dim": 1, "weights": [[1, 2, 3]], "bias": [0]}"#,
    );
    let eval = |env: &str, policy: &str, python: &str, extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--env",
            env,
            "--policy",
            policy,
            "--scenarios",
            "2",
            "--seed",
            "1",
            "--python",
            python,
        ];
        args.extend(extra);
        crate::common::run(&args)
    };
    let farm = ["--backend", "farm"];
    let cartpole = "gym:CartPole-v1";
    assert_user_error(
        eval(cartpole, &policy, &python, &[]),
        "inproc cannot evaluate gym:CartPole-v1",
    );
    let out = dir.join("softmax");
    let softmax = crate::common::run(&[
        "train",
        "--env",
        cartpole,
        "--policy-kind",
        "softmax",
        "--scenarios",
        "2",
        "--seed",
        "1",
        "--backend",
        "farm",
        "--python",
        &python,
        "--out",
        &out,
    ]);
    assert_user_error(
        softmax,
        "--policy-kind softmax: Python workers drive gym:CartPole-v1 with linear",
    );
    assert_user_error(
        eval(
            cartpole,
            &policy,
            &python,
            &["--backend", "farm", "--json", "--payoffs"],
        ),
        "--payoffs replays every scenario in this process",
    );
    assert_user_error(
        eval("gym:NoSuchEnv-v0", &policy, &python, &farm),
        "cannot make gym:NoSuchEnv-v0: NameNotFound",
    );
    assert_user_error(
        eval(cartpole, &policy, "/nonexistent/python", &farm),
        "--python /nonexistent/python: cannot be run",
    );
    assert_user_error(eval(cartpole, &wide, &python, &farm), "wide.json");
    assert_user_error(
        eval(cartpole, &policy, &python, &["--backend", "mpi"]),
        "--backend mpi cannot evaluate gym:CartPole-v1",
    );
    let step = crate::common::run_with_input(
        &["sim", "step", "--env", cartpole],
        r#"{"state": [0, 0, 0, 0], "action": 1}"#,
    );
    assert_user_error(step, "only Python farm workers step it");
    let compare = crate::common::run(&[
        "compare",
        "--env",
        cartpole,
        "--scenarios",
        "2",
        "--seed",
        "1",
        "--rollouts",
        "100",
        "--backend",
        "farm",
        "--python",
        &python,
    ]);
    assert_user_error(
        compare,
        "--optimizers reinforce runs its episodes in this process",
    );
    let bench = crate::common::run(&["bench", "--env", cartpole]);
    assert_user_error(
        bench,
        "`cargo bench --bench gym_workers_speed` measures Python workers",
    );
}

#[test]
fn ars_v2_gets_its_observation_statistics_from_python_workers_alike_for_one_and_two() {
    let Some(python) = python() else { return };
    let dir = Scratch::new("gym-ars");
    let python = python.display().to_string();
    let mut policies = Vec::new();
    for workers in ["1", "2"] {
        let out = dir.join(workers);
        let summary = run_json(&[
            "train",
            "--env",
            "gym:CartPole-v1",
            "--optimizer",
            "ars",
            "--ars-v2",
            "--scenarios",
            "5",
            "--seed",
            "4",
            "--budget",
            "40",
            "--backend",
            "farm",
            "--workers",
            workers,
            "--python",
            &python,
            "--out",
            &out,
            "--json",
        ]);
        assert!(number(&summary, "objective") > 9.0, "{summary}");
        policies.push(std::fs::read(format!("{out}/policy.json")).expect("a policy"));
    }
    assert_eq!(
        policies[0], policies[1],
        "W = 1 and W = 2 trained different policies"
    );
}
