//! `results.jsonl`: appending each record as it comes in (with the folder's wall time),
//! reading it back (a last line cut short is dropped) and writing it in episode order.

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::bench::error::BenchError;
use crate::bench::record::EpisodeRecord;

use super::workers::{WorkerMessage, WorkerShared};
use super::{ProgressFn, RESULTS_FILE, WALL_FILE};

/// Reads a results file; a last line cut short by an interruption is dropped (and its
/// length returned, so that appending can start after the last complete line).
pub fn read_results(path: &Path) -> Result<(Vec<EpisodeRecord>, u64), BenchError> {
    let file = std::fs::File::open(path).map_err(|e| BenchError::io(path, e))?;
    let mut reader = std::io::BufReader::new(file);
    let mut out = Vec::new();
    let mut good_len = 0u64;
    let mut line = String::new();
    let mut n = 0;
    loop {
        line.clear();
        let read = reader
            .read_line(&mut line)
            .map_err(|e| BenchError::io(path, e))?;
        if read == 0 {
            break;
        }
        n += 1;
        if !line.ends_with('\n') {
            // Cut short: the episode will run again.
            break;
        }
        if line.trim().is_empty() {
            good_len += read as u64;
            continue;
        }
        let rec: EpisodeRecord =
            serde_json::from_str(line.trim_end()).map_err(|e| BenchError::Malformed {
                path: path.to_path_buf(),
                line: n,
                message: format!("{e}: expected one episode record per line"),
            })?;
        out.push(rec);
        good_len += read as u64;
    }
    Ok((out, good_len))
}

/// Records sorted by index, one JSON object per line.
pub fn results_text(records: &[EpisodeRecord]) -> Result<String, BenchError> {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by_key(|r| r.index);
    let mut text = String::new();
    for r in sorted {
        let line = serde_json::to_string(r).map_err(|e| BenchError::Setup(e.to_string()))?;
        text.push_str(&line);
        text.push('\n');
    }
    Ok(text)
}

/// The wall time spent on a run folder: earlier calls' (`.wall_s`) and this one's.
pub(super) struct Wall {
    path: PathBuf,
    before_s: f64,
    t0: Instant,
}

impl Wall {
    /// Reads `out/.wall_s` (0 when missing or unreadable); this call started at `t0`.
    pub fn load(out: &Path, t0: Instant) -> Self {
        let path = out.join(WALL_FILE);
        let before_s: f64 = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| t.trim().parse().ok())
            .filter(|w: &f64| w.is_finite() && *w >= 0.0)
            .unwrap_or(0.0);
        Self { path, before_s, t0 }
    }

    /// The folder's wall time so far (s).
    pub fn total_s(&self) -> f64 {
        self.before_s + self.t0.elapsed().as_secs_f64()
    }

    /// Writes `wall_s` to `.wall_s` (best effort: the file only informs a later resume).
    pub fn write(&self, wall_s: f64) {
        let _ = std::fs::write(&self.path, format!("{wall_s}\n"));
    }
}

/// The main thread's side of a run: appends each record the workers send to
/// `results.jsonl` (flushed), keeps the records and the first error.
pub(super) struct Collector<'a> {
    /// `results.jsonl`, opened for appending.
    file: std::fs::File,
    /// Its path.
    path: PathBuf,
    /// The folder's wall time, written after each episode.
    wall: &'a Wall,
    /// Called after each episode.
    progress: &'a ProgressFn<'a>,
    /// Episodes of this folder's share of the run.
    total: usize,
    /// The records so far (kept ones of a resumed run included), by index.
    pub done: BTreeMap<usize, EpisodeRecord>,
    /// Episodes this call ran.
    pub ran: usize,
    /// The adapter of the last record's renderer.
    pub adapter: String,
    /// The first error of a worker or of writing, which ends the run.
    pub first_error: Option<BenchError>,
}

impl<'a> Collector<'a> {
    /// Opens `out/results.jsonl` for appending, after the `done` records.
    pub fn open(
        out: &Path,
        done: BTreeMap<usize, EpisodeRecord>,
        total: usize,
        wall: &'a Wall,
        progress: &'a ProgressFn<'a>,
    ) -> Result<Self, BenchError> {
        let path = out.join(RESULTS_FILE);
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|e| BenchError::io(&path, e))?;
        Ok(Self {
            file,
            path,
            wall,
            progress,
            total,
            done,
            ran: 0,
            adapter: String::new(),
            first_error: None,
        })
    }

    /// Takes one worker message: a record is appended, flushed and reported; after an error
    /// records are dropped, and a failed write stops the workers through `shared`.
    pub fn receive(&mut self, msg: WorkerMessage, shared: &WorkerShared<'_>) {
        match msg {
            Ok((rec, a)) => {
                if self.first_error.is_some() {
                    return;
                }
                self.adapter = a;
                let line = match serde_json::to_string(&rec) {
                    Ok(l) => l,
                    Err(e) => {
                        self.first_error = Some(BenchError::Setup(e.to_string()));
                        return;
                    }
                };
                if let Err(e) = writeln!(self.file, "{line}").and_then(|_| self.file.flush()) {
                    self.first_error = Some(BenchError::io(&self.path, e));
                    shared.stop();
                    return;
                }
                self.ran += 1;
                self.wall.write(self.wall.total_s());
                (self.progress)(self.done.len() + 1, self.total, &rec);
                self.done.insert(rec.index, rec);
            }
            Err(e) => {
                if self.first_error.is_none() {
                    self.first_error = Some(e);
                }
            }
        }
    }
}
