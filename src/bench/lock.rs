//! One run per folder: `bench.lock` in the run folder names the process (pid and host) that
//! writes there. A second run into the folder is refused; a lock whose process is gone (same
//! host, no such pid) was left by a killed run and is taken over.

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::error::BenchError;

/// The lock file of a run folder.
pub const LOCK_FILE: &str = "bench.lock";

/// The contents of `bench.lock`: who holds the folder.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LockOwner {
    /// The process id of the run.
    pub pid: u32,
    /// The host it runs on.
    pub host: String,
}

impl std::fmt::Display for LockOwner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {} on host {}", self.pid, self.host)
    }
}

/// This machine's host name (`/proc/sys/kernel/hostname`, else `hostname`, else `HOSTNAME`;
/// `localhost` when none says).
pub fn host_name() -> String {
    let from_proc = std::fs::read_to_string("/proc/sys/kernel/hostname").ok();
    let from_cmd = || {
        std::process::Command::new("hostname")
            .stderr(std::process::Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).to_string())
    };
    from_proc
        .or_else(from_cmd)
        .or_else(|| std::env::var("HOSTNAME").ok())
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

/// Whether a process with this id runs on this machine (`/proc/<pid>` where there is a
/// `/proc`, else `kill -0`).
fn process_alive(pid: u32) -> bool {
    if Path::new("/proc/self").exists() {
        return Path::new(&format!("/proc/{pid}")).exists();
    }
    std::process::Command::new("kill")
        .args(["-0", &pid.to_string()])
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A held run folder: the lock file is removed when this is dropped.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
    owner: LockOwner,
}

impl RunLock {
    /// Takes the folder `dir` (which must exist) for this process: creates `bench.lock`, or
    /// takes over one whose process is gone. Another live run, or a lock of another host
    /// (whose process cannot be checked from here), is [`BenchError::Locked`].
    pub fn acquire(dir: &Path) -> Result<RunLock, BenchError> {
        let path = dir.join(LOCK_FILE);
        let owner = LockOwner {
            pid: std::process::id(),
            host: host_name(),
        };
        let text = serde_json::to_string(&owner).map_err(|e| BenchError::Setup(e.to_string()))?;
        // Two tries: the second after removing a lock left by a killed run.
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    let lock = RunLock { path, owner };
                    writeln!(f, "{text}")
                        .and_then(|_| f.sync_all())
                        .map_err(|e| BenchError::io(&lock.path, e))?;
                    return Ok(lock);
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let other = read_owner(&path)?;
                    if other.host != owner.host || process_alive(other.pid) {
                        return Err(BenchError::Locked {
                            path,
                            owner: other.to_string(),
                        });
                    }
                    // The run that held it was killed: its lock is stale.
                    match std::fs::remove_file(&path) {
                        Ok(()) => {}
                        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                        Err(e) => return Err(BenchError::io(&path, e)),
                    }
                }
                Err(e) => return Err(BenchError::io(&path, e)),
            }
        }
        let other = read_owner(&path)?;
        Err(BenchError::Locked {
            path,
            owner: other.to_string(),
        })
    }

    /// Who holds the lock (this process).
    pub fn owner(&self) -> &LockOwner {
        &self.owner
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        release_lock(&self.path, &self.owner);
    }
}

/// Removes the lock at `path` if `owner` holds it (a lock taken over by another run is
/// left alone).
fn release_lock(path: &Path, owner: &LockOwner) {
    if read_owner(path).is_ok_and(|o| &o == owner) {
        let _ = std::fs::remove_file(path);
    }
}

/// Removes `dir/bench.lock` if this process holds it: for a signal handler that exits
/// without running destructors.
pub fn release_run_lock(dir: &Path) {
    let owner = LockOwner {
        pid: std::process::id(),
        host: host_name(),
    };
    release_lock(&dir.join(LOCK_FILE), &owner);
}

fn read_owner(path: &Path) -> Result<LockOwner, BenchError> {
    let text = std::fs::read_to_string(path).map_err(|e| BenchError::io(path, e))?;
    serde_json::from_str(text.trim()).map_err(|e| BenchError::Malformed {
        path: path.to_path_buf(),
        line: 1,
        message: format!(
            "{e}: expected {{\"pid\": N, \"host\": \"NAME\"}}, the lock of a handme bench run \
             (remove the file if no run writes into this folder)"
        ),
    })
}
