//! `train --config FILE`: a TOML file of train's flags, flags beside it winning, and
//! the `config.toml` a run writes, which runs it again bit for bit.

use crate::common::{Scratch, assert_user_error, number, run, run_json};

const RUN: &str = r#"
env = "pendulum"
scenarios = 8
seed = 3
optimizer = "nelder-mead"
budget = 60
horizon = 50
json = true
"#;

#[test]
fn a_config_run_and_its_rerun_from_config_toml_write_the_same_policy() {
    let dir = Scratch::new("config-rerun");
    let config = dir.write("run.toml", RUN);
    let (first, again) = (dir.join("first"), dir.join("again"));
    let summary = run_json(&["train", "--config", &config, "--out", &first]);
    assert_eq!(summary["optimizer"], "nelder-mead");
    let resolved = format!("{first}/config.toml");
    // How the run showed itself (json, progress) is not written: the re-run asks again.
    let rerun = run_json(&["train", "--config", &resolved, "--out", &again, "--json"]);
    let read = |path: String| std::fs::read(path).expect("a run file");
    assert_eq!(
        read(format!("{first}/policy.json")),
        read(format!("{again}/policy.json"))
    );
    assert_eq!(read(resolved), read(format!("{again}/config.toml")));
    assert_eq!(
        number(&summary, "objective").to_bits(),
        number(&rerun, "objective").to_bits()
    );

    // A flag beside the file wins over the file.
    let other = dir.join("other");
    let seed4 = run_json(&["train", "--config", &config, "--seed", "4", "--out", &other]);
    assert_eq!(seed4["seed"], 4);
}

#[test]
fn unknown_keys_and_malformed_files_are_named_in_one_line() {
    let dir = Scratch::new("config-errors");
    let out = dir.join("run");
    let unknown = dir.write("unknown.toml", "scenarioz = 8\n");
    assert_user_error(
        run(&["train", "--config", &unknown, "--out", &out]),
        "unknown.toml: unknown key `scenarioz`",
    );
    let malformed = dir.write("malformed.toml", "env = \"pendulum\"\nscenarios = \n");
    assert_user_error(
        run(&["train", "--config", &malformed, "--out", &out]),
        "malformed.toml is not TOML (line 2)",
    );
    let table = dir.write("table.toml", "[env]\nid = \"pendulum\"\n");
    assert_user_error(
        run(&["train", "--config", &table, "--out", &out]),
        "`env` must be a string, a number, a boolean or a list",
    );
    let missing = dir.join("missing.toml");
    assert_user_error(
        run(&["train", "--config", &missing, "--out", &out]),
        "cannot read --config",
    );
    assert!(
        !std::path::Path::new(&out).exists(),
        "a refused run wrote nothing"
    );
}
