//! `external:CMD` retrievers: a child process speaking the JSON-lines policy protocol
//! (`docs/policy-protocol.md`), one request line per episode on its stdin and one reply
//! line on its stdout, with a timeout per request and a fresh process after any failure.

use std::collections::BTreeSet;
use std::fs::OpenOptions;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::thread;
use std::time::{Duration, Instant};

use serde::Serialize;
use serde_json::Value;

use super::error::BenchError;
use super::policy::{Observation, PolicyError, Retriever};

/// The protocol version sent in every request (`"protocol": 1`).
pub const PROTOCOL_VERSION: u32 = 1;

/// The longest reply line accepted (bytes); a longer one is garbage.
const MAX_LINE_BYTES: u64 = 1 << 20;

/// How much of a bad line an error message quotes (characters).
const QUOTE_CHARS: usize = 200;

/// How long a process may take to exit after its stdin is closed, or to report its exit
/// status after closing its stdout, before it is killed.
const EXIT_GRACE: Duration = Duration::from_secs(1);

/// A retriever that asks an external process (`sh -c CMD`) to score the candidates.
///
/// The process is started lazily on the first episode and kept for the following ones.
/// A timeout kills it and yields [`PolicyError::Timeout`]; a crash, a broken pipe or a
/// reply that breaks the protocol yields [`PolicyError::Failed`]; after a timeout, crash
/// or bad reply the process is discarded (killed and reaped) and the next episode starts
/// a fresh one, counted by [`ExternalRetriever::restarts`]. A reply with an `"error"`
/// field fails its episode but keeps the process. Dropping the retriever closes the
/// process's stdin, waits up to 1 s for it to exit, then kills it.
///
/// On Unix the process leads its own process group, and killing it kills the group, so
/// a command like `cd dir && python3 policy.py` leaves nothing running behind.
pub struct ExternalRetriever {
    command: String,
    timeout_s: f64,
    stderr_log: Option<PathBuf>,
    process: Option<PolicyProcess>,
    starts: usize,
}

impl ExternalRetriever {
    /// A retriever running `command` through `sh -c` in the current directory, allowing
    /// `timeout_s` seconds per request (including the process's start-up on its first
    /// request). The process's stderr is appended to `stderr_log`, or inherited when
    /// `None`. Nothing is started until the first episode.
    ///
    /// Fails with [`BenchError::InvalidArgument`] for an empty command or a timeout that is
    /// not a positive finite number of seconds.
    pub fn new(
        command: &str,
        timeout_s: f64,
        stderr_log: Option<PathBuf>,
    ) -> Result<Self, BenchError> {
        if command.trim().is_empty() {
            return Err(BenchError::InvalidArgument {
                field: "--retriever".into(),
                value: format!("external:{command}"),
                expected: "external:CMD with a non-empty shell command".into(),
            });
        }
        if !(timeout_s.is_finite() && timeout_s > 0.0) {
            return Err(BenchError::InvalidArgument {
                field: "policy timeout_s".into(),
                value: timeout_s.to_string(),
                expected: "a positive finite number of seconds".into(),
            });
        }
        Ok(ExternalRetriever {
            command: command.to_string(),
            timeout_s,
            stderr_log,
            process: None,
            starts: 0,
        })
    }

    /// The shell command (what follows `external:`).
    pub fn command(&self) -> &str {
        &self.command
    }

    /// The time allowed per request (s).
    pub fn timeout_s(&self) -> f64 {
        self.timeout_s
    }

    /// How many times a process was started (or a start was tried) to replace one that
    /// was discarded after a timeout, a crash or a bad reply; the first start is not a
    /// restart.
    pub fn restarts(&self) -> usize {
        self.starts.saturating_sub(1)
    }

    /// The id of the policy process while one is running.
    pub fn pid(&self) -> Option<u32> {
        self.process.as_ref().map(|p| p.child.id())
    }

    /// Starts the process if none is running.
    fn ensure_started(&mut self) -> Result<&mut PolicyProcess, PolicyError> {
        if self.process.is_none() {
            self.starts += 1;
            let process = PolicyProcess::spawn(&self.command, self.stderr_log.as_deref())?;
            self.process = Some(process);
        }
        self.process
            .as_mut()
            .ok_or_else(|| PolicyError::Failed("policy process missing after start".into()))
    }

    /// Kills and reaps the process (if any); the next episode starts a fresh one.
    fn discard(&mut self) -> Option<ExitStatus> {
        self.process.take().and_then(|p| p.kill())
    }

    /// The process ended its output (or its input broke) before replying: collect its
    /// exit status and describe the crash.
    fn crashed(&mut self, episode_id: &str, cause: Option<String>) -> PolicyError {
        let status = self.process.take().and_then(|p| p.finish(EXIT_GRACE));
        let how = match status {
            Some(s) if s.code() == Some(127) => {
                format!("exited ({s}: command not found?)")
            }
            Some(s) => format!("exited ({s})"),
            None => {
                "was killed (its output or input closed, but it did not exit within 1 s)".into()
            }
        };
        let cause = cause.map(|c| format!("; {c}")).unwrap_or_default();
        PolicyError::Failed(format!(
            "policy `{}` {how} before replying to episode {episode_id}{cause}",
            self.command
        ))
    }
}

impl Retriever for ExternalRetriever {
    fn restarts(&self) -> usize {
        ExternalRetriever::restarts(self)
    }

    fn name(&self) -> String {
        format!("external:{}", self.command)
    }

    fn score(&mut self, obs: &Observation) -> Result<Vec<f64>, PolicyError> {
        let line = request_line(obs)?;
        let n = obs.candidates.len();
        let timeout = Duration::from_secs_f64(self.timeout_s);
        let process = self.ensure_started()?;
        let deadline = Instant::now() + timeout;
        if process.send(line).is_err() {
            return Err(self.crashed(&obs.episode_id, Some("its input is closed".into())));
        }
        loop {
            let process = self
                .process
                .as_mut()
                .ok_or_else(|| PolicyError::Failed("policy process missing".into()))?;
            let left = deadline.saturating_duration_since(Instant::now());
            match process.events.recv_timeout(left) {
                Ok(Event::Line(text)) if text.trim().is_empty() => continue,
                Ok(Event::Line(text)) => {
                    return match parse_reply(&text, &obs.episode_id, n) {
                        Ok(Reply::Scores(scores)) => Ok(scores),
                        Ok(Reply::Error(message)) => Err(PolicyError::Failed(format!(
                            "policy `{}` reported an error for episode {}: {message}",
                            self.command, obs.episode_id
                        ))),
                        Err(what) => {
                            self.discard();
                            Err(PolicyError::Failed(format!(
                                "policy `{}` broke the protocol on episode {}: {what}; \
                                 the process was killed and will be restarted",
                                self.command, obs.episode_id
                            )))
                        }
                    };
                }
                Ok(Event::Overlong(prefix)) => {
                    self.discard();
                    return Err(PolicyError::Failed(format!(
                        "policy `{}` broke the protocol on episode {}: a reply line longer \
                         than {MAX_LINE_BYTES} bytes, starting {}; the process was killed and \
                         will be restarted",
                        self.command,
                        obs.episode_id,
                        quote(&prefix)
                    )));
                }
                Ok(Event::Eof) | Err(RecvTimeoutError::Disconnected) => {
                    return Err(self.crashed(&obs.episode_id, None));
                }
                Ok(Event::ReadFailed(e)) => {
                    let cause = format!("reading its output failed: {e}");
                    return Err(self.crashed(&obs.episode_id, Some(cause)));
                }
                Ok(Event::WriteFailed(e)) => {
                    let cause = format!("writing the request failed: {e}");
                    return Err(self.crashed(&obs.episode_id, Some(cause)));
                }
                Err(RecvTimeoutError::Timeout) => {
                    self.discard();
                    return Err(PolicyError::Timeout {
                        timeout_s: self.timeout_s,
                    });
                }
            }
        }
    }
}

impl Drop for ExternalRetriever {
    fn drop(&mut self) {
        if let Some(p) = self.process.take() {
            p.finish(EXIT_GRACE);
        }
    }
}

impl std::fmt::Debug for ExternalRetriever {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ExternalRetriever")
            .field("command", &self.command)
            .field("timeout_s", &self.timeout_s)
            .field("stderr_log", &self.stderr_log)
            .field("pid", &self.pid())
            .field("restarts", &self.restarts())
            .finish()
    }
}

/// What the stdout reader and stdin writer threads report.
enum Event {
    /// One line of stdout, without its newline.
    Line(String),
    /// A line over [`MAX_LINE_BYTES`]: its beginning. The reader stops.
    Overlong(String),
    /// Stdout closed.
    Eof,
    /// Reading stdout failed.
    ReadFailed(String),
    /// Writing a request to stdin failed (e.g. a broken pipe).
    WriteFailed(String),
}

/// A running policy process with its two I/O threads.
struct PolicyProcess {
    child: Child,
    /// Request lines for the writer thread; dropping it closes the child's stdin.
    requests: Option<Sender<Vec<u8>>>,
    /// Lines and failures from both threads.
    events: Receiver<Event>,
}

impl PolicyProcess {
    fn spawn(command: &str, stderr_log: Option<&Path>) -> Result<Self, PolicyError> {
        let stderr = match stderr_log {
            Some(path) => {
                let file = OpenOptions::new()
                    .create(true)
                    .append(true)
                    .open(path)
                    .map_err(|e| {
                        PolicyError::Failed(format!(
                            "cannot open the policy stderr log {}: {e}",
                            path.display()
                        ))
                    })?;
                Stdio::from(file)
            }
            None => Stdio::inherit(),
        };
        let mut cmd = Command::new("sh");
        cmd.arg("-c")
            .arg(command)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(stderr);
        #[cfg(unix)]
        {
            use std::os::unix::process::CommandExt;
            cmd.process_group(0);
        }
        let mut child = cmd.spawn().map_err(|e| {
            PolicyError::Failed(format!("cannot start policy `sh -c {command:?}`: {e}"))
        })?;
        live_groups().insert(child.id());
        let (stdin, stdout) = match (child.stdin.take(), child.stdout.take()) {
            (Some(i), Some(o)) => (i, o),
            _ => {
                kill_and_reap(&mut child);
                return Err(PolicyError::Failed(
                    "policy process started without piped stdin/stdout".into(),
                ));
            }
        };
        let (event_tx, events) = mpsc::channel();
        let (requests, request_rx) = mpsc::channel();
        let reader_tx = event_tx.clone();
        let threads = thread::Builder::new()
            .name("policy-stdout".into())
            .spawn(move || read_lines(stdout, reader_tx))
            .and_then(|_| {
                thread::Builder::new()
                    .name("policy-stdin".into())
                    .spawn(move || write_requests(stdin, request_rx, event_tx))
            });
        if let Err(e) = threads {
            kill_and_reap(&mut child);
            return Err(PolicyError::Failed(format!(
                "cannot start the policy I/O threads: {e}"
            )));
        }
        Ok(PolicyProcess {
            child,
            requests: Some(requests),
            events,
        })
    }

    /// Hands a request line to the writer thread; fails when that thread has stopped.
    fn send(&self, line: Vec<u8>) -> Result<(), ()> {
        match &self.requests {
            Some(tx) => tx.send(line).map_err(|_| ()),
            None => Err(()),
        }
    }

    /// Closes stdin and waits up to `grace` for the process to exit, kills what is left of
    /// its process group and reaps it. Returns its exit status when it exited by itself.
    fn finish(mut self, grace: Duration) -> Option<ExitStatus> {
        self.requests = None;
        let until = Instant::now() + grace;
        loop {
            match self.child.try_wait() {
                Ok(Some(status)) => {
                    kill_group(&self.child);
                    live_groups().remove(&self.child.id());
                    return Some(status);
                }
                Ok(None) if Instant::now() < until => thread::sleep(Duration::from_millis(5)),
                _ => {
                    kill_and_reap(&mut self.child);
                    return None;
                }
            }
        }
    }

    /// Kills the process group and reaps the process.
    fn kill(mut self) -> Option<ExitStatus> {
        self.requests = None;
        kill_and_reap(&mut self.child)
    }
}

/// Kills the child's process group (Unix) and the child, and reaps it.
fn kill_and_reap(child: &mut Child) -> Option<ExitStatus> {
    kill_group(child);
    // Errors mean it has already exited; `wait` still reaps it.
    let _ = child.kill();
    let status = child.wait().ok();
    live_groups().remove(&child.id());
    status
}

/// The process groups (leader pids) of the policy processes alive in this process.
static LIVE_GROUPS: Mutex<BTreeSet<u32>> = Mutex::new(BTreeSet::new());

fn live_groups() -> std::sync::MutexGuard<'static, BTreeSet<u32>> {
    // A panic while the set was held leaves it consistent (insert and remove are atomic).
    LIVE_GROUPS.lock().unwrap_or_else(|e| e.into_inner())
}

/// Kills the process group of every external policy process this process started and has
/// not reaped yet, and returns how many. Policy processes lead their own process groups, so a
/// Ctrl-C or a scheduler's SIGTERM sent to handme's group does not reach them: the CLI calls
/// this from its signal handler before it exits, so that no policy outlives the run.
pub fn kill_policy_processes() -> usize {
    let groups: Vec<u32> = live_groups().iter().copied().collect();
    for &pid in &groups {
        kill_group_id(pid);
    }
    groups.len()
}

/// Sends SIGKILL to the child's process group (it leads its own, see `spawn`), so that
/// processes the shell started die with it. Uses the `kill` utility: the crate forbids
/// `unsafe`, and std has no process-group kill.
fn kill_group(child: &Child) {
    kill_group_id(child.id());
}

/// Sends SIGKILL to process group `pid` (Unix; nothing elsewhere).
fn kill_group_id(pid: u32) {
    #[cfg(unix)]
    {
        let _ = Command::new("kill")
            .arg("-KILL")
            .arg("--")
            .arg(format!("-{pid}"))
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
    #[cfg(not(unix))]
    let _ = pid;
}

/// The stdout thread: forwards lines until EOF, an error, an overlong line, or until
/// nobody listens.
fn read_lines(stdout: ChildStdout, events: Sender<Event>) {
    let mut reader = BufReader::new(stdout);
    let mut buf = Vec::new();
    loop {
        buf.clear();
        let read = (&mut reader)
            .take(MAX_LINE_BYTES + 1)
            .read_until(b'\n', &mut buf);
        let event = match read {
            Ok(0) => Event::Eof,
            Ok(_) if buf.len() as u64 > MAX_LINE_BYTES && buf.last() != Some(&b'\n') => {
                let head = &buf[..buf.len().min(4 * QUOTE_CHARS)];
                Event::Overlong(String::from_utf8_lossy(head).into_owned())
            }
            Ok(_) => {
                if buf.last() == Some(&b'\n') {
                    buf.pop();
                }
                if buf.last() == Some(&b'\r') {
                    buf.pop();
                }
                Event::Line(String::from_utf8_lossy(&buf).into_owned())
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
            Err(e) => Event::ReadFailed(e.to_string()),
        };
        let last = !matches!(event, Event::Line(_));
        if events.send(event).is_err() || last {
            return;
        }
    }
}

/// The stdin thread: writes request lines until the sender is dropped (which closes the
/// child's stdin) or a write fails.
fn write_requests(mut stdin: ChildStdin, requests: Receiver<Vec<u8>>, events: Sender<Event>) {
    for line in requests {
        if let Err(e) = stdin.write_all(&line).and_then(|()| stdin.flush()) {
            let _ = events.send(Event::WriteFailed(e.to_string()));
            return;
        }
    }
}

/// One candidate in a request: opaque id, crop file and visibility, never its name.
#[derive(Serialize)]
struct CandidateMessage {
    id: String,
    crop_png: String,
    box_px: [i64; 3],
    visible_px: u64,
    occluded_fraction: f64,
    flagged_low_visibility: bool,
}

/// The request line for one episode.
#[derive(Serialize)]
struct Request<'a> {
    protocol: u32,
    #[serde(rename = "type")]
    kind: &'static str,
    episode_id: &'a str,
    command: &'a str,
    candidates: Vec<CandidateMessage>,
    camera: &'a Value,
    rgb_png: Option<String>,
    depth_png: Option<String>,
}

/// A path as an absolute string (relative paths are resolved against the current
/// directory, which is also the policy's).
fn abs_path(path: &Path) -> String {
    std::path::absolute(path)
        .unwrap_or_else(|_| path.to_path_buf())
        .to_string_lossy()
        .into_owned()
}

/// The request for `obs` as one JSON line (with its newline).
fn request_line(obs: &Observation) -> Result<Vec<u8>, PolicyError> {
    let request = Request {
        protocol: PROTOCOL_VERSION,
        kind: "score",
        episode_id: &obs.episode_id,
        command: &obs.command,
        candidates: obs
            .candidates
            .iter()
            .enumerate()
            .map(|(k, c)| CandidateMessage {
                id: format!("c{k}"),
                crop_png: abs_path(&c.crop_png),
                box_px: c.box_px,
                visible_px: c.visible_px,
                occluded_fraction: c.occluded_fraction,
                flagged_low_visibility: c.flagged_low_visibility,
            })
            .collect(),
        camera: &obs.camera,
        rgb_png: obs.rgb_png.as_deref().map(abs_path),
        depth_png: obs.depth_png.as_deref().map(abs_path),
    };
    let mut line = serde_json::to_vec(&request).map_err(|e| {
        PolicyError::Failed(format!(
            "cannot encode the request for episode {}: {e}",
            obs.episode_id
        ))
    })?;
    line.push(b'\n');
    Ok(line)
}

/// A well-formed reply.
#[derive(Debug, PartialEq)]
enum Reply {
    /// One finite score per candidate.
    Scores(Vec<f64>),
    /// The policy's own `"error"` text.
    Error(String),
}

/// The first [`QUOTE_CHARS`] characters of `line`, quoted.
fn quote(line: &str) -> String {
    let mut chars = line.chars();
    let head: String = chars.by_ref().take(QUOTE_CHARS).collect();
    if chars.next().is_some() {
        format!("{head:?}...")
    } else {
        format!("{head:?}")
    }
}

/// Checks one reply line for episode `episode_id` with `n` candidates; the error says
/// what is wrong and quotes the line.
fn parse_reply(line: &str, episode_id: &str, n: usize) -> Result<Reply, String> {
    let bad = |what: String| format!("{what}, in reply line {}", quote(line));
    let value: Value =
        serde_json::from_str(line).map_err(|e| bad(format!("not a JSON value ({e})")))?;
    let Value::Object(map) = value else {
        return Err(bad(
            "expected a JSON object {\"episode_id\": ..., \"scores\": [...]}".into(),
        ));
    };
    match map.get("episode_id") {
        Some(Value::String(id)) if id == episode_id => {}
        Some(Value::String(id)) => {
            return Err(bad(format!(
                "\"episode_id\" is {id:?}, expected {episode_id:?}"
            )));
        }
        Some(other) => {
            return Err(bad(format!(
                "\"episode_id\" is {other}, expected the string {episode_id:?}"
            )));
        }
        None => return Err(bad(format!("no \"episode_id\" (expected {episode_id:?})"))),
    }
    match map.get("error") {
        None | Some(Value::Null) => {}
        Some(Value::String(text)) => return Ok(Reply::Error(text.clone())),
        Some(other) => {
            return Err(bad(format!(
                "\"error\" is {other}, expected a string (the policy's message)"
            )));
        }
    }
    let Some(scores) = map.get("scores") else {
        return Err(bad(format!(
            "no \"scores\" (expected {n} numbers) and no \"error\""
        )));
    };
    let Value::Array(items) = scores else {
        return Err(bad(format!(
            "\"scores\" is {scores}, expected an array of {n} numbers"
        )));
    };
    if items.len() != n {
        return Err(bad(format!(
            "{} scores for {n} candidates (expected exactly {n})",
            items.len()
        )));
    }
    items
        .iter()
        .enumerate()
        .map(|(i, v)| match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(bad(format!("scores[{i}] is {v}, expected a finite number"))),
        })
        .collect::<Result<Vec<f64>, String>>()
        .map(Reply::Scores)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_replies_parse() {
        let r = parse_reply(
            r#"{"episode_id": "s/0001", "scores": [1, -2.5, 0.0]}"#,
            "s/0001",
            3,
        );
        assert_eq!(r, Ok(Reply::Scores(vec![1.0, -2.5, 0.0])));
        let r = parse_reply(
            r#"{"episode_id":"s/0001","scores":[],"note":"x"}"#,
            "s/0001",
            0,
        );
        assert_eq!(r, Ok(Reply::Scores(vec![])));
        let r = parse_reply(r#"{"episode_id":"e","error":"no GPU"}"#, "e", 2);
        assert_eq!(r, Ok(Reply::Error("no GPU".into())));
        let r = parse_reply(r#"{"episode_id":"e","error":null,"scores":[3]}"#, "e", 1);
        assert_eq!(r, Ok(Reply::Scores(vec![3.0])));
    }

    #[test]
    fn bad_replies_say_what_is_wrong() {
        let cases = [
            ("hello", "not a JSON value"),
            ("[1, 2]", "expected a JSON object"),
            (r#"{"scores": [1, 2]}"#, "no \"episode_id\""),
            (
                r#"{"episode_id": "x/1", "scores": [1, 2]}"#,
                "expected \"e\"",
            ),
            (
                r#"{"episode_id": 7, "scores": [1, 2]}"#,
                "expected the string",
            ),
            (r#"{"episode_id": "e"}"#, "no \"scores\""),
            (r#"{"episode_id": "e", "scores": 3}"#, "expected an array"),
            (
                r#"{"episode_id": "e", "scores": [1]}"#,
                "1 scores for 2 candidates",
            ),
            (
                r#"{"episode_id": "e", "scores": [1, "2"]}"#,
                "scores[1] is \"2\"",
            ),
            (
                r#"{"episode_id": "e", "scores": [1, null]}"#,
                "scores[1] is null",
            ),
            (
                r#"{"episode_id": "e", "scores": [1, NaN]}"#,
                "not a JSON value",
            ),
            (
                r#"{"episode_id": "e", "scores": [1, 1e999]}"#,
                "not a JSON value",
            ),
            (r#"{"episode_id": "e", "error": 5}"#, "\"error\" is 5"),
        ];
        for (line, want) in cases {
            let err = parse_reply(line, "e", 2).expect_err(line);
            assert!(err.contains(want), "{line}: {err}");
            assert!(err.contains(&quote(line)), "{line}: {err}");
        }
    }

    #[test]
    fn quotes_are_cut_at_200_characters() {
        let long = "é".repeat(500);
        let q = quote(&long);
        assert_eq!(q.chars().filter(|&c| c == 'é').count(), QUOTE_CHARS);
        assert!(q.ends_with("..."));
        assert_eq!(quote("ab"), "\"ab\"");
    }

    #[test]
    fn bad_arguments_are_rejected() {
        assert!(matches!(
            ExternalRetriever::new("  ", 1.0, None),
            Err(BenchError::InvalidArgument { .. })
        ));
        for t in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(ExternalRetriever::new("cat", t, None).is_err(), "{t}");
        }
        let r = ExternalRetriever::new("python3 p.py", 2.0, None).unwrap();
        assert_eq!(r.name(), "external:python3 p.py");
        assert_eq!(r.restarts(), 0);
        assert_eq!(r.pid(), None);
    }
}
