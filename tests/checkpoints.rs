//! Checkpoints: a damaged, truncated or foreign checkpoint is refused with a line of
//! its own, and the refused resume changes no file of the run.

use std::collections::BTreeMap;
use std::path::Path;

use crate::common::{Scratch, assert_user_error, run, run_json};

fn train_args(out: &str, seed: &str) -> Vec<String> {
    [
        "train",
        "--env",
        "pendulum",
        "--optimizer",
        "cmaes",
        "--scenarios",
        "8",
        "--seed",
        seed,
        "--horizon",
        "50",
        "--budget",
        "60",
        "--heldout-scenarios",
        "4",
        "--out",
        out,
        "--json",
    ]
    .map(String::from)
    .to_vec()
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).unwrap(),
            )
        })
        .collect()
}

#[test]
fn damaged_and_foreign_checkpoints_get_three_distinct_errors_and_change_nothing() {
    let dir = Scratch::new("checkpoints");
    let (ours, theirs) = (dir.join("ours"), dir.join("theirs"));
    for (out, seed) in [(&ours, "1"), (&theirs, "2")] {
        let args = train_args(out, seed);
        run_json(&args.iter().map(String::as_str).collect::<Vec<_>>());
    }
    let checkpoint = Path::new(&ours).join("checkpoint.bin");
    let good = std::fs::read(&checkpoint).unwrap();
    let mut flipped = good.clone();
    flipped[good.len() / 2] ^= 0x01;
    let foreign = std::fs::read(Path::new(&theirs).join("checkpoint.bin")).unwrap();
    let cases: [(&str, Vec<u8>, &str); 3] = [
        (
            "one byte flipped",
            flipped,
            "is corrupted: its checksum does not match",
        ),
        (
            "cut in half",
            good[..good.len() / 2].to_vec(),
            "is truncated",
        ),
        (
            "another run's",
            foreign,
            "belongs to another run: task.scenarios.seed 1 (checkpoint: 2)",
        ),
    ];
    let mut messages = Vec::new();
    for (what, bytes, needle) in cases {
        std::fs::write(&checkpoint, &bytes).unwrap();
        let before = files(Path::new(&ours));
        let mut args = train_args(&ours, "1");
        args.push("--resume".into());
        let output = run(&args.iter().map(String::as_str).collect::<Vec<_>>());
        messages.push(String::from_utf8_lossy(&output.stderr).into_owned());
        assert_user_error(output, needle);
        assert_eq!(
            files(Path::new(&ours)),
            before,
            "{what}: the refused resume changed files"
        );
    }
    messages.dedup();
    assert_eq!(messages.len(), 3, "{messages:?}");

    // The intact checkpoint resumes the finished run to the same policy.
    std::fs::write(&checkpoint, &good).unwrap();
    let policy = std::fs::read(Path::new(&ours).join("policy.json")).unwrap();
    let mut args = train_args(&ours, "1");
    args.push("--resume".into());
    run_json(&args.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(
        std::fs::read(Path::new(&ours).join("policy.json")).unwrap(),
        policy
    );
}

/// A resume with another environment config or another optimizer setting is refused,
/// naming what changed (before, another config gave a V̂ that matched neither run and
/// a changed --step or --cmaes-population was silently ignored).
#[test]
fn resume_refuses_another_env_config_or_optimizer_setting_naming_it() {
    let dir = Scratch::new("identity");
    let out = dir.join("run");
    let config = dir.write("c.json", r#"{"torque_noise_std": 0.2}"#);
    let args = train_args(&out, "1");
    run_json(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let resume_with = |extra: &[&str]| {
        let mut args = train_args(&out, "1");
        args.pop(); // --json
        args.push("--resume".into());
        args.extend(extra.iter().map(|s| s.to_string()));
        run(&args.iter().map(String::as_str).collect::<Vec<_>>())
    };
    assert_user_error(
        resume_with(&["--env-config", &config]),
        "belongs to another run: task.env_config {\"torque_noise_std\":0.2} (checkpoint: null)",
    );
    assert_user_error(
        resume_with(&["--step", "0.5"]),
        "settings.step 0.5 (checkpoint: null)",
    );
    assert_user_error(
        resume_with(&["--cmaes-population", "12"]),
        "settings.cmaes_population 12 (checkpoint: null)",
    );
}
