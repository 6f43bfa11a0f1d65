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

    let output = Command::new(&python)
        .args([
            "-c",
            "import json; from pegasus.gym import protocol; print(json.dumps(protocol.layouts()))",
        ])
        .env("PYTHONPATH", &package)
        .output()
        .expect("run python");
    let theirs: serde_json::Value = serde_json::from_slice(&output.stdout).expect("layouts");
    assert_eq!(theirs, protocol_as_rust_has_it());
}

/// The gym worker's policy classes (`pegasus.gym.policy`) act as Rust's do: linear
/// policies and discrete mlps bit for bit, an mlp's box actions within a few ulps
/// (tanh), with and without an offset, on arbitrary parameters and observations.
#[test]
fn the_python_policy_acts_as_the_rust_policy_class() {
    use pegasus_core::{ActionSpace, PolicyClass, PolicyKind};
    let Some(python) = python() else { return };
    let package = Path::new(env!("CARGO_MANIFEST_DIR")).join("python");
    // Arbitrary doubles in [-2, 2) from a 64-bit LCG (JSON carries them exactly).
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut draw = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 2.0
    };
    let box_of = |n: usize| ActionSpace::Continuous {
        low: vec![-1.5; n],
        high: vec![1.0; n],
    };
    let cases = [
        (
            PolicyKind::Linear,
            4,
            ActionSpace::Discrete(2),
            true,
            vec![],
        ),
        (
            PolicyKind::Linear,
            6,
            ActionSpace::Discrete(3),
            false,
            vec![],
        ),
        (PolicyKind::Linear, 3, box_of(2), true, vec![]),
        (
            PolicyKind::Mlp,
            4,
            ActionSpace::Discrete(2),
            true,
            vec![5, 3],
        ),
        (PolicyKind::Mlp, 3, box_of(2), true, vec![4]),
    ];
    let mut requests = Vec::new();
    let mut expected = Vec::new();
    for (kind, obs, actions, bias, hidden) in cases {
        // The worker's mlp squashes with Python's math.tanh (the platform libm's), Rust
        // with pegasus-lanes' own, within a few ulps of each other: a box action of an
        // mlp may differ in its last bits (docs/gymnasium.md). Everything else is exact.
        let boxed = matches!(actions, ActionSpace::Continuous { .. });
        let tolerance = if kind == PolicyKind::Mlp && boxed {
            MLP_BOX_ULPS
        } else {
            0
        };
        let class = PolicyClass::new(kind, obs, actions.clone(), bias)
            .and_then(|c| c.with_hidden(&hidden))
            .expect("a class");
        let theta: Vec<f64> = (0..class.param_count()).map(|_| draw()).collect();
        let xs: Vec<Vec<f64>> = (0..40)
            .map(|_| (0..obs).map(|_| draw()).collect())
            .collect();
        let mut z = vec![0.0; class.scratch_len()];
        let mut action = vec![0.0; actions.dim()];
        let acts: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| {
                class.act::<f64>(&theta, x, &[], &mut z, &mut action);
                action.clone()
            })
            .collect();
        let space = match &actions {
            ActionSpace::Discrete(n) => serde_json::json!({"discrete": n}),
            ActionSpace::Continuous { low, high } => {
                serde_json::json!({"box": {"low": low, "high": high}})
            }
        };
        let kind = if kind == PolicyKind::Mlp {
            "mlp"
        } else {
            "linear"
        };
        requests.push(serde_json::json!({
            "spec": {"kind": kind, "bias": bias, "hidden": hidden},
            "observation_dim": obs, "actions": space, "theta": theta, "xs": xs,
        }));
        expected.push((acts, tolerance));
    }
    let script = "import json, sys\n\
        from pegasus.gym.policy import Policy\n\
        out = []\n\
        for c in json.load(sys.stdin):\n\
        \x20   p = Policy(c['spec'], c['observation_dim'], c['actions'])\n\
        \x20   acts = [p.act(c['theta'], x) for x in c['xs']]\n\
        \x20   out.append([[float(a)] if not isinstance(a, list) else a for a in acts])\n\
        print(json.dumps(out))\n";
    let mut child = Command::new(&python)
        .args(["-c", script])
        .env("PYTHONPATH", &package)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("run python");
    use std::io::Write as _;
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(serde_json::to_string(&requests).expect("json").as_bytes())
        .expect("write the cases");
    let output = child.wait_with_output().expect("python's actions");
    let theirs: Vec<Vec<Vec<f64>>> = serde_json::from_slice(&output.stdout).expect("actions");
    // Ulps apart (the numbers here are finite and of one sign when close).
    let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
    for (case, ((ours, tolerance), theirs)) in expected.iter().zip(&theirs).enumerate() {
        for (x, (a, b)) in ours.iter().zip(theirs).enumerate() {
            let worst = a
                .iter()
                .zip(b)
                .map(|(&a, &b)| ulps(a, b))
                .max()
                .unwrap_or(0);
            assert!(
                a.len() == b.len() && worst <= *tolerance,
                "case {case}, observation {x}: Rust {a:?}, Python {b:?} ({worst} ulps apart)"
            );
        }
    }
}

/// How far apart the Python and Rust mlp's box actions may be, in ulps: tanh within 3
/// ulps of glibc's on each side, grown by the output layer's sum.
const MLP_BOX_ULPS: u64 = 16;

/// Everything the Python worker mirrors of the farm protocol, from Rust's own types
/// and constants, in the shape of `pegasus.gym.protocol.layouts()`.
fn protocol_as_rust_has_it() -> serde_json::Value {
    use pegasus_farm::protocol::{self as p, Assignment, RequestHeader, ResultHeader, TaskHeader};
    use serde_json::json;
    use std::mem::{align_of, offset_of, size_of};

    /// The size of the field a projection reads.
    fn size_of_field<T, F>(_: impl Fn(&T) -> &F) -> usize {
        size_of::<F>()
    }
    let type_names = p::type_names();
    let type_name = |header: &str| {
        let found = type_names.iter().find(|(name, _)| *name == header);
        found.map(|(_, type_name)| *type_name)
    };
    macro_rules! structure {
        ($t:ident, [$($f:ident),*]) => {
            json!({
                "size": size_of::<$t>(),
                "align": align_of::<$t>(),
                "type_name": type_name(stringify!($t)),
                "fields": {$(stringify!($f): [offset_of!($t, $f), size_of_field(|h: &$t| &h.$f)]),*},
            })
        };
    }
    json!({
        "structures": {
            "TaskHeader": structure!(TaskHeader,
                [version, reserved, run_id, spin_nanos, noise_budget]),
            "Assignment": structure!(Assignment,
                [slot, flags, start, end]),
            "RequestHeader": structure!(RequestHeader,
                [version, kind, run_id, request_id, batch_id, seed, split, assignment_count,
                 scenario_count, candidates, dim, piece_level, reserved, assignments]),
            "ResultHeader": structure!(ResultHeader,
                [version, kind, run_id, slot, pid, request_id, batch_id, start, end, rows,
                 steps, compute_nanos, dim, probe, node_id, message_len, message]),
        },
        "request_kinds": {
            "EVALUATE": p::RequestKind::Evaluate as u32,
            "STOP": p::RequestKind::Stop as u32,
            "STATISTICS": p::RequestKind::Statistics as u32,
        },
        "result_kinds": {
            "READY": p::ResultKind::Ready as u32,
            "HEARTBEAT": p::ResultKind::Heartbeat as u32,
            "ERROR": p::ResultKind::Error as u32,
            "JOINED": p::ResultKind::Joined as u32,
            "RAW_PAYOFFS": p::ResultKind::RawPayoffs as u32,
            "RAW_STATISTICS": p::ResultKind::RawStatistics as u32,
        },
        "splits": {
            "TRAINING": split_of(pegasus_core::ScenarioSet::training(1, 1)),
            "HELDOUT": split_of(pegasus_core::ScenarioSet::heldout(1, 1)),
        },
        "services": {
            "TASK": p::TASK,
            "REQUESTS": p::REQUESTS,
            "RESULTS": p::RESULTS,
            "WAKE_WORKERS": p::WAKE_WORKERS,
            "WAKE_COORDINATOR": p::WAKE_COORDINATOR,
        },
        "constants": {
            "PROTOCOL_VERSION": p::PROTOCOL_VERSION,
            "MAX_ASSIGNMENTS": p::MAX_ASSIGNMENTS,
            "MAX_MESSAGE": p::MAX_MESSAGE,
            "MAX_PIECE_LEVEL": pegasus_core::reduction::MAX_PIECE_LEVEL,
            "PROBE_SEED": p::PROBE_SEED,
            "REVOKE": p::REVOKE,
        },
    })
}

/// The wire value of a scenario set's split, as the coordinator writes it.
fn split_of(scenarios: pegasus_core::ScenarioSet) -> u32 {
    let mut header = pegasus_farm::protocol::RequestHeader::default();
    header.set_scenarios(&scenarios);
    header.split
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
