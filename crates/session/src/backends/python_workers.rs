//! `gym:ID` environments: the Python side that steps them. The session asks the
//! interpreter of `--python` for an environment's interface once, when it builds the
//! task spec, and a farm starts `python -m pegasus.gym worker` in place of
//! `pegasus worker`.

use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use pegasus_core::ForeignSpaces;

use crate::process::error::SessionError;

/// The Python package's directory in this repository: put on the workers'
/// `PYTHONPATH`, so that an interpreter with gymnasium and iceoryx2 needs no install
/// of `pegasus.gym` itself.
const PACKAGE_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../python");

/// The interpreter when neither `--python` nor `PEGASUS_PYTHON` names one.
pub const DEFAULT_PYTHON: &str = "python3";

/// The command line of a Python farm worker: program, arguments before the run's
/// address, and the environment it needs.
pub fn worker_command(python: &Path) -> (PathBuf, Vec<OsString>, Vec<(OsString, OsString)>) {
    let args = ["-m", "pegasus.gym", "worker"].map(OsString::from).to_vec();
    (python.to_path_buf(), args, python_env())
}

/// `PYTHONPATH` with the package's directory first (where it exists).
fn python_env() -> Vec<(OsString, OsString)> {
    let dir = Path::new(PACKAGE_DIR);
    if !dir.join("pegasus/gym").is_dir() {
        return Vec::new();
    }
    let mut path = OsString::from(dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf()));
    if let Some(old) = std::env::var_os("PYTHONPATH").filter(|old| !old.is_empty()) {
        path.push(":");
        path.push(old);
    }
    vec![("PYTHONPATH".into(), path)]
}

/// The interface of gymnasium environment `id` (`gym:` stripped) made with the
/// keyword arguments `config`, as the interpreter `python` describes it.
pub fn describe(
    python: &Path,
    id: &str,
    config: Option<&serde_json::Value>,
) -> Result<ForeignSpaces, SessionError> {
    let gym_id = id.strip_prefix(pegasus_core::GYM_PREFIX).unwrap_or(id);
    let fail = |problem: String| SessionError::Python {
        python: python.to_path_buf(),
        problem,
    };
    let mut command = Command::new(python);
    command
        .args(["-m", "pegasus.gym", "describe", "--env", gym_id])
        .envs(python_env())
        .stdin(Stdio::null());
    if let Some(config) = config {
        command.args(["--env-config-json", &config.to_string()]);
    }
    let output = command.output().map_err(|e| {
        fail(format!(
            "cannot be run ({e}); name an interpreter with --python"
        ))
    })?;
    if !output.status.success() {
        let stderr = String::from_utf8_lossy(&output.stderr);
        let last = stderr.lines().rev().find(|l| !l.trim().is_empty());
        return Err(fail(format!(
            "cannot make {id}: {}",
            last.unwrap_or("it exited without saying why").trim()
        )));
    }
    // The last line: an environment may print a banner of its own on import.
    let stdout = String::from_utf8_lossy(&output.stdout);
    let line = stdout
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    let spaces: ForeignSpaces = serde_json::from_str(line).map_err(|e| {
        fail(format!(
            "described {id} in a form pegasus cannot read ({e})"
        ))
    })?;
    if let Some(problem) = spaces.problem() {
        return Err(fail(format!(
            "described {id}, which pegasus cannot drive: {problem}"
        )));
    }
    Ok(spaces)
}
