//! Signals to the coordinator: SIGINT and SIGTERM stop a run cleanly (checkpoint kept,
//! workers stopped, shared memory removed, exit 130 or 143) and `--resume` finishes it
//! as if nothing happened; Ctrl-Z and `fg` change nothing.

use crate::common::{
    Scratch, assert_no_farm_leftovers, children_of, eventually, finish, number, run_json,
};

fn training_args(out: &str) -> Vec<String> {
    [
        "train",
        "--env",
        "pendulum",
        "--optimizer",
        "cmaes",
        "--scenarios",
        "600",
        "--seed",
        "9",
        "--budget",
        "400",
        "--heldout-scenarios",
        "20",
        "--backend",
        "farm",
        "--workers",
        "2",
        "--out",
        out,
        "--json",
    ]
    .map(String::from)
    .to_vec()
}

fn stops_cleanly_on(signal: i32, exit_code: i32, name: &str) {
    let dir = Scratch::new(name);
    let whole = dir.join("whole");
    let reference = run_json(
        &training_args(&whole)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
    );

    let out = dir.join("signalled");
    // The run stops itself after its second batch: the signal arrives mid-run by
    // construction, delivered when it continues.
    let child = crate::common::pegasus()
        .args(training_args(&out))
        .env("PEGASUS_TEST_STOP_AFTER_BATCH", "2")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn pegasus");
    let coordinator = child.id();
    assert!(
        eventually(60.0, || crate::common::is_stopped(coordinator)),
        "training did not reach its second batch"
    );
    let workers = children_of(coordinator);
    unsafe {
        libc::kill(coordinator as i32, signal);
        libc::kill(coordinator as i32, libc::SIGCONT);
    }
    let output = finish(child, 30);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(exit_code), "{stderr}");
    let said = crate::common::said_besides_progress(&stderr);
    assert_eq!(said.len(), 1, "{stderr}");
    assert!(said[0].contains(&format!("stopped by {name}")), "{stderr}");
    assert!(
        !std::path::Path::new(&format!("{out}/policy.json")).exists(),
        "it wrote the policy of a run it did not finish"
    );
    assert!(
        workers.iter().all(|w| !crate::common::is_running(*w)),
        "workers outlived the run"
    );
    assert_no_farm_leftovers(coordinator);

    let mut resume = training_args(&out);
    resume.push("--resume".into());
    let resumed = run_json(&resume.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(
        number(&resumed, "objective").to_bits(),
        number(&reference, "objective").to_bits()
    );
    assert_eq!(
        std::fs::read(format!("{out}/policy.json")).unwrap(),
        std::fs::read(format!("{whole}/policy.json")).unwrap()
    );
}

#[test]
fn sigint_stops_a_farm_run_cleanly_and_resume_finishes_it() {
    stops_cleanly_on(libc::SIGINT, 130, "SIGINT");
}

#[test]
fn sigterm_stops_a_farm_run_cleanly_and_resume_finishes_it() {
    stops_cleanly_on(libc::SIGTERM, 143, "SIGTERM");
}

#[test]
fn ctrl_z_and_fg_of_the_coordinator_change_nothing() {
    let dir = Scratch::new("ctrl-z");
    let policy = dir.write(
        "p.json",
        r#"{"kind": "linear", "input_dim": 4, "output_dim": 1, "weights": [[0.0, 0.5, 10.0, 1.0]], "bias": [0.0]}"#,
    );
    let args = |backend: &str| {
        [
            "eval",
            "--env",
            "cartpole",
            "--policy",
            &policy,
            "--scenarios",
            "30000",
            "--seed",
            "7",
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
    let coordinator = child.id() as i32;
    assert!(eventually(30.0, || children_of(coordinator as u32).len() == 2));
    for _ in 0..5 {
        std::thread::sleep(std::time::Duration::from_millis(60));
        unsafe { libc::kill(coordinator, libc::SIGSTOP) };
        std::thread::sleep(std::time::Duration::from_millis(40));
        unsafe { libc::kill(coordinator, libc::SIGCONT) };
    }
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
    assert_no_farm_leftovers(coordinator as u32);
}
