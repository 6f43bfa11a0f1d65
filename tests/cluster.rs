//! Three hosts in network namespaces (`scripts/cluster`), each with its own hostname,
//! joined by veths to a bridge: OpenMPI starts the ranks on them through its own
//! launcher (an rsh agent that enters the host's namespace) and they talk over TCP on
//! the hosts' interfaces only. The objective and a trained policy over the hosts are
//! the in-process bits. A host killed mid-run, or one whose link goes down, ends the
//! job within the stall timeout + 30 s; a frozen host is named by host and rank
//! within the stall timeout (mpirun then waits for it until it answers again), and so
//! is a host cut off; after each, the run resumed on the two others ends with the
//! uninterrupted policy.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crate::common::{Scratch, eventually, finish, run_json};
use crate::mpi_faults::TRAIN;

/// Three namespaced hosts, `NAME-h1` to `NAME-h3`, removed on drop (every process on
/// them killed first), so a failing test leaves nothing behind.
pub(crate) struct Cluster {
    name: String,
}

fn script() -> String {
    format!("{}/scripts/cluster", env!("CARGO_MANIFEST_DIR"))
}

impl Cluster {
    pub(crate) fn up() -> Cluster {
        assert!(
            unsafe { libc::geteuid() } == 0,
            "the cluster tests make network namespaces: run them as root (CI does)"
        );
        static NEXT: AtomicUsize = AtomicUsize::new(0);
        let name = format!(
            "pc{}x{}",
            std::process::id() % 100_000,
            NEXT.fetch_add(1, Ordering::SeqCst)
        );
        let status = Command::new(script())
            .args(["up", &name])
            .status()
            .expect("scripts/cluster");
        let cluster = Cluster { name };
        assert!(status.success(), "scripts/cluster up {}", cluster.name);
        cluster
    }

    /// The name its hosts' namespaces start with.
    pub(crate) fn name(&self) -> &str {
        &self.name
    }

    fn host(&self, host: &str) -> String {
        format!("{}-{host}", self.name)
    }

    /// `mpirun` from the switch, with ranks on `hosts` (round robin), over TCP only.
    fn mpirun(&self, np: usize, hosts: &str) -> Command {
        let mut command = Command::new(script());
        command
            .args(["mpirun", &self.name, "-np", &np.to_string()])
            .env("CLUSTER_HOSTS", hosts)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        command
    }

    /// `pegasus ARGS` under [`Cluster::mpirun`], each rank with [`RANKS`].
    fn pegasus(&self, np: usize, hosts: &str, args: &[&str]) -> Command {
        let mut command = self.mpirun(np, hosts);
        command
            .arg(env!("CARGO_BIN_EXE_pegasus"))
            .args(args)
            .args(RANKS);
        command
    }

    /// Sets `host`'s link `up` or `down`.
    fn link(&self, host: &str, state: &str) {
        let status = Command::new(script())
            .args(["link", &self.name, host, state])
            .status()
            .expect("scripts/cluster link");
        assert!(
            status.success(),
            "scripts/cluster link {} {host} {state}",
            self.name
        );
    }

    /// The pids of every process on `host` now.
    fn pids_on(&self, host: &str) -> Vec<u32> {
        let output = Command::new("ip")
            .args(["netns", "pids", &self.host(host)])
            .output()
            .expect("ip netns pids");
        String::from_utf8_lossy(&output.stdout)
            .split_whitespace()
            .filter_map(|pid| pid.parse().ok())
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(script()).args(["down", &self.name]).status();
    }
}

/// Every pid seen on the hosts while a job runs, polled until `stop`.
fn watch_pids(cluster: &Cluster, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<u32>> {
    let hosts: Vec<String> = ["h1", "h2", "h3"].map(|h| cluster.host(h)).to_vec();
    std::thread::spawn(move || {
        let mut seen = BTreeSet::new();
        while !stop.load(Ordering::SeqCst) {
            for host in &hosts {
                let output = Command::new("ip").args(["netns", "pids", host]).output();
                if let Ok(output) = output {
                    let text = String::from_utf8_lossy(&output.stdout).into_owned();
                    seen.extend(
                        text.split_whitespace()
                            .filter_map(|p| p.parse::<u32>().ok()),
                    );
                }
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        seen.into_iter().collect()
    })
}

/// Runs `command` to its end (at most `seconds`), and checks that nothing it started
/// is left: no process on any host, no farm's shared memory of any of them.
fn run_clean(cluster: &Cluster, mut command: Command, seconds: u64) -> Output {
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = watch_pids(cluster, stop.clone());
    let output = finish(command.spawn().expect("mpirun"), seconds);
    stop.store(true, Ordering::SeqCst);
    let pids = watcher.join().expect("pid watcher");
    assert_nothing_left(cluster, &pids);
    output
}

/// Asserts that no process is left on any host and that none of `pids` left a
/// farm's shared memory.
fn assert_nothing_left(cluster: &Cluster, pids: &[u32]) {
    assert!(
        eventually(10.0, || ["h1", "h2", "h3"]
            .iter()
            .all(|h| cluster.pids_on(h).is_empty())),
        "processes left on the hosts: {:?}",
        ["h1", "h2", "h3"].map(|h| cluster.pids_on(h))
    );
    let left = || crate::mpi_faults::shared_memory_of(pids);
    assert!(
        eventually(10.0, || left().is_empty()),
        "left in /dev/shm: {:?}",
        left()
    );
}

const SHORT_POLICY: &str = r#"{"kind":"linear","input_dim":4,"output_dim":1,"weights":[[0.02,-0.1,0.2,0.05]],"bias":[0.0],"env":"cartpole"}"#;

#[test]
fn the_objective_over_three_hosts_is_the_in_process_bits() {
    let dir = Scratch::new("cluster-eval");
    let policy = dir.join("short.json");
    std::fs::write(&policy, SHORT_POLICY).expect("policy");
    let eval = [
        "eval",
        "--env",
        "cartpole",
        "--policy",
        &policy,
        "--scenarios",
        "30001",
        "--seed",
        "7",
        "--json",
    ];
    let expected = run_json(&eval);
    let cluster = Cluster::up();
    for np in [3, 6] {
        let command = cluster.pegasus(np, "h1 h2 h3", &eval);
        let output = run_clean(&cluster, command, 120);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(output.status.success(), "np {np}: {stderr}");
        let got: serde_json::Value = serde_json::from_slice(&output.stdout).expect("json");
        assert_eq!(
            got["objective"].as_f64().map(f64::to_bits),
            expected["objective"].as_f64().map(f64::to_bits),
            "np {np} over three hosts: {got}"
        );
        assert_eq!(got["workers"], 2 * np, "np {np}: every rank's farm");
    }
}

fn policy(dir: &str) -> Vec<u8> {
    std::fs::read(Path::new(dir).join("policy.json")).expect("policy")
}

fn history_lines(out: &str) -> usize {
    std::fs::read_to_string(Path::new(out).join("history.jsonl")).map_or(0, |t| t.lines().count())
}

/// What a test does to host h3 mid-training.
#[derive(Clone, Copy, PartialEq)]
enum Fault {
    /// Every process of the host SIGKILLed.
    Killed,
    /// Every process of the host SIGSTOPped.
    Frozen,
    /// The host's link set down.
    LinkDown,
}

/// Trains over the three hosts until a few batches are checkpointed, does `fault` to
/// host h3, and checks what the job says and how it ends, and that nothing of the
/// survivors is left; then resumes on h1 and h2 alone, which must end with the
/// uninterrupted policy and sweep what the lost host left.
fn lose_host_three(name: &str, fault: Fault) {
    let dir = Scratch::new(name);
    let (reference, out) = (dir.join("reference"), dir.join("run"));
    run_json(&[&TRAIN[..], &["--out", &reference]].concat());
    let cluster = Cluster::up();
    let mut command = cluster.pegasus(3, "h1 h2 h3", &[&TRAIN[..], &["--out", &out]].concat());
    let stop = Arc::new(AtomicBool::new(false));
    let watcher = watch_pids(&cluster, stop.clone());
    let job = command.spawn().expect("mpirun");
    assert!(
        eventually(60.0, || history_lines(&out) >= 3),
        "training did not start"
    );
    let victims = cluster.pids_on("h3");
    let signal_all = |signal: i32| {
        for pid in &victims {
            unsafe { libc::kill(*pid as i32, signal) };
        }
    };
    match fault {
        Fault::Killed => signal_all(libc::SIGKILL),
        Fault::Frozen => signal_all(libc::SIGSTOP),
        Fault::LinkDown => cluster.link("h3", "down"),
    }
    let harmed = Instant::now();
    // The stall timeout (2 s) and 30 s for mpirun to end the job.
    let (mut job, ended) = wait_for(job, Duration::from_secs(32));
    let took = harmed.elapsed();
    match fault {
        Fault::Killed => assert!(ended, "the job took {took:?} and more to end"),
        // mpirun waits for the frozen host's daemon: what its user does is end it.
        Fault::Frozen => {
            signal_all(libc::SIGKILL);
            signal_all(libc::SIGCONT);
        }
        // With the link still down: the hosts' TCP gives up on the lost one
        // (scripts/cluster's tuning), so mpirun's teardown ends.
        Fault::LinkDown => {
            assert!(
                ended,
                "the job took {took:?} and more to end, the link down"
            );
            cluster.link("h3", "up");
        }
    }
    let _ = job.kill();
    let output = job.wait_with_output().expect("mpirun's output");
    stop.store(true, Ordering::SeqCst);
    let pids = watcher.join().expect("pid watcher");
    let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
    assert!(!output.status.success(), "{stderr}");
    // A killed host goes before rank 0's stall timeout: mpirun ends the job as soon as
    // it loses the host's daemon, and only OpenMPI's banners, which vary from run to
    // run, name the host.
    if fault != Fault::Killed {
        let needle = format!("rank 2 on {} was silent for 2s", cluster.host("h3"));
        assert!(stderr.contains(&needle), "`{needle}` not in: {stderr}");
    }
    // A killed host's farm could not clean up after itself: on a real cluster its
    // /dev/shm is its own, and the next run there sweeps it, as the resume below
    // does here, where the hosts share one.
    let survivors: Vec<u32> = pids
        .iter()
        .copied()
        .filter(|p| fault == Fault::LinkDown || !victims.contains(p))
        .collect();
    assert_nothing_left(&cluster, &survivors);
    assert!(history_lines(&out) < history_lines(&reference));

    let resume = cluster.pegasus(
        2,
        "h1 h2",
        &[&TRAIN[..], &["--out", &out, "--resume"]].concat(),
    );
    let resumed = run_clean(&cluster, resume, 180);
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    assert_nothing_left(&cluster, &pids);
    assert_eq!(policy(&out), policy(&reference), "the resumed policy");
}

/// Each rank with a farm of two workers, and a short stall timeout.
const RANKS: [&str; 8] = [
    "--backend",
    "mpi",
    "--local",
    "farm",
    "--workers",
    "2",
    "--stall-timeout",
    "2",
];

#[test]
fn a_host_killed_mid_training_ends_the_job_and_resume_on_the_others_gives_the_same_policy() {
    lose_host_three("cluster-host-killed", Fault::Killed);
}

#[test]
fn a_frozen_host_is_named_by_host_and_rank() {
    lose_host_three("cluster-host-frozen", Fault::Frozen);
}

#[test]
fn a_host_whose_link_goes_down_is_named_and_the_job_ends_with_the_link_still_down() {
    lose_host_three("cluster-link-down", Fault::LinkDown);
}

/// Waits up to `limit` for `child` to end; returns it and whether it ended.
fn wait_for(mut child: std::process::Child, limit: Duration) -> (std::process::Child, bool) {
    let ended = eventually(limit.as_secs_f64(), || {
        child.try_wait().ok().flatten().is_some()
    });
    (child, ended)
}

#[test]
fn training_over_three_hosts_gives_the_in_process_policy() {
    let dir = Scratch::new("cluster-train");
    let (reference, out) = (dir.join("reference"), dir.join("run"));
    run_json(&[&TRAIN[..], &["--out", &reference]].concat());
    let cluster = Cluster::up();
    let command = cluster.pegasus(3, "h1 h2 h3", &[&TRAIN[..], &["--out", &out]].concat());
    let output = run_clean(&cluster, command, 180);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(
        policy(&out),
        policy(&reference),
        "the policy trained over three hosts"
    );
}
