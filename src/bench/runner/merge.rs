//! `merge`: the run folders of a run's shards into one folder equal to an unsharded run's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::environment::{environment, run_info};
use super::folder::lock_out;
use super::results::{read_results, results_text};
use super::suite::Manifest;
use super::{RESULTS_FILE, write_manifest};
use crate::bench::error::BenchError;
use crate::bench::metrics::{Summary, summarize};
use crate::bench::record::EpisodeRecord;
use crate::bench::report::{write_atomic, write_summary_files};

/// Merges the run folders of shards of one run into `out`: checks that they are shards of
/// the same run (same manifest but for the shard, distinct shards, all of them), that every
/// episode is there exactly once, copies the episodes' files and writes the results and the
/// summary, which equal those of one unsharded run (timing apart). Wall time is the sum of
/// the shards' (the time one machine would have needed). `out` is locked like a run's
/// folder ([`BenchError::Locked`] while a run writes there).
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(Vec<EpisodeRecord>, Summary), BenchError> {
    if dirs.is_empty() {
        return Err(BenchError::InvalidArgument {
            field: "DIR".into(),
            value: String::new(),
            expected: "at least one shard run folder".into(),
        });
    }
    let mut shards = Shards::default();
    for d in dirs {
        shards.add(d, out)?;
    }
    let manifest = shards.check_complete(dirs.len())?;
    let n = manifest.shard.map_or(1, |s| s.count);
    // The merged folder is a run folder too: nothing else may write into it meanwhile.
    let _lock = lock_out(out)?;
    // The episodes' files (crops, frames), so that the merged report shows them.
    for d in shards.dirs.values() {
        copy_tree(&d.join("episodes"), &out.join("episodes"))?;
    }
    let records: Vec<EpisodeRecord> = shards.records.into_values().collect();
    let unsharded = manifest.unsharded();
    write_manifest(out, &unsharded)?;
    write_atomic(&out.join(RESULTS_FILE), results_text(&records)?.as_bytes())?;
    let mut env = environment(&shards.adapter, 0, None, 0, 0);
    env["merged_shards"] = serde_json::json!(n);
    let info = run_info(out.display().to_string(), shards.wall_s, env, &unsharded)?;
    let summary = summarize(&records, &info);
    write_summary_files(out, &summary, &records)?;
    Ok((records, summary))
}

/// The shard folders read so far by [`merge`].
#[derive(Default)]
struct Shards {
    /// The first folder and its manifest, which the others must match.
    base: Option<(PathBuf, Manifest)>,
    /// Shard index → its folder.
    dirs: BTreeMap<usize, PathBuf>,
    /// Every record, by index.
    records: BTreeMap<usize, EpisodeRecord>,
    /// The shards' wall times, summed (s).
    wall_s: f64,
    /// The first shard's adapter that names one.
    adapter: String,
}

impl Shards {
    /// Reads the shard folder `d`: not `out`, a shard of the same run as the first, a shard
    /// not yet seen, records of its own shard only.
    fn add(&mut self, d: &PathBuf, out: &Path) -> Result<(), BenchError> {
        if std::fs::canonicalize(d).ok() == std::fs::canonicalize(out).ok() {
            return Err(BenchError::InvalidArgument {
                field: "--out".into(),
                value: out.display().to_string(),
                expected: "a folder other than the shards'".into(),
            });
        }
        let m = Manifest::load(d)?;
        let n = m.shard.map_or(1, |s| s.count);
        let i = m.shard.map_or(1, |s| s.index);
        match &self.base {
            None => self.base = Some((d.clone(), m.clone())),
            Some((d0, m0)) => {
                if m0.unsharded() != m.unsharded()
                    || m0.shard.map(|s| s.count) != m.shard.map(|s| s.count)
                {
                    return Err(BenchError::InvalidArgument {
                        field: "DIR".into(),
                        value: d.display().to_string(),
                        expected: format!(
                            "a shard of the same run as {} (same scenes, seed, retriever,                              settings and shard count)",
                            d0.display()
                        ),
                    });
                }
            }
        }
        if let Some(prev) = self.dirs.insert(i, d.clone()) {
            return Err(BenchError::InvalidArgument {
                field: "DIR".into(),
                value: d.display().to_string(),
                expected: format!("each shard once; shard {i}/{n} is also {}", prev.display()),
            });
        }
        let (recs, _) = read_results(&d.join(RESULTS_FILE))?;
        for r in recs {
            if m.shard.is_some_and(|s| !s.contains(r.index)) {
                return Err(BenchError::Malformed {
                    path: d.join(RESULTS_FILE),
                    line: 0,
                    message: format!("episode {} does not belong to this shard", r.episode_id),
                });
            }
            self.records.insert(r.index, r);
        }
        if let Ok(text) = std::fs::read_to_string(d.join("summary.json"))
            && let Ok(s) = serde_json::from_str::<Summary>(&text)
        {
            self.wall_s += s.timing.wall_s;
            if self.adapter.is_empty() {
                self.adapter = s.environment["adapter"]
                    .as_str()
                    .unwrap_or_default()
                    .to_string();
            }
        }
        Ok(())
    }

    /// The run's manifest once every shard and every episode is there (`given`: how many
    /// folders were named, for the message).
    fn check_complete(&self, given: usize) -> Result<Manifest, BenchError> {
        let Some((_, manifest)) = &self.base else {
            return Err(BenchError::Setup("no shard".into()));
        };
        let n = manifest.shard.map_or(1, |s| s.count);
        let missing_shards: Vec<String> = (1..=n)
            .filter(|i| !self.dirs.contains_key(i))
            .map(|i| format!("{i}/{n}"))
            .collect();
        if !missing_shards.is_empty() {
            return Err(BenchError::InvalidArgument {
                field: "DIR".into(),
                value: format!("{given} folder(s)"),
                expected: format!("all {n} shards; missing {}", missing_shards.join(", ")),
            });
        }
        let missing: Vec<usize> = (0..manifest.total_episodes)
            .filter(|i| !self.records.contains_key(i))
            .collect();
        if !missing.is_empty() {
            return Err(BenchError::InvalidArgument {
                field: "DIR".into(),
                value: format!("{given} folder(s)"),
                expected: format!(
                    "every episode of the run; {} are missing (indices {:?}...): finish the \
                     shards with --resume first",
                    missing.len(),
                    &missing[..missing.len().min(5)]
                ),
            });
        }
        Ok(manifest.clone())
    }
}

/// Copies the files under `from` into `to` (folders created; files replaced).
fn copy_tree(from: &Path, to: &Path) -> Result<(), BenchError> {
    if !from.is_dir() {
        return Ok(());
    }
    std::fs::create_dir_all(to).map_err(|e| BenchError::io(to, e))?;
    for entry in std::fs::read_dir(from).map_err(|e| BenchError::io(from, e))? {
        let entry = entry.map_err(|e| BenchError::io(from, e))?;
        let p = entry.path();
        let q = to.join(entry.file_name());
        if p.is_dir() {
            copy_tree(&p, &q)?;
        } else {
            std::fs::copy(&p, &q).map_err(|e| BenchError::io(&q, e))?;
        }
    }
    Ok(())
}
