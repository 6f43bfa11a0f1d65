//! A run's private iceoryx2 namespace, and the cleanup of runs that crashed.
//!
//! Each farm run gets its own prefix for shared-memory names (`pgf<pid>x<n>_`) and its
//! own root directory for iceoryx2's other files (`<tmp>/pegasus-farm/pgf<pid>x<n>/`),
//! so parallel runs and parallel tests never see each other. Both carry the
//! coordinator's pid: when a run starts, the namespaces of runs whose coordinator no
//! longer exists are removed. The coordinator's namespace removes itself on drop,
//! including the `…global_mgmt` file iceoryx2 leaves behind.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};

use iceoryx2::prelude::{Config, FileName, Path as IoxPath, SemanticString};

use crate::error::FarmError;

/// Where POSIX shared memory appears on Linux.
const SHM_DIR: &str = "/dev/shm";
/// The start of every run's prefix.
const TAG: &str = "pgf";

/// A run's namespace; the coordinator owns it, workers join it.
#[derive(Debug)]
pub struct RunSpace {
    prefix: String,
    root: PathBuf,
    owner: bool,
}

fn runs_dir() -> PathBuf {
    std::env::temp_dir().join("pegasus-farm")
}

impl RunSpace {
    /// A fresh namespace for a new run, after removing those of dead coordinators.
    pub fn create() -> Result<RunSpace, FarmError> {
        static SEQUENCE: AtomicU32 = AtomicU32::new(0);
        remove_stale_runs();
        let pid = std::process::id();
        let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
        let name = format!("{TAG}{pid}x{n}");
        let temp = std::env::temp_dir();
        if !temp.is_dir() {
            // Never create the temporary directory itself (TMPDIR=/nonexistent/x).
            return Err(FarmError::NoTempDir {
                path: temp.display().to_string(),
            });
        }
        let root = runs_dir().join(&name);
        std::fs::create_dir_all(&root).map_err(|source| FarmError::Files {
            action: "cannot create",
            path: root.display().to_string(),
            source,
        })?;
        Ok(RunSpace {
            prefix: format!("{name}_"),
            root,
            owner: true,
        })
    }

    /// The namespace a coordinator created (worker side).
    pub fn join(prefix: &str, root: &Path) -> RunSpace {
        RunSpace {
            prefix: prefix.to_string(),
            root: root.to_path_buf(),
            owner: false,
        }
    }

    /// The shared-memory prefix.
    pub fn prefix(&self) -> &str {
        &self.prefix
    }

    /// The root directory.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// An iceoryx2 configuration confined to this namespace. Built in code, so no
    /// configuration file is looked up (and no warning printed about its absence).
    pub fn config(&self) -> Result<Config, FarmError> {
        let mut config = Config::default();
        config.global.prefix = FileName::new(self.prefix.as_bytes())
            .map_err(|e| FarmError::ipc(format!("use the prefix {}", self.prefix), e))?;
        let mut root = self.root.display().to_string();
        if !root.ends_with('/') {
            root.push('/');
        }
        let root_path = IoxPath::new(root.as_bytes())
            .map_err(|e| FarmError::ipc(format!("use the root path {root}"), e))?;
        config.global.set_root_path(&root_path);
        Ok(config)
    }
}

impl RunSpace {
    /// Removes the namespace now (the coordinator's, once its workers are gone).
    pub fn remove(&mut self) {
        if self.owner {
            remove_namespace(&self.prefix, &self.root);
            self.owner = false;
        }
    }
}

impl Drop for RunSpace {
    fn drop(&mut self) {
        if self.owner {
            remove_namespace(&self.prefix, &self.root);
        }
    }
}

/// Removes the shared memory and the root directory of one namespace.
pub(crate) fn remove_namespace(prefix: &str, root: &Path) {
    if let Ok(entries) = std::fs::read_dir(SHM_DIR) {
        for entry in entries.flatten() {
            if entry.file_name().to_string_lossy().starts_with(prefix) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    let _ = std::fs::remove_dir_all(root);
}

/// The coordinator pid in a namespace name `pgf<pid>x<n>…`.
fn owner_pid(name: &str) -> Option<i32> {
    let rest = name.strip_prefix(TAG)?;
    rest[..rest.find('x')?].parse().ok()
}

/// Whether `pid` is a live process: a zombie is not (where no init reaps orphans, as
/// in some containers, a killed coordinator stays one and would keep its run forever).
fn process_exists(pid: i32) -> bool {
    // Signal 0 checks for existence; EPERM means it exists under another user.
    let result = unsafe { libc::kill(pid, 0) };
    let exists = result == 0 || std::io::Error::last_os_error().raw_os_error() == Some(libc::EPERM);
    exists && !is_zombie(pid)
}

/// Whether `/proc` says `pid` has exited and waits to be reaped (state `Z`).
fn is_zombie(pid: i32) -> bool {
    let Ok(stat) = std::fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // The state follows the command name, which is in parentheses and may hold any.
    stat.rsplit_once(')')
        .is_some_and(|(_, rest)| rest.trim_start().starts_with('Z'))
}

/// Removes every namespace whose coordinator process is gone.
fn remove_stale_runs() {
    let is_stale = |name: &str| owner_pid(name).is_some_and(|pid| !process_exists(pid));
    if let Ok(entries) = std::fs::read_dir(runs_dir()) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if is_stale(&name) {
                remove_namespace(&format!("{name}_"), &entry.path());
            }
        }
    }
    // Shared memory of a run whose directory is already gone.
    if let Ok(entries) = std::fs::read_dir(SHM_DIR) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if is_stale(&name) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_carry_the_owner_pid() {
        assert_eq!(owner_pid("pgf1234x0_requests"), Some(1234));
        assert_eq!(owner_pid("pgf77x12"), Some(77));
        assert_eq!(owner_pid("iox2_something"), None);
        assert_eq!(owner_pid("pgfx1"), None);
    }

    #[test]
    fn a_namespace_removes_itself_and_stale_ones_are_found() {
        let space = RunSpace::create().unwrap();
        assert!(space.root().is_dir());
        assert!(
            space
                .prefix()
                .starts_with(&format!("pgf{}x", std::process::id()))
        );
        let shm = Path::new(SHM_DIR).join(format!("{}test_global_mgmt", space.prefix()));
        std::fs::write(&shm, b"x").unwrap();
        let root = space.root().to_path_buf();
        drop(space);
        assert!(!root.exists());
        assert!(!shm.exists());

        // A namespace of a pid that cannot exist (above the kernel's pid limit).
        let stale_root = runs_dir().join("pgf999999999x0");
        std::fs::create_dir_all(&stale_root).unwrap();
        let stale_shm = Path::new(SHM_DIR).join("pgf999999999x0_data");
        std::fs::write(&stale_shm, b"x").unwrap();
        drop(RunSpace::create().unwrap());
        assert!(!stale_root.exists() && !stale_shm.exists());
    }

    #[test]
    fn a_zombie_is_not_a_live_owner() {
        assert!(process_exists(std::process::id() as i32));
        // A child that has exited and is not yet reaped.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let pid = child.id() as i32;
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        while !is_zombie(pid) && std::time::Instant::now() < deadline {
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert!(is_zombie(pid), "the child did not exit");
        assert!(!process_exists(pid));
        child.wait().unwrap();
    }
}
