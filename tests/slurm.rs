//! A real Slurm (`scripts/slurm`): a slurmctld and slurmd's on this machine. The batch
//! script of docs/mpi.md, submitted with `sbatch --wait` and scaled on sbatch's command
//! line as the page shows, trains to the in-process policy, bit for bit, and leaves no
//! process or shared memory behind: on one node (this machine), and on three (the
//! namespaced hosts of `scripts/cluster`, a slurmd on each), one rank per node.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::cluster::Cluster;
use crate::common::{Scratch, finish, run_json};
use crate::mpi_faults::{TRAIN, assert_gone};

/// A slurmctld and slurmd's of their own, stopped (and their jobs cancelled) on drop,
/// so a failing test leaves nothing behind.
struct Slurm {
    name: String,
}

fn script() -> String {
    format!("{}/scripts/slurm", env!("CARGO_MANIFEST_DIR"))
}

impl Slurm {
    /// On this machine, or on `cluster`'s hosts.
    fn up(cluster: Option<&Cluster>) -> Slurm {
        assert!(
            unsafe { libc::geteuid() } == 0,
            "the Slurm tests start slurmctld and slurmd: run them as root (CI does)"
        );
        assert!(
            Path::new("/usr/sbin/slurmctld").exists(),
            "the Slurm tests need slurm-wlm (scripts/test installs it)"
        );
        let name = format!("ps{}{}", std::process::id(), cluster.map_or("", |_| "c"));
        let mut up = Command::new(script());
        up.args(["up", &name]);
        if let Some(cluster) = cluster {
            up.arg(cluster.name());
        }
        let status = up.status().expect("scripts/slurm");
        let slurm = Slurm { name };
        assert!(status.success(), "scripts/slurm up {}", slurm.name);
        slurm
    }

    /// `sbatch` where this Slurm's controller is reached, `pegasus` on its PATH.
    fn sbatch(&self) -> Command {
        let bin = Path::new(env!("CARGO_BIN_EXE_pegasus"))
            .parent()
            .expect("the binary's directory");
        let path = format!(
            "{}:{}",
            bin.display(),
            std::env::var("PATH").unwrap_or_default()
        );
        let mut command = Command::new(script());
        command
            .args(["run", &self.name, "sbatch"])
            .env("PATH", path)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        command
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        let _ = Command::new(script()).args(["down", &self.name]).status();
    }
}

/// The page whose batch script and `sbatch` lines these tests run.
fn page() -> String {
    std::fs::read_to_string(format!("{}/docs/mpi.md", env!("CARGO_MANIFEST_DIR")))
        .expect("docs/mpi.md")
}

/// The batch script on the page: the fenced block that starts with `#!/bin/bash`.
fn documented_script(page: &str) -> String {
    let start = page
        .find("```sh\n#!/bin/bash\n")
        .expect("docs/mpi.md has a batch script")
        + "```sh\n".len();
    let length = page[start..].find("```").expect("the script's block ends");
    page[start..start + length].to_string()
}

/// The processes of `slurm`'s jobs (every process a job starts has its configuration
/// and a job id in its environment), each with its network namespace, polled until
/// `stop`.
fn watch_jobs(
    slurm: &str,
    stop: Arc<AtomicBool>,
) -> std::thread::JoinHandle<BTreeMap<u32, String>> {
    let ours = format!("SLURM_CONF=/tmp/pegasus-slurm-{slurm}/slurm.conf");
    std::thread::spawn(move || {
        let mut seen = BTreeMap::new();
        while !stop.load(Ordering::SeqCst) {
            for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
                let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
                    continue;
                };
                let Ok(environ) = std::fs::read(format!("/proc/{pid}/environ")) else {
                    continue;
                };
                let vars: Vec<&[u8]> = environ.split(|b| *b == 0).collect();
                let has = |text: &str| vars.iter().any(|v| v.starts_with(text.as_bytes()));
                let exe = std::fs::read_link(format!("/proc/{pid}/exe")).unwrap_or_default();
                if has("SLURM_JOB_ID=") && has(&ours) && exe.ends_with("pegasus") {
                    let net = std::fs::read_link(format!("/proc/{pid}/ns/net"));
                    let net = net.map_or(String::new(), |n| n.display().to_string());
                    seen.entry(pid).or_insert(net);
                }
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        seen
    })
}

/// Sets its flag when dropped: the watcher stops even when a test fails before it.
struct StopOnDrop(Arc<AtomicBool>);

impl Drop for StopOnDrop {
    fn drop(&mut self) {
        self.0.store(true, Ordering::SeqCst);
    }
}

/// Submits the page's script, scaled by `scale`, as the page shows it, and checks that
/// it trains to the in-process policy with `workers` farm workers in all and leaves
/// nothing behind. Returns the network namespaces its pegasus processes ran in.
fn train_by_the_page(slurm: &Slurm, scale: &[&str], workers: u64) -> Vec<String> {
    let page = page();
    let dir = Scratch::new(&format!("slurm-{}", slurm.name));
    let reference = dir.join("reference");
    let expected = run_json(&[&TRAIN[..], &["--out", &reference]].concat());
    let script = dir.write("train.sh", &documented_script(&page));
    let train = &TRAIN[1..];
    let shown = [
        &["sbatch", "--wait"][..],
        scale,
        &["train.sh"],
        train,
        &["--out", "run"],
    ]
    .concat()
    .join(" ");
    assert!(page.contains(&shown), "docs/mpi.md does not show `{shown}`");

    let mut sbatch = slurm.sbatch();
    sbatch
        .args([
            "--wait", "--quiet", "--output", "job.out", "--error", "job.err",
        ])
        .args(scale)
        .arg(&script)
        .args(train)
        .args(["--out", "run"])
        .current_dir(dir.join(""));
    let stop = StopOnDrop(Arc::new(AtomicBool::new(false)));
    let watcher = watch_jobs(&slurm.name, stop.0.clone());
    let output = finish(sbatch.spawn().expect("sbatch"), 300);
    drop(stop);
    let seen = watcher.join().expect("job watcher");
    let job_out = std::fs::read_to_string(dir.join("job.out")).unwrap_or_default();
    let job_err = std::fs::read_to_string(dir.join("job.err")).unwrap_or_default();
    assert!(
        output.status.success(),
        "sbatch: {}; the job's stderr: {job_err}",
        String::from_utf8_lossy(&output.stderr)
    );

    let summary: serde_json::Value = serde_json::from_str(&job_out).expect("the job's summary");
    assert_eq!(
        summary["objective"].as_f64().map(f64::to_bits),
        expected["objective"].as_f64().map(f64::to_bits),
        "{summary}"
    );
    assert_eq!(summary["backend"], "mpi", "{summary}");
    assert_eq!(summary["workers"], workers, "every rank's farm: {summary}");
    let policy = |d: &str| std::fs::read(Path::new(d).join("policy.json")).expect("policy");
    assert_eq!(policy(&dir.join("run")), policy(&reference), "the policy");

    let pids: Vec<u32> = seen.keys().copied().collect();
    assert!(pids.len() >= 2, "the job's ranks were not seen: {pids:?}");
    assert_gone(&pids, 10.0, "the job's processes");
    let mut namespaces: Vec<String> = seen.into_values().collect();
    namespaces.sort();
    namespaces.dedup();
    namespaces
}

#[test]
fn the_documented_batch_script_trains_the_in_process_policy_on_a_node_of_a_real_slurm() {
    let slurm = Slurm::up(None);
    // Two ranks of one worker each on this node of two cores.
    train_by_the_page(
        &slurm,
        &["--nodes=1", "--ntasks-per-node=2", "--cpus-per-task=1"],
        2,
    );
}

#[test]
fn the_documented_batch_script_runs_one_rank_per_node_on_three_namespaced_nodes() {
    let cluster = Cluster::up();
    let slurm = Slurm::up(Some(&cluster));
    let namespaces = train_by_the_page(
        &slurm,
        &["--nodes=3", "--ntasks-per-node=1", "--cpus-per-task=2"],
        6,
    );
    assert_eq!(
        namespaces.len(),
        3,
        "the ranks and farms ran on three hosts: {namespaces:?}"
    );
}
