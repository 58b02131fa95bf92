//! The run folder: taking it for one run ([`RunLock`]), clearing an earlier run there or,
//! for `--resume`, checking its manifest and keeping its complete records.

use std::path::Path;

use super::config::BenchConfig;
use super::results::read_results;
use super::suite::Manifest;
use super::{MANIFEST_FILE, POLICY_LOG_FILE, RESULTS_FILE, WALL_FILE};
use crate::bench::error::BenchError;
use crate::bench::lock::{LOCK_FILE, RunLock};
use crate::bench::record::EpisodeRecord;

/// Creates the run folder if need be and takes it for this run ([`RunLock`]): one run per
/// folder.
pub(super) fn lock_out(out: &Path) -> Result<RunLock, BenchError> {
    if out.exists() && !out.is_dir() {
        return Err(BenchError::InvalidArgument {
            field: "--out".into(),
            value: out.display().to_string(),
            expected: "a folder (this is a file)".into(),
        });
    }
    std::fs::create_dir_all(out).map_err(|e| BenchError::io(out, e))?;
    RunLock::acquire(out)
}

/// Prepares the run folder (locked by this run): a new run clears an earlier handme run
/// there (never a folder that is not one); a resumed run checks that its manifest matches
/// and keeps its complete records. Returns the records kept.
pub(super) fn prepare_out(
    cfg: &BenchConfig,
    manifest: &Manifest,
) -> Result<Vec<EpisodeRecord>, BenchError> {
    let out = &cfg.out;
    let results = out.join(RESULTS_FILE);
    let man = out.join(MANIFEST_FILE);
    if cfg.resume && man.exists() {
        let old = Manifest::load(out)?;
        if &old != manifest {
            let a = serde_json::to_value(&old).unwrap_or_default();
            let b = serde_json::to_value(manifest).unwrap_or_default();
            let mut diff = Vec::new();
            if let (Some(a), Some(b)) = (a.as_object(), b.as_object()) {
                for (k, v) in a {
                    if b.get(k) != Some(v) {
                        diff.push(format!("{k}: {v} in the folder, {} now", b[k]));
                    }
                }
            }
            return Err(BenchError::InvalidArgument {
                field: "--resume".into(),
                value: out.display().to_string(),
                expected: format!(
                    "the same settings as the interrupted run; they differ in {}",
                    diff.join("; ")
                ),
            });
        }
        if !results.exists() {
            return Ok(Vec::new());
        }
        let (records, good_len) = read_results(&results)?;
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&results)
            .map_err(|e| BenchError::io(&results, e))?;
        f.set_len(good_len)
            .map_err(|e| BenchError::io(&results, e))?;
        return Ok(records);
    }
    if out.is_dir() {
        let has_files = std::fs::read_dir(out)
            .map_err(|e| BenchError::io(out, e))?
            .any(|e| e.is_ok_and(|e| e.file_name() != LOCK_FILE));
        if has_files && !man.exists() {
            return Err(BenchError::InvalidArgument {
                field: "--out".into(),
                value: out.display().to_string(),
                expected: "an empty folder, a new one or an earlier handme run folder (this one \
                           has other files; nothing was changed)"
                    .into(),
            });
        }
        for f in [
            RESULTS_FILE,
            MANIFEST_FILE,
            "summary.json",
            "summary.md",
            "report.html",
            POLICY_LOG_FILE,
            WALL_FILE,
        ] {
            let p = out.join(f);
            if p.exists() {
                std::fs::remove_file(&p).map_err(|e| BenchError::io(&p, e))?;
            }
        }
        let eps = out.join("episodes");
        if eps.exists() {
            std::fs::remove_dir_all(&eps).map_err(|e| BenchError::io(&eps, e))?;
        }
    }
    std::fs::create_dir_all(out).map_err(|e| BenchError::io(out, e))?;
    Ok(Vec::new())
}
