//! External policies (`external:CMD`): the JSON-lines protocol against the example policy
//! and misbehaving ones (crash, hang, garbage, wrong count, flaky, missing command).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use handme::bench::{Candidate, ExternalRetriever, Observation, PolicyError, Retriever};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{ExtendedColorType, ImageEncoder, RgbImage, Rgba, RgbaImage};

use crate::common::root;

/// A fresh directory under the system temp dir, unique to this test and process.
fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir = std::env::temp_dir().join(format!(
        "handme-external-{tag}-{}-{nanos}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `python3 'PATH'` for a script under the project root.
fn python(rel: &str) -> String {
    format!("python3 '{}'", root().join(rel).display())
}

fn fixture(name: &str) -> String {
    python(&format!("tests/fixtures/policies/{name}"))
}

/// Writes an 8-bit PNG with one filter type for every row.
fn write_png(
    path: &Path,
    width: u32,
    height: u32,
    data: &[u8],
    colour: ExtendedColorType,
    filter: FilterType,
) {
    let file = std::fs::File::create(path).unwrap();
    PngEncoder::new_with_quality(file, CompressionType::Default, filter)
        .write_image(data, width, height, colour)
        .unwrap();
}

/// A 16x16 crop whose columns x < `colourful_cols` are vivid and the rest grey, with
/// gradients so that every PNG filter has work to do.
fn striped(colourful_cols: u32) -> RgbImage {
    RgbImage::from_fn(16, 16, |x, y| {
        let (x8, y8) = (x as u8, y as u8);
        if x < colourful_cols {
            image::Rgb([200, 40 + y8, 30 + x8])
        } else {
            let v = 10 * x8 + y8;
            image::Rgb([v, v + 5, v])
        }
    })
}

fn candidate(dir: &Path, k: usize, crop: RgbImage, filter: FilterType, occluded: f64) -> Candidate {
    let path = dir.join(format!("c{k}.png"));
    write_png(
        &path,
        crop.width(),
        crop.height(),
        crop.as_raw(),
        ExtendedColorType::Rgb8,
        filter,
    );
    Candidate {
        name: format!("mug_{k}"),
        instance_id: k as u32 + 1,
        crop,
        crop_png: path,
        box_px: [10 * k as i64, 20, 32],
        visible_px: 900,
        occluded_fraction: occluded,
        flagged_low_visibility: false,
    }
}

fn observation(episode_id: &str, candidates: Vec<Candidate>) -> Observation {
    Observation {
        episode_id: episode_id.into(),
        command: "Hand me something to drink from".into(),
        candidates,
        camera: serde_json::json!({"width": 640, "height": 480}),
        rgb_png: None,
        depth_png: None,
    }
}

/// One plain candidate (a grey crop): enough for the misbehaving policies.
fn simple(dir: &Path, episode_id: &str, n: usize) -> Observation {
    let cands = (0..n)
        .map(|k| candidate(dir, k, striped(0), FilterType::Adaptive, 0.0))
        .collect();
    observation(episode_id, cands)
}

/// A retriever whose process appends its stderr to `dir/policy_stderr.log`.
fn retriever(dir: &Path, command: &str, timeout_s: f64) -> ExternalRetriever {
    let log = dir.join("policy_stderr.log");
    ExternalRetriever::new(command, timeout_s, Some(log)).unwrap()
}

fn failed(result: Result<Vec<f64>, PolicyError>) -> String {
    match result {
        Err(e @ PolicyError::Failed(_)) => {
            assert_eq!(e.reason().as_str(), "policy_error");
            e.to_string()
        }
        other => panic!("expected policy_error, got {other:?}"),
    }
}

#[cfg(target_os = "linux")]
fn alive(pid: u32) -> bool {
    // A zombie still has a /proc entry: count it as alive, so that a missing reap fails.
    Path::new(&format!("/proc/{pid}")).exists()
}

#[test]
fn example_policy_scores_by_its_heuristic_for_every_png_filter() {
    let dir = temp_dir("example");
    let mut policy = retriever(&dir, &python("examples/policy.py"), 10.0);
    let filters = [
        FilterType::NoFilter,
        FilterType::Sub,
        FilterType::Up,
        FilterType::Avg,
        FilterType::Paeth,
        FilterType::Adaptive,
    ];
    let mut pid = None;
    for (i, filter) in filters.into_iter().enumerate() {
        let sub = dir.join(format!("{i}"));
        std::fs::create_dir_all(&sub).unwrap();
        let mut cands = vec![
            candidate(&sub, 0, striped(4), filter, 0.0),
            candidate(&sub, 1, striped(4), filter, 0.5),
            candidate(&sub, 2, striped(0), filter, 0.0),
            candidate(&sub, 3, striped(16), filter, 0.0),
        ];
        // An RGBA file whose grey half is transparent: only the opaque vivid half counts.
        let rgba = RgbaImage::from_fn(16, 16, |x, y| {
            let p = striped(8)[(x, y)].0;
            Rgba([p[0], p[1], p[2], if x < 8 { 255 } else { 0 }])
        });
        let c4 = candidate(&sub, 4, striped(8), filter, 0.2);
        write_png(
            &c4.crop_png,
            16,
            16,
            rgba.as_raw(),
            ExtendedColorType::Rgba8,
            filter,
        );
        cands.push(c4);
        let obs = observation(&format!("kitchen/{i:04}"), cands);
        let scores = policy.score(&obs).unwrap();
        // colourful fraction - 0.1 * occluded fraction (examples/policy.py).
        let want = [0.25, 0.25 - 0.05, 0.0, 1.0, 1.0 - 0.02];
        assert_eq!(scores.len(), want.len());
        for (k, (got, want)) in scores.iter().zip(want).enumerate() {
            assert!(
                (got - want).abs() < 1e-9,
                "{filter:?} c{k}: {got} vs {want}"
            );
        }
        // One process serves every episode.
        assert!(pid.is_none() || pid == policy.pid());
        pid = policy.pid();
    }
    assert_eq!(policy.restarts(), 0);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn crash_fails_its_episode_and_the_restarted_process_serves_the_next() {
    let dir = temp_dir("crash");
    let obs = simple(&dir, "crash/0000", 2);
    let mut crash = retriever(&dir, &fixture("crash.py"), 5.0);
    for round in 1..=2 {
        let msg = failed(crash.score(&obs));
        assert!(
            msg.contains("exit status: 3") && msg.contains("crash/0000"),
            "{msg}"
        );
        assert_eq!(crash.restarts(), round - 1);
        assert_eq!(crash.pid(), None);
    }
    // The first process crashes; the one started after it is the example policy.
    let marker = dir.join("crashed-once");
    let command = format!(
        "if [ -e '{m}' ]; then exec {good}; else touch '{m}'; exec {bad}; fi",
        m = marker.display(),
        good = python("examples/policy.py"),
        bad = fixture("crash.py"),
    );
    let mut policy = retriever(&dir, &command, 5.0);
    failed(policy.score(&obs));
    let scores = policy
        .score(&observation("crash/0001", obs.candidates.clone()))
        .unwrap();
    assert_eq!(scores, vec![0.0, 0.0]);
    assert_eq!(policy.restarts(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn hang_times_out_and_the_process_is_killed() {
    let dir = temp_dir("hang");
    let obs = simple(&dir, "hang/0000", 1);
    let mut policy = retriever(&dir, &fixture("hang.py"), 1.5);
    // Start it with a first request; time the whole call.
    let start = Instant::now();
    let result = policy.score(&obs);
    let elapsed = start.elapsed();
    assert_eq!(result, Err(PolicyError::Timeout { timeout_s: 1.5 }));
    assert_eq!(
        PolicyError::Timeout { timeout_s: 1.5 }.reason().as_str(),
        "policy_timeout"
    );
    assert!(
        elapsed >= Duration::from_millis(1500) && elapsed < Duration::from_millis(2500),
        "{elapsed:?}"
    );
    assert_eq!(policy.pid(), None);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn garbage_and_wrong_counts_are_policy_errors() {
    let dir = temp_dir("garbage");
    let obs = simple(&dir, "bad/0000", 2);
    let mut garbage = retriever(&dir, &fixture("garbage.py"), 5.0);
    let msg = failed(garbage.score(&obs));
    assert!(
        msg.contains("not a JSON value") && msg.contains("this is not JSON {"),
        "{msg}"
    );
    // The stream is no longer trusted: the process is gone and the next episode restarts it.
    assert_eq!(garbage.pid(), None);
    failed(garbage.score(&obs));
    assert_eq!(garbage.restarts(), 1);

    let mut wrong = retriever(&dir, &fixture("wrong_count.py"), 5.0);
    let msg = failed(wrong.score(&obs));
    assert!(msg.contains("3 scores for 2 candidates"), "{msg}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn flaky_policy_fails_only_the_episode_it_crashes_on() {
    let dir = temp_dir("flaky");
    let mut policy = retriever(&dir, &fixture("flaky.py"), 5.0);
    let mut outcomes = Vec::new();
    for i in 0..4 {
        let obs = simple(&dir, &format!("flaky/{i:04}"), 3);
        outcomes.push(policy.score(&obs));
    }
    for (i, outcome) in outcomes.into_iter().enumerate() {
        if i == 1 {
            let msg = failed(outcome);
            assert!(
                msg.contains("exit status: 7") && msg.contains("flaky/0001"),
                "{msg}"
            );
        } else {
            assert_eq!(outcome.unwrap(), vec![0.0, -1.0, -2.0], "episode {i}");
        }
    }
    assert_eq!(policy.restarts(), 1);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn missing_command_is_a_policy_error() {
    let dir = temp_dir("missing");
    let obs = simple(&dir, "missing/0000", 1);
    let mut policy = retriever(&dir, "handme-no-such-policy-command --flag", 5.0);
    let msg = failed(policy.score(&obs));
    assert!(msg.contains("127"), "{msg}");
    let log = std::fs::read_to_string(dir.join("policy_stderr.log")).unwrap();
    assert!(log.contains("handme-no-such-policy-command"), "{log}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn error_replies_keep_the_process_and_requests_hide_names() {
    let dir = temp_dir("error");
    let log = dir.join("policy_stderr.log");
    let mut policy =
        ExternalRetriever::new(&fixture("error_reply.py"), 5.0, Some(log.clone())).unwrap();
    let obs = simple(&dir, "err/0000", 2);
    let msg = failed(policy.score(&obs));
    assert!(msg.contains("model not loaded"), "{msg}");
    let pid = policy.pid();
    assert!(pid.is_some());
    failed(policy.score(&observation("err/0001", obs.candidates.clone())));
    assert_eq!(policy.pid(), pid);
    assert_eq!(policy.restarts(), 0);
    drop(policy);
    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let request_keys = r#"["camera", "candidates", "command", "depth_png", "episode_id", "protocol", "rgb_png", "type"]"#;
    let candidate_keys = r#"["box_px", "crop_png", "flagged_low_visibility", "id", "occluded_fraction", "visible_px"]"#;
    assert_eq!(lines.len(), 6, "{text}");
    assert_eq!(lines[0], request_keys);
    assert_eq!(lines[1], format!("{candidate_keys} \"c0\""));
    assert_eq!(lines[2], format!("{candidate_keys} \"c1\""));
    assert!(!text.contains("mug_"), "{text}");
    std::fs::remove_dir_all(&dir).ok();
}

#[cfg(target_os = "linux")]
#[test]
fn drop_stops_the_whole_process_group_within_about_a_second() {
    let dir = temp_dir("drop");
    // The shell outlives the policy (sleep), so closing stdin alone does not end it.
    let command = format!("{}; sleep 30", python("examples/policy.py"));
    let mut policy = retriever(&dir, &command, 10.0);
    let obs = simple(&dir, "drop/0000", 1);
    assert_eq!(policy.score(&obs).unwrap(), vec![0.0]);
    let pid = policy.pid().unwrap();
    let start = Instant::now();
    drop(policy);
    assert!(
        start.elapsed() < Duration::from_millis(2000),
        "{:?}",
        start.elapsed()
    );
    assert!(!alive(pid), "policy shell {pid} survived the drop");
    // Nothing of its process group runs on (a killed grandchild may linger as a zombie
    // until init reaps it, so give it a moment and ignore zombies).
    let group_alive = || {
        std::fs::read_dir("/proc").unwrap().flatten().any(|e| {
            let stat = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
            // pid (comm) state ppid pgrp ...
            let after = stat.rsplit_once(')').map(|(_, s)| s).unwrap_or("");
            let fields: Vec<&str> = after.split_whitespace().collect();
            fields.len() > 2 && fields[2] == pid.to_string() && fields[0] != "Z"
        })
    };
    let until = Instant::now() + Duration::from_secs(1);
    while group_alive() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(!group_alive(), "a process of group {pid} survived the drop");
    std::fs::remove_dir_all(&dir).ok();
}

/// A policy process leads its own process group, so a Ctrl-C or a scheduler's SIGTERM to
/// handme does not reach it: handme's handler must end it, say how to resume, and exit 130.
#[cfg(target_os = "linux")]
#[test]
fn a_signal_to_handme_bench_ends_its_policy_processes() {
    use std::process::{Command, Stdio};
    let dir = temp_dir("signal");
    let pid_file = dir.join("policy.pid");
    let out = dir.join("out");
    let retriever = format!(
        "external:{} '{}'",
        fixture("pidfile_hang.py"),
        pid_file.display()
    );
    let scene = root().join("tests/fixtures/bench/small.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_handme"))
        .arg("bench")
        .arg(&scene)
        .args(["--episodes", "1", "--jobs", "1", "--policy-timeout", "120"])
        .arg("--retriever")
        .arg(&retriever)
        .arg("--out")
        .arg(&out)
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let policy_pid: u32 = loop {
        if let Some(pid) = std::fs::read_to_string(&pid_file)
            .ok()
            .and_then(|t| t.trim().parse().ok())
        {
            break pid;
        }
        assert!(
            child.try_wait().unwrap().is_none(),
            "handme exited before the policy started"
        );
        assert!(t0.elapsed() < Duration::from_secs(120), "no policy started");
        std::thread::sleep(Duration::from_millis(20));
    };
    // The policy has its first request once handme waits on it; a moment more is harmless.
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        out.join(handme::bench::LOCK_FILE).exists(),
        "the run holds its folder"
    );
    let sent = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let until = Instant::now() + Duration::from_secs(10);
    while child.try_wait().unwrap().is_none() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = child.try_wait().unwrap();
    if status.is_none() {
        let _ = child.kill();
    }
    let output = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(status.and_then(|s| s.code()), Some(130), "{stderr}");
    assert!(
        stderr.contains("--resume") && stderr.contains("1 policy process"),
        "{stderr}"
    );
    assert!(
        !out.join(handme::bench::LOCK_FILE).exists(),
        "the handler removes the folder's lock"
    );
    let until = Instant::now() + Duration::from_secs(2);
    while alive(policy_pid) && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(20));
    }
    let running = std::fs::read_to_string(format!("/proc/{policy_pid}/stat"))
        .map(|s| {
            !s.rsplit_once(')')
                .is_some_and(|(_, r)| r.trim_start().starts_with('Z'))
        })
        .unwrap_or(false);
    if running {
        let _ = Command::new("kill")
            .args(["-KILL", &policy_pid.to_string()])
            .status();
    }
    assert!(!running, "policy {policy_pid} outlived handme");
    std::fs::remove_dir_all(&dir).ok();
}
