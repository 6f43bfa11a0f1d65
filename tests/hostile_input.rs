//! Hostile input (issue "Faults and hostile input"): sizes that would exhaust memory,
//! misspelt keys, outputs that close or fill up, flags that overflow, a worker killed
//! while it starts, a temporary directory that does not exist. Each gets one line and
//! an exit status of 1 or 2, or is survived; none panics.

use std::io::Read;

use crate::common::{
    Scratch, assert_no_farm_leftovers, assert_user_error, children_of, finish, number, pegasus,
    run, run_json,
};

const CARTPOLE: &str = r#"{"kind": "linear", "input_dim": 4, "output_dim": 1, "weights": [[0.0, 0.5, 10.0, 1.0]], "bias": [0.0]}"#;

#[test]
fn sizes_that_do_not_fit_in_memory_are_refused_up_front() {
    let dir = Scratch::new("sizes");
    let policy = dir.write("p.json", CARTPOLE);
    let out = dir.join("run");
    let huge = "18446744073709551615";
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec![
                "bench",
                "--scenarios",
                "64",
                "--horizon",
                "20",
                "--repeats",
                "1",
                "--round-trips",
                "10",
                "--farm-workers",
                "1",
                "--candidates",
                huge,
            ],
            "needs more than 2⁶⁴ bytes",
        ),
        (
            vec!["bench", "--scenarios", huge],
            "scenarios (2⁵³) a run can index",
        ),
        (
            vec![
                "eval",
                "--env",
                "cartpole",
                "--policy",
                &policy,
                "--scenarios",
                huge,
                "--seed",
                "1",
            ],
            "scenarios (2⁵³) a run can index",
        ),
        (
            vec![
                "landscape",
                "--env",
                "lqg",
                "--scenarios",
                "5",
                "--seed",
                "1",
                "--points",
                huge,
                "--svg",
                &out,
            ],
            "--points",
        ),
        (
            vec![
                "train",
                "--env",
                "cartpole",
                "--scenarios",
                "4",
                "--seed",
                "1",
                "--out",
                &out,
                "--heldout-scenarios",
                huge,
            ],
            "--heldout-scenarios",
        ),
        (
            vec![
                "train",
                "--env",
                "cartpole",
                "--scenarios",
                huge,
                "--seed",
                "1",
                "--out",
                &out,
            ],
            "--scenarios",
        ),
        (
            vec![
                "train",
                "--env",
                "cartpole",
                "--optimizer",
                "cmaes",
                "--cmaes-population",
                "1000000000000",
                "--scenarios",
                "4",
                "--seed",
                "1",
                "--out",
                &out,
            ],
            "--cmaes-population must lie in 2..=100000",
        ),
    ];
    for (args, needle) in cases {
        let output = run(&args);
        assert_eq!(
            output.status.code(),
            Some(1),
            "{args:?}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
        assert_user_error(output, needle);
    }
    // The refused training wrote nothing that a later run would take for its own.
    assert!(!std::path::Path::new(&out).join("policy.json").exists());
}

#[test]
fn misspelt_keys_and_configs_that_are_not_objects_are_named() {
    let dir = Scratch::new("keys");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 3, "output_dim": 1, "weights": [[-1.3, 0.4, -0.7]], "bais": [0.05]}"#,
    );
    let eval = |policy: &str, extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--env",
            "pendulum",
            "--policy",
            policy,
            "--scenarios",
            "4",
            "--seed",
            "1",
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    assert_user_error(eval(&policy, &[]), "unknown field `bais`");
    let good = dir.write(
        "good.json",
        r#"{"kind": "linear", "input_dim": 3, "output_dim": 1, "weights": [[-1.3, 0.4, -0.7]], "bias": [0.05]}"#,
    );
    let config = dir.write("c.json", "[1, 2]");
    assert_user_error(
        eval(&good, &["--env-config", &config]),
        "it must be a JSON object of named fields, not [1,2]",
    );
}

#[test]
fn closed_and_full_outputs_end_quietly_or_with_one_line() {
    let dir = Scratch::new("outputs");
    let policy = dir.write("p.json", CARTPOLE);
    // A reader that stops reading: exit 0, no panic.
    for args in [
        vec![
            "eval",
            "--env",
            "cartpole",
            "--policy",
            policy.as_str(),
            "--scenarios",
            "3000",
            "--seed",
            "1",
            "--payoffs",
            "--json",
        ],
        vec!["envs"],
    ] {
        let mut child = crate::common::spawn(&args);
        let mut head = [0u8; 10];
        child.stdout.take().unwrap().read_exact(&mut head).unwrap();
        let output = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert!(
            output.status.code() == Some(0),
            "{args:?}: {:?} {stderr}",
            output.status
        );
    }
    // A full disk for stdout: one line, exit 1.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let output = pegasus().args(["envs"]).stdout(full).output().unwrap();
    assert_eq!(output.status.code(), Some(1));
    assert_user_error(output, "No space left on device");
    // A full stderr does not stop a training run.
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = dir.join("run");
    let output = pegasus()
        .args([
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "4",
            "--seed",
            "1",
            "--budget",
            "40",
            "--heldout-scenarios",
            "4",
            "--out",
            &out,
            "--progress",
        ])
        .stderr(full)
        .output()
        .unwrap();
    assert!(output.status.success());
    assert!(std::path::Path::new(&out).join("policy.json").exists());
}

#[test]
fn flags_that_would_overflow_are_refused() {
    let dir = Scratch::new("overflow");
    let policy = dir.write("p.json", CARTPOLE);
    let eval = |extra: &[&str]| {
        let mut args = vec![
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &policy,
            "--scenarios",
            "4",
            "--seed",
            "1",
            "--backend",
            "farm",
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    assert_user_error(
        eval(&["--stall-timeout", "1e20"]),
        "--stall-timeout must lie in 0.2..=86400 seconds, not 100000000000000000000",
    );
    assert_user_error(
        eval(&["--spin-us", "18446744073709551615"]),
        "--spin-us must be at most",
    );
    assert_user_error(
        eval(&["--noise-memory", "18446744073709551615"]),
        "--noise-memory is too large",
    );
}

#[test]
fn a_worker_killed_while_it_starts_is_replaced() {
    let dir = Scratch::new("startup-kill");
    let policy = dir.write("p.json", CARTPOLE);
    let args = |backend: &str| {
        [
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &policy,
            "--scenarios",
            "200",
            "--seed",
            "2",
            "--backend",
            backend,
            "--workers",
            "2",
            "--json",
        ]
        .map(String::from)
    };
    let reference = run_json(&args("inproc").each_ref().map(String::as_str));
    let child = crate::common::spawn(args("farm"));
    let coordinator = child.id();
    // Kill the first worker as soon as it exists, before it can be ready.
    let mut killed = false;
    for _ in 0..2000 {
        if let Some(&worker) = children_of(coordinator).first() {
            unsafe { libc::kill(worker as i32, libc::SIGKILL) };
            killed = true;
            break;
        }
        std::thread::sleep(std::time::Duration::from_micros(200));
    }
    assert!(killed, "no worker appeared");
    let output = finish(child, 60);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let farm: serde_json::Value = serde_json::from_slice(&output.stdout).unwrap();
    assert_eq!(
        number(&farm, "objective").to_bits(),
        number(&reference, "objective").to_bits()
    );
    assert_no_farm_leftovers(coordinator);
}

#[test]
fn a_temporary_directory_that_does_not_exist_is_named_not_created() {
    let dir = Scratch::new("tmpdir");
    let policy = dir.write("p.json", CARTPOLE);
    let missing = dir.join("nonexistent/x");
    let output = pegasus()
        .args([
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &policy,
            "--scenarios",
            "4",
            "--seed",
            "1",
            "--backend",
            "farm",
        ])
        .env("TMPDIR", &missing)
        .output()
        .unwrap();
    assert_user_error(
        output,
        &format!("the temporary directory {missing} (TMPDIR) does not exist"),
    );
    assert!(!std::path::Path::new(&dir.join("nonexistent")).exists());
}

#[test]
fn resuming_a_finished_run_changes_nothing() {
    let dir = Scratch::new("finished");
    let out = dir.join("run");
    let args = [
        "train",
        "--env",
        "pendulum",
        "--optimizer",
        "cmaes",
        "--scenarios",
        "6",
        "--seed",
        "1",
        "--horizon",
        "40",
        "--budget",
        "61",
        "--heldout-scenarios",
        "4",
        "--out",
        &out,
        "--json",
    ];
    let first = run_json(&args);
    let files = |name: &str| std::fs::read(format!("{out}/{name}")).unwrap();
    let (history, checkpoint, policy, csv) = (
        files("history.jsonl"),
        files("checkpoint.bin"),
        files("policy.json"),
        files("history.csv"),
    );
    // history.csv is the history row for line, under the first line's keys.
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&history)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let table = String::from_utf8(csv.clone()).unwrap();
    let mut rows = table.lines();
    let header: Vec<&str> = rows.next().unwrap().split(',').collect();
    assert_eq!(
        header,
        [
            "batch_best",
            "best",
            "evaluations",
            "heldout",
            "iteration",
            "note",
            "seconds"
        ]
    );
    let rows: Vec<&str> = rows.collect();
    assert_eq!(rows.len(), lines.len());
    for (row, line) in rows.iter().zip(&lines) {
        let evaluations = row.split(',').nth(2).unwrap();
        assert_eq!(evaluations, line["evaluations"].to_string(), "{row}");
    }
    let mut resume = args.to_vec();
    resume.push("--resume");
    for _ in 0..2 {
        let again = run_json(&resume);
        assert_eq!(again["evaluations"], first["evaluations"]);
        assert_eq!(
            number(&again, "objective").to_bits(),
            number(&first, "objective").to_bits()
        );
        assert_eq!(files("history.jsonl"), history);
        assert_eq!(files("history.csv"), csv);
        assert_eq!(files("checkpoint.bin"), checkpoint);
        assert_eq!(files("policy.json"), policy);
    }
}

/// A small tmpfs mounted for one test, unmounted when dropped.
struct Tmpfs(String);

impl Tmpfs {
    fn mount(path: &str, size: &str) -> Tmpfs {
        std::fs::create_dir_all(path).unwrap();
        let status = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs", path])
            .status()
            .expect("run mount");
        assert!(
            status.success(),
            "this test mounts a tmpfs, which needs root"
        );
        Tmpfs(path.to_string())
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_stops_the_run_at_once_naming_the_file_and_resume_finishes_it() {
    if unsafe { libc::geteuid() } != 0 {
        // CI runs as root; elsewhere this one test cannot mount its small disk.
        eprintln!("a_full_disk_stops_the_run…: skipped, mounting a tmpfs needs root");
        return;
    }
    let dir = Scratch::new("full-disk");
    let args = |out: &str| {
        [
            "train",
            "--env",
            "pendulum",
            "--optimizer",
            "cmaes",
            "--scenarios",
            "20",
            "--seed",
            "3",
            "--horizon",
            "50",
            "--budget",
            "3000",
            "--heldout-scenarios",
            "10",
            "--out",
            out,
            "--json",
        ]
        .map(String::from)
    };
    let whole = dir.join("whole");
    run_json(&args(&whole).each_ref().map(String::as_str));

    let disk = Tmpfs::mount(&dir.join("disk"), "256k");
    let out = format!("{}/run", disk.0);
    // Leave about 24 KiB free: the run fills it after some 40 batches.
    let filler = format!("{}/filler", disk.0);
    std::fs::write(&filler, vec![0u8; 232 * 1024]).unwrap();
    let output = run(&args(&out).each_ref().map(String::as_str));
    assert_eq!(output.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert_user_error(output, "No space left on device");
    assert!(
        stderr.contains(&format!("cannot write {out}/")),
        "names the file: {stderr}"
    );
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.ends_with(".partial")), "{names:?}");
    assert!(
        names.contains(&"best_policy.json".to_string()),
        "the best policy so far survives: {names:?}"
    );

    std::fs::remove_file(&filler).unwrap();
    let mut resume = args(&out).to_vec();
    resume.push("--resume".into());
    let resumed = run_json(&resume.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(
        std::fs::read(format!("{out}/policy.json")).unwrap(),
        std::fs::read(format!("{whole}/policy.json")).unwrap()
    );
    // History and checkpoint agree: one well-formed line per batch, no repeats.
    let history = std::fs::read_to_string(format!("{out}/history.jsonl")).unwrap();
    let iterations: Vec<u64> = history
        .lines()
        .map(|l| {
            serde_json::from_str::<serde_json::Value>(l).expect("a whole line")["iteration"]
                .as_u64()
                .unwrap()
        })
        .collect();
    assert!(
        iterations.windows(2).all(|w| w[1] == w[0] + 1),
        "{iterations:?}"
    );
    assert_eq!(
        iterations.len() as u64,
        resumed["iterations"].as_u64().unwrap()
    );
}

/// Across the command line, a hostile invocation ends with 1 (bad input) or 2 (bad
/// usage), never 101 (a panic) or 134 (an abort).
#[test]
fn hostile_invocations_exit_with_1_or_2() {
    let dir = Scratch::new("exits");
    let big = dir.write("big.json", r#"{"A": [[1e308, 0], [0, 1]]}"#);
    let empty = dir.write("empty.json", "");
    let binary = dir.write("binary.json", "\u{0}\u{1}\u{2}");
    let out = dir.join("run");
    let run2 = dir.join("run2");
    std::fs::create_dir_all(&run2).unwrap();
    std::fs::write(format!("{run2}/checkpoint.bin"), "PGSCKPT\u{0}garbage").unwrap();
    let cases: Vec<Vec<&str>> = vec![
        vec!["lqg-optimum", "--env-config", &big],
        vec!["lqg-optimum", "--env-config", &empty],
        vec![
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &binary,
            "--scenarios",
            "3",
            "--seed",
            "1",
        ],
        vec![
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &empty,
            "--scenarios",
            "0",
            "--seed",
            "1",
        ],
        vec![
            "train",
            "--env",
            "lqg",
            "--env-config",
            &big,
            "--scenarios",
            "3",
            "--seed",
            "1",
            "--out",
            &out,
        ],
        vec![
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "3",
            "--seed",
            "1",
            "--out",
            &run2,
            "--resume",
        ],
        vec![
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "3",
            "--seed",
            "-1",
            "--out",
            &out,
        ],
        vec![
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "3",
            "--seed",
            "1",
            "--out",
            &out,
            "--step",
            "-1",
        ],
        vec![
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "3",
            "--seed",
            "1",
            "--out",
            &out,
            "--optimizer",
            "ars",
            "--ars-top",
            "9",
        ],
        vec![
            "compare",
            "--env",
            "cartpole",
            "--scenarios",
            "50",
            "--seed",
            "1",
            "--rollouts",
            "10",
        ],
        vec![
            "landscape",
            "--env",
            "cartpole",
            "--scenarios",
            "3",
            "--seed",
            "1",
            "--span",
            "inf",
            "--svg",
            &out,
        ],
        vec!["sim", "step", "--env", "bicycle", "--env-config", &binary],
        vec!["bench", "--env", "nope"],
    ];
    for args in cases {
        let output = run(&args);
        let code = output.status.code();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(
            matches!(code, Some(1) | Some(2)),
            "{args:?} exited {code:?}: {stderr}"
        );
        assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        assert!(!stderr.contains("internal error"), "{args:?}: {stderr}");
    }
}

/// Odd cases, one after another: an SVG path that is a symbolic link, `--overwrite`
/// with a bad setting, a horizon beyond memory, a policy as a bare array, no command.
#[test]
fn links_bad_overwrites_huge_horizons_and_bare_arrays_each_get_their_error() {
    let dir = Scratch::new("review");
    // --svg writes through a link instead of replacing it.
    let target = dir.write("target.svg", "");
    let link = dir.join("link.svg");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let output = run(&[
        "landscape",
        "--env",
        "lqg",
        "--scenarios",
        "3",
        "--seed",
        "1",
        "--horizon",
        "20",
        "--points",
        "3",
        "--svg",
        &link,
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    assert!(std::fs::read_to_string(&target).unwrap().contains("<svg"));

    // --overwrite with a bad setting keeps the old run.
    let out = dir.join("run");
    let train = |extra: &[&str]| {
        let mut args = vec![
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "4",
            "--seed",
            "1",
            "--budget",
            "40",
            "--heldout-scenarios",
            "4",
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    assert!(train(&[]).status.success());
    let policy = std::fs::read(format!("{out}/policy.json")).unwrap();
    assert_user_error(
        train(&["--overwrite", "--step", "inf"]),
        "--step must be a positive number, not inf",
    );
    assert_eq!(std::fs::read(format!("{out}/policy.json")).unwrap(), policy);

    // A horizon beyond memory is refused up front.
    let gain = dir.write(
        "gain.json",
        r#"{"kind": "linear", "input_dim": 2, "output_dim": 1, "weights": [[-1, -1]]}"#,
    );
    assert_user_error(
        run(&[
            "eval",
            "--env",
            "lqg",
            "--policy",
            &gain,
            "--scenarios",
            "3",
            "--seed",
            "1",
            "--horizon",
            "18446744073709551615",
        ]),
        "--horizon 18446744073709551615",
    );
    // A policy file as a positional array is refused.
    let array = dir.write(
        "array.json",
        r#"["linear", 2, 1, [[-1, -1]], null, null, null]"#,
    );
    assert_user_error(
        run(&[
            "eval",
            "--env",
            "lqg",
            "--policy",
            &array,
            "--scenarios",
            "3",
            "--seed",
            "1",
        ]),
        "must be a JSON object of the policy's fields",
    );
    // No command, a negative seed, too few rollouts for compare.
    assert_user_error(run(&[]), "pegasus needs a command: envs, sim, eval");
    assert_user_error(run(&["sim"]), "pegasus sim needs a command: step");
    assert_user_error(
        run(&[
            "train",
            "--env",
            "cartpole",
            "--scenarios",
            "3",
            "--seed",
            "-1",
            "--out",
            &out,
        ]),
        "invalid value '-1' for '--seed <S>'",
    );
    assert_user_error(
        run(&[
            "compare",
            "--env",
            "lqg",
            "--scenarios",
            "5",
            "--seed",
            "1",
            "--horizon",
            "20",
            "--rollouts",
            "10",
        ]),
        "--rollouts 10 is too few for one batch of fd",
    );
    // States no episode reaches are refused by sim step.
    let mut state = vec![0.0; 22];
    state[12] = 1.0;
    state[21] = -1.0;
    let line = serde_json::json!({"state": state, "action": [0, 0, 0, 0]}).to_string();
    assert_user_error(
        crate::common::run_with_input(&["sim", "step", "--env", "helicopter-hover"], &line),
        "the steps flown (state 21) is -1, not a whole number in 0..6000",
    );
    let line = r#"{"state": [0, 0, 0.5, 0, 0, 0, 6.2, 0], "action": [0, 0]}"#;
    assert_user_error(
        crate::common::run_with_input(&["sim", "step", "--env", "bicycle"], line),
        "the heading ψ (state 6) is 6.2, not in (−π, π]",
    );
}
