//! Helpers: run the binary, scratch directories, JSON output.

pub mod pseudo_terminal;

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The `pegasus` binary under test.
pub fn pegasus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pegasus"))
}

/// Starts `pegasus args…` with its stdout and stderr piped, for a test that signals
/// it or its workers while it runs.
pub fn spawn<S: AsRef<std::ffi::OsStr>>(args: impl IntoIterator<Item = S>) -> std::process::Child {
    pegasus()
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn pegasus")
}

/// Runs `pegasus args…` with `stdin` and returns its output.
pub fn run_with_input(args: &[&str], stdin: &str) -> Output {
    let mut child = pegasus()
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn pegasus");
    let mut input = child.stdin.take().expect("stdin");
    let text = stdin.to_string();
    let writer = std::thread::spawn(move || {
        let _ = input.write_all(text.as_bytes());
    });
    let output = child.wait_with_output().expect("wait for pegasus");
    writer.join().expect("stdin writer");
    output
}

/// Runs `pegasus args…` and returns its output.
pub fn run(args: &[&str]) -> Output {
    pegasus().args(args).output().expect("run pegasus")
}

/// Runs `pegasus args…`, asserts success and parses stdout as one JSON object.
pub fn run_json(args: &[&str]) -> serde_json::Value {
    let output = run(args);
    assert!(
        output.status.success(),
        "pegasus {args:?} failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is one JSON object")
}

/// Runs `pegasus` with the flags of `words` (split at spaces) and then `extra`,
/// asserts success and parses stdout as one JSON object.
pub fn run_json_words(words: &str, extra: &[&str]) -> serde_json::Value {
    let args: Vec<&str> = words
        .split_whitespace()
        .chain(extra.iter().copied())
        .collect();
    run_json(&args)
}

/// `found`, or a skip: a missing tool is allowed unless the environment variable
/// `required` is set (scripts/test sets it), where it fails the test.
pub fn or_skip<T>(found: Option<T>, required: &str, what: &str) -> Option<T> {
    if found.is_none() {
        assert!(
            std::env::var_os(required).is_none(),
            "{required} is set and there is no {what}"
        );
        eprintln!("skipped: no {what} (scripts/test installs it)");
    }
    found
}

/// Asserts a failed run whose stderr is a single line containing `needle`, after the
/// progress lines of the batches it ran, if any.
pub fn assert_user_error(output: Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success(),
        "expected failure, stderr: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "a panic: {stderr}");
    let said = said_besides_progress(&stderr);
    assert_eq!(said.len(), 1, "one line: {stderr}");
    assert!(said[0].contains(needle), "`{needle}` not in: {stderr}");
}

/// The lines of `stderr` that are not progress lines (`batch …`, reinforce's
/// `update …`), which a run off a terminal prints as it goes.
pub fn said_besides_progress(stderr: &str) -> Vec<&str> {
    (stderr.lines())
        .filter(|line| !line.starts_with("batch ") && !line.starts_with("update "))
        .collect()
}

/// A number of a JSON object as f64 (exact: serde_json parses with float_roundtrip).
pub fn number(value: &serde_json::Value, key: &str) -> f64 {
    value[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {value}"))
}

/// A directory removed when dropped, unique per test and process.
pub struct Scratch(PathBuf);

impl Scratch {
    pub fn new(name: &str) -> Scratch {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir =
            std::env::temp_dir().join(format!("pegasus-test-{}-{n}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        Scratch(dir)
    }

    pub fn join(&self, name: &str) -> String {
        self.0.join(name).to_string_lossy().into_owned()
    }

    /// Writes `contents` to `name` in the directory and returns its path.
    pub fn write(&self, name: &str, contents: &str) -> String {
        let path = self.join(name);
        std::fs::write(&path, contents).expect("write scratch file");
        path
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The recorded fixture file `name` under tests/fixtures.
pub fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Whether `pid` is a live process (a zombie counts as gone).
pub fn is_running(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // The state follows the parenthesised command name.
        Ok(stat) => stat
            .rsplit_once(')')
            .is_some_and(|(_, rest)| !rest.trim_start().starts_with(['Z', 'X'])),
        Err(_) => false,
    }
}

/// Whether `pid` is stopped (SIGSTOP), as a test hook leaves a process.
pub fn is_stopped(pid: u32) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|stat| {
        stat.rsplit_once(')')
            .is_some_and(|(_, rest)| rest.trim_start().starts_with('T'))
    })
}

/// Pids of the live processes whose parent is `parent`.
pub fn children_of(parent: u32) -> Vec<u32> {
    let mut children = Vec::new();
    for entry in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = entry.file_name().to_string_lossy().parse::<u32>() else {
            continue;
        };
        let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
            continue;
        };
        let fields: Vec<&str> = stat
            .rsplit_once(')')
            .map_or(vec![], |(_, r)| r.split_whitespace().collect());
        if fields.get(1).and_then(|p| p.parse::<u32>().ok()) == Some(parent) && is_running(pid) {
            children.push(pid);
        }
    }
    children
}

/// Waits for `child` to exit, killing it after `seconds`; returns its output.
pub fn finish(mut child: std::process::Child, seconds: u64) -> Output {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(seconds);
    while child.try_wait().expect("poll child").is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            let output = child.wait_with_output().expect("wait");
            panic!(
                "pegasus did not finish within {seconds} s; stderr: {}",
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().expect("collect output")
}

/// Polls `condition` every 10 ms for up to `seconds`.
pub fn eventually(seconds: f64, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs_f64(seconds);
    loop {
        if condition() {
            return true;
        }
        if std::time::Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Names in `dir` that start with `tag`.
fn names_starting_with(dir: &Path, tag: &str) -> Vec<String> {
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with(tag))
        .collect()
}

/// Asserts that nothing of the farm run of coordinator `pid` is left: no shared
/// memory, no run directory.
pub fn assert_no_farm_leftovers(pid: u32) {
    let tag = format!("pgf{pid}x");
    let shm = names_starting_with(Path::new("/dev/shm"), &tag);
    assert!(shm.is_empty(), "left in /dev/shm: {shm:?}");
    let dirs = names_starting_with(&std::env::temp_dir().join("pegasus-farm"), &tag);
    assert!(dirs.is_empty(), "run directories left: {dirs:?}");
}

/// `mpirun -np ranks` as the tests run it: as root, oversubscribed (more ranks than
/// cores), and through TCP alone when `tcp` (the path between hosts).
#[cfg(feature = "mpi")]
pub fn mpirun(ranks: usize, tcp: bool) -> Command {
    let mut command = Command::new("mpirun");
    command
        .args([
            "--allow-run-as-root",
            "--oversubscribe",
            "-np",
            &ranks.to_string(),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    if tcp {
        command.args(["--mca", "btl", "self,tcp"]);
    }
    command
}
