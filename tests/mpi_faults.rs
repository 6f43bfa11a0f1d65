//! A rank lost mid-training: killed (mpirun ends the job) or hung (rank 0 finds it
//! silent). Either way the job ends with an error that names the rank, leaves no
//! process or shared memory behind, and `train --resume` with another rank count
//! finishes with the policy of a run that was never interrupted, bit for bit.

use std::path::Path;

use crate::common::{Scratch, eventually, finish, is_running, mpirun};

/// A short training run, shared with the cluster's tests.
pub(crate) const TRAIN: [&str; 10] = [
    "train",
    "--env",
    "pendulum",
    "--scenarios",
    "1500",
    "--seed",
    "2",
    "--budget",
    "200",
    "--json",
];

/// The pids of the ranks of the job that `mpirun` (pid `launcher`) runs, by rank.
fn ranks_of(launcher: u32) -> Vec<(u32, usize)> {
    crate::common::children_of(launcher)
        .into_iter()
        .filter_map(|pid| {
            let environ = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
            let rank = environ.split(|b| *b == 0).find_map(|var| {
                let text = std::str::from_utf8(var).ok()?;
                text.strip_prefix("OMPI_COMM_WORLD_RANK=")?.parse().ok()
            })?;
            Some((pid, rank))
        })
        .collect()
}

fn history_lines(out: &Path) -> usize {
    std::fs::read_to_string(out.join("history.jsonl")).map_or(0, |t| t.lines().count())
}

/// Names in /dev/shm that the farms of these ranks made (OpenMPI's own segments are
/// OpenMPI's to remove).
pub(crate) fn shared_memory_of(pids: &[u32]) -> Vec<String> {
    std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| {
            pids.iter()
                .any(|pid| name.starts_with(&format!("pgf{pid}x")))
        })
        .collect()
}

/// Asserts that `pids` end within `seconds` and that their farms' files go within 10 s;
/// `whose` says whose they are in the message.
pub(crate) fn assert_gone(pids: &[u32], seconds: f64, whose: &str) {
    assert!(
        eventually(seconds, || pids.iter().all(|&p| !is_running(p))),
        "{whose} left running: {pids:?}"
    );
    assert!(
        eventually(10.0, || shared_memory_of(pids).is_empty()),
        "left in /dev/shm by {whose}: {:?}",
        shared_memory_of(pids).first()
    );
}

/// Trains under `mpirun -np np` until a few batches are checkpointed, does `harm`
/// to rank 1, and checks how the job ends; then resumes under `mpirun -np 3`.
fn lose_rank_one(name: &str, np: usize, extra: &[&str], harm: i32, needle: &str) {
    let dir = Scratch::new(name);
    let reference = dir.join("reference");
    let out = dir.join("run");
    let expected = crate::common::run_json(&[&TRAIN[..], &["--out", &reference]].concat());

    let mut command = mpirun(np, false);
    command
        .arg(env!("CARGO_BIN_EXE_pegasus"))
        .args(TRAIN)
        .args(["--out", &out, "--backend", "mpi"])
        .args(extra);
    let job = command.spawn().expect("mpirun");
    let launcher = job.id();
    assert!(
        eventually(60.0, || history_lines(Path::new(&out)) >= 3),
        "training did not start"
    );
    let ranks = ranks_of(launcher);
    let (victim, _) = *ranks.iter().find(|(_, r)| *r == 1).expect("rank 1");
    let pids: Vec<u32> = ranks.iter().map(|(pid, _)| *pid).collect();
    unsafe { libc::kill(victim as i32, harm) };
    let output = finish(job, 30);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success(), "{stderr}");
    assert!(stderr.contains(needle), "`{needle}` not in: {stderr}");
    assert_gone(&pids, 5.0, &format!("ranks {ranks:?} (killed {victim})"));
    assert!(history_lines(Path::new(&out)) < history_lines(Path::new(&reference)));

    let mut resume = mpirun(3, true);
    resume.arg(env!("CARGO_BIN_EXE_pegasus")).args(TRAIN).args([
        "--out",
        &out,
        "--backend",
        "mpi",
        "--resume",
    ]);
    let resumed = finish(resume.spawn().expect("mpirun"), 120);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    let policy = |dir: &str| std::fs::read(Path::new(dir).join("policy.json")).expect("policy");
    assert_eq!(policy(&out), policy(&reference), "the resumed policy");
    let summary: serde_json::Value = serde_json::from_slice(&resumed.stdout).expect("summary");
    assert_eq!(
        summary["objective"].as_f64().map(f64::to_bits),
        expected["objective"].as_f64().map(f64::to_bits)
    );
}

#[test]
fn a_killed_rank_ends_the_job_and_resume_gives_the_same_policy() {
    // The rank's local farm is left without its coordinator: its workers clean up.
    // Ranks 0 and 2, which mpirun ends with SIGTERM and a SIGKILL a second later,
    // remove their farms' files in that second.
    lose_rank_one(
        "killed-rank",
        3,
        &["--local", "farm", "--workers", "1"],
        libc::SIGKILL,
        // mpirun names it; rank 0 adds it to its own line when a batch waited for it.
        "rank 1",
    );
}

#[test]
fn a_hung_rank_is_found_within_the_stall_timeout() {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").expect("hostname");
    lose_rank_one(
        "hung-rank",
        2,
        &["--stall-timeout", "1"],
        libc::SIGSTOP,
        &format!("rank 1 on {} was silent for 1s", host.trim()),
    );
}
