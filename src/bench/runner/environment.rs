//! Where and how a run ran: the environment and [`RunInfo`] its summary records (never
//! compared between runs).

use super::config::Shard;
use super::suite::Manifest;
use crate::bench::error::BenchError;
use crate::bench::metrics::RunInfo;

/// The [`RunInfo`] of a run: its configuration is the unsharded manifest (so shards and
/// one whole run summarise alike).
pub(super) fn run_info(
    out: String,
    wall_s: f64,
    environment: serde_json::Value,
    manifest: &Manifest,
) -> Result<RunInfo, BenchError> {
    Ok(RunInfo {
        out,
        wall_s,
        environment,
        config: serde_json::to_value(manifest.unsharded())
            .map_err(|e| BenchError::Setup(e.to_string()))?,
        retriever: manifest.retriever.clone(),
        grasper: manifest.grasper.clone(),
        seed: manifest.seed,
    })
}

/// The first `model name` line of `/proc/cpuinfo` (empty elsewhere).
fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_default()
}

/// The commit of the source tree handme was built from (`git rev-parse HEAD` in the crate
/// folder; `unknown` without git), with `-dirty` when it has uncommitted changes.
fn git_commit() -> String {
    let dir = env!("CARGO_MANIFEST_DIR");
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(dir)
            .stderr(std::process::Stdio::null())
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    match run(&["rev-parse", "HEAD"]) {
        Some(c) if !c.is_empty() => {
            let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
                .is_some_and(|s| !s.is_empty());
            if dirty { format!("{c}-dirty") } else { c }
        }
        _ => "unknown".into(),
    }
}

/// Where and how a run ran (not compared between runs).
pub(super) fn environment(
    adapter: &str,
    jobs: usize,
    shard: Option<Shard>,
    ran: usize,
    policy_restarts: usize,
) -> serde_json::Value {
    serde_json::json!({
        "handme_version": env!("CARGO_PKG_VERSION"),
        "git_commit": git_commit(),
        "adapter": adapter,
        "cpu": cpu_model(),
        "cpu_threads": std::thread::available_parallelism().map_or(1, |n| n.get()),
        "jobs": jobs,
        "os": std::env::consts::OS,
        "arch": std::env::consts::ARCH,
        "profile": if cfg!(debug_assertions) { "debug" } else { "release" },
        "shard": shard.map(|s| s.to_string()),
        "episodes_this_call": ran,
        "policy_restarts": policy_restarts,
    })
}
