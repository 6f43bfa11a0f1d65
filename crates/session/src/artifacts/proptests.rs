//! Property tests: arbitrary bytes and arbitrary JSON into every parser a user can
//! reach (policy files, environment configs, task specs, checkpoints, `sim step`
//! lines) end in a value or a typed error, never a panic. A committed corpus of
//! hostile inputs (`tests/fixtures/corpus`) runs through the same parsers first.

use std::path::Path;

use pegasus_core::{PolicyFile, TaskSpec};
use proptest::prelude::*;
use serde_json::Value;

use crate::artifacts::checkpoint::Checkpoint;

/// Field names the parsers know, so that arbitrary JSON reaches past the first check.
const KEYS: &[&str] = &[
    "kind",
    "input_dim",
    "output_dim",
    "weights",
    "bias",
    "log_std",
    "env",
    "A",
    "B",
    "C",
    "Q",
    "R",
    "W",
    "V",
    "wind_std",
    "initial_range",
    "torque_noise_std",
    "wind_max",
    "noise_scale",
    "goal_distance",
    "policy",
    "horizon",
    "discount",
    "scenarios",
    "seed",
    "split",
    "count",
    "env_config",
    "state",
    "action",
    "linear",
    "gaussian",
    "training",
];

fn json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        (-1e6f64..1e6).prop_map(Value::from),
        prop::sample::select(vec![0.0, 1.0, -1.0, 1e300, -1e300, 1e-300, 0.5, 2.0])
            .prop_map(Value::from),
        prop::sample::select(KEYS).prop_map(Value::from),
    ];
    leaf.prop_recursive(3, 48, 6, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..6).prop_map(Value::Array),
            prop::collection::vec((prop::sample::select(KEYS), inner), 0..6).prop_map(|pairs| {
                Value::Object(pairs.into_iter().map(|(k, v)| (k.to_string(), v)).collect())
            }),
        ]
    })
}

/// Every registered environment's id.
fn env_ids() -> Vec<&'static str> {
    pegasus_envs::ENVIRONMENTS.iter().map(|e| e.id).collect()
}

fn policy_text(text: &[u8]) {
    if let Ok(file) = serde_json::from_slice::<PolicyFile>(text) {
        for id in env_ids() {
            let env = pegasus_envs::build(id, None).expect("defaults build");
            let _ = crate::artifacts::input_files::policy_for_env(
                file.clone(),
                Path::new("p.json"),
                env.as_ref(),
            );
        }
    }
}

fn env_config(id: &str, config: &Value) {
    let _ = pegasus_envs::build(id, Some(config));
}

fn spec_bytes(bytes: &[u8]) {
    if let Ok(spec) = TaskSpec::from_json(bytes) {
        let _ = pegasus_envs::build_task(&spec);
    }
}

fn step_line(id: &str, line: &str) {
    let env = pegasus_envs::build(id, None).expect("defaults build");
    let _ = crate::commands::sim::step_lines(env.as_ref(), line.as_bytes(), std::io::sink());
}

fn corpus(name: &str) -> Vec<String> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/corpus")
        .join(name);
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .lines()
        .map(String::from)
        .collect()
}

#[test]
fn the_committed_corpus_ends_in_values_or_errors() {
    for line in corpus("policy.jsonl") {
        policy_text(line.as_bytes());
    }
    for line in corpus("env_config.jsonl") {
        let case: Value = serde_json::from_str(&line).expect("a corpus line");
        env_config(case["env"].as_str().unwrap_or("cartpole"), &case["config"]);
    }
    for line in corpus("spec.jsonl") {
        spec_bytes(line.as_bytes());
    }
    for line in corpus("step.jsonl") {
        let case: Value = serde_json::from_str(&line).expect("a corpus line");
        step_line(
            case["env"].as_str().unwrap_or("cartpole"),
            case["line"].as_str().unwrap_or(""),
        );
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn policy_files_from_arbitrary_bytes(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        policy_text(&bytes);
    }

    #[test]
    fn policy_files_from_arbitrary_json(value in json()) {
        policy_text(value.to_string().as_bytes());
    }

    #[test]
    fn env_configs_from_arbitrary_json(id in prop::sample::select(env_ids()), value in json()) {
        env_config(id, &value);
    }

    #[test]
    fn task_specs_from_arbitrary_bytes_and_json(
        bytes in prop::collection::vec(any::<u8>(), 0..200),
        value in json(),
    ) {
        spec_bytes(&bytes);
        spec_bytes(value.to_string().as_bytes());
    }

    #[test]
    fn sim_step_lines_from_arbitrary_text(id in prop::sample::select(env_ids()), value in json(), text in ".{0,80}") {
        step_line(id, &value.to_string());
        step_line(id, &text);
    }

    #[test]
    fn checkpoints_from_arbitrary_bytes(
        bytes in prop::collection::vec(any::<u8>(), 0..300),
        flips in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..4),
    ) {
        let path = Path::new("checkpoint.bin");
        let _ = Checkpoint::decode(path, &bytes);
        let mut damaged = crate::artifacts::checkpoint::tests::checkpoint().encode();
        for (at, byte) in flips {
            let i = at.index(damaged.len());
            damaged[i] ^= byte.max(1);
        }
        prop_assert!(Checkpoint::decode(path, &damaged).is_err(), "a changed byte went unnoticed");
    }
}
