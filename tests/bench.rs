//! The benchmark: episodes end to end, determinism across jobs, shards and merge, resume
//! after a kill, policies, and bad input to `handme bench`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use handme::assets::ObjectLibrary;
use handme::bench::{self, BenchConfig, EpisodeFailure, EpisodeRecord, RetrieverSpec, Shard};
use serde_json::Value;

use crate::common::{handme, root};

fn small_scene() -> PathBuf {
    root().join("tests/fixtures/bench/small.toml")
}

/// A fresh folder under the system temp dir.
fn tmp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("handme-bench-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn config(out: &Path, retriever: RetrieverSpec, episodes: usize, jobs: usize) -> BenchConfig {
    let mut cfg = BenchConfig::defaults(out.to_path_buf()).unwrap();
    cfg.scenes = vec![small_scene()];
    cfg.episodes_per_scene = Some(episodes);
    cfg.seed = 7;
    cfg.retriever = retriever;
    cfg.jobs = jobs;
    cfg
}

fn run(cfg: &BenchConfig) -> bench::RunOutput {
    let lib = ObjectLibrary::bundled().unwrap();
    bench::run(cfg, &lib, &|_, _, _| {}).unwrap()
}

/// A float that serde_json's fast, inexact parser reads one ulp off (it prints back as
/// `97.45365320034684`); an exact parser reads it as Rust's `str::parse` does.
const HARD_FLOAT: &str = "97.45365320034685";

/// Asserts that serde_json, as handme is built, parses floats exactly (its
/// `float_roundtrip` feature): the record comparisons below rely on it.
fn assert_exact_float_parser() {
    let exact: f64 = HARD_FLOAT.parse().unwrap();
    let parsed: f64 = serde_json::from_str(HARD_FLOAT).unwrap();
    assert_eq!(
        parsed.to_bits(),
        exact.to_bits(),
        "serde_json parsed {HARD_FLOAT} as {parsed}: not an exact parser"
    );
}

/// The first difference between two JSON values, as `path: a != b` (floats compared bit for
/// bit), or `None` when they are equal.
fn first_difference(path: &str, a: &Value, b: &Value) -> Option<String> {
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| match (x.get(k), y.get(k)) {
                (Some(u), Some(v)) => first_difference(&format!("{path}.{k}"), u, v),
                (u, v) => Some(format!("{path}.{k}: {u:?} != {v:?}")),
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (u, v))| first_difference(&format!("{path}[{i}]"), u, v)),
        (Value::Number(x), Value::Number(y)) if x.is_f64() || y.is_f64() => {
            let (u, v) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (u.to_bits() != v.to_bits()).then(|| format!("{path}: {u:?} != {v:?}"))
        }
        _ => (a != b).then(|| format!("{path}: {a} != {b}")),
    }
}

/// Asserts that two results files hold the same records, timing apart, value by value
/// with an exact parser, and that the lines are the same bytes once `timing` is removed.
fn assert_same_records(a: &Path, b: &Path) {
    assert_exact_float_parser();
    let (ra, rb) = (untimed(a), untimed(b));
    assert_eq!(ra.len(), rb.len(), "{} vs {}", a.display(), b.display());
    for (i, (x, y)) in ra.iter().zip(&rb).enumerate() {
        if let Some(d) = first_difference(&format!("line {}", i + 1), x, y) {
            panic!("{} and {} differ at {d}", a.display(), b.display());
        }
    }
    let bytes = |p: &Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .unwrap()
            .lines()
            .map(|l| l.split(",\"timing\":").next().unwrap().to_string())
            .collect()
    };
    assert_eq!(bytes(a), bytes(b), "untimed bytes differ");
}

/// Lines of a results file with the wall-clock fields removed.
fn untimed(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("timing");
            v
        })
        .collect()
}

const RECORD_FIELDS: &[&str] = &[
    "episode_id",
    "index",
    "scene",
    "episode",
    "seed",
    "command",
    "verb",
    "template",
    "command_style",
    "answer_class",
    "answer_side",
    "retriever",
    "grasper",
    "candidates",
    "chosen",
    "truth",
    "retrieval_top1",
    "retrieval_top2",
    "grasp",
    "grasp_success",
    "end_to_end_success",
    "failure",
    "failure_detail",
    "sim_s",
    "timing",
];

#[test]
fn an_embedding_episode_completes_with_every_field() {
    let out = tmp_dir("e2e");
    let model = handme::model::bundled_model_dir().unwrap();
    let cfg = config(&out, RetrieverSpec::Embedding { model_dir: model }, 1, 1);
    let res = run(&cfg);
    assert_eq!(res.records.len(), 1);
    let text = std::fs::read_to_string(out.join(bench::RESULTS_FILE)).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1);
    let v: Value = serde_json::from_str(lines[0]).unwrap();
    let obj = v.as_object().unwrap();
    for f in RECORD_FIELDS {
        assert!(obj.contains_key(*f), "result line lacks {f}: {v}");
    }
    assert_eq!(obj.len(), RECORD_FIELDS.len(), "unexpected fields in {v}");
    let r: EpisodeRecord = serde_json::from_value(v.clone()).unwrap();
    assert_eq!(r.retriever, "embedding");
    assert_eq!(r.candidates.len(), 3, "the small scene has three objects");
    // Exactly one object affords the verb, and it is recorded as the truth.
    assert_eq!(r.truth.len(), 1);
    assert_eq!(r.candidates.iter().filter(|c| c.affords).count(), 1);
    assert!(r.command.contains(&r.verb));
    // Every visible candidate was scored and has its crop on disk.
    for c in r.candidates.iter().filter(|c| c.visible) {
        assert!(c.score.is_some_and(f64::is_finite));
        let crop = out.join(c.crop.as_ref().unwrap());
        let img = image::open(&crop).unwrap();
        assert_eq!((img.width(), img.height()), (64, 64));
    }
    // A grasp of the chosen object was attempted and scored.
    let g = r.grasp.as_ref().expect("a grasp was attempted");
    assert_eq!(Some(&g.object), r.chosen.as_ref());
    assert_eq!(r.end_to_end_success, r.retrieval_top1 && r.grasp_success);
    assert_eq!(r.failure.is_none(), r.end_to_end_success);
    assert!(r.sim_s > 1.0, "settling and the grasp simulate seconds");
    assert!(r.timing.total_s > 0.0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn same_seed_same_results_with_one_or_two_jobs() {
    let a = tmp_dir("jobs1");
    let b = tmp_dir("jobs2");
    run(&config(&a, RetrieverSpec::Random, 3, 1));
    run(&config(&b, RetrieverSpec::Random, 3, 2));
    let ra = untimed(&a.join(bench::RESULTS_FILE));
    let rb = untimed(&b.join(bench::RESULTS_FILE));
    assert_eq!(ra.len(), 3);
    assert_eq!(ra, rb);
    // Crops are the same bytes too.
    let crop = ra[0]["candidates"][0]["crop"].as_str().unwrap().to_string();
    assert_eq!(
        std::fs::read(a.join(&crop)).unwrap(),
        std::fs::read(b.join(&crop)).unwrap()
    );
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

#[test]
fn a_killed_run_resumed_equals_an_uninterrupted_run() {
    let full = tmp_dir("full");
    run(&config(&full, RetrieverSpec::Oracle, 3, 1));
    read_back_records_are_written_again_as_the_same_bytes(&full);

    let cut = tmp_dir("cut");
    let cut_s = cut.to_string_lossy().to_string();
    let scene = small_scene().to_string_lossy().to_string();
    let args = [
        "bench",
        &scene,
        "--episodes",
        "3",
        "--seed",
        "7",
        "--retriever",
        "oracle",
        "--jobs",
        "1",
        // The uninterrupted run is the library's, with the proxies.
        "--proxies",
        "--out",
        &cut_s,
    ];
    let mut child = Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(args)
        .current_dir(root())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill it as soon as the first episode is on disk.
    let results = cut.join(bench::RESULTS_FILE);
    let t0 = Instant::now();
    loop {
        let n = std::fs::read_to_string(&results)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if n >= 1 || t0.elapsed() > Duration::from_secs(120) {
            break;
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    // SIGKILL: no handler runs, nothing is flushed or cleaned up.
    let _ = child.kill();
    let _ = child.wait();
    let before = untimed(&results).len();
    assert!(
        before < 3,
        "the run was killed before it finished ({before} lines)"
    );
    // An interruption in the middle of a line: the partial line must not count.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&results)
            .unwrap();
        write!(f, "{{\"episode_id\":\"small/00").unwrap();
    }
    let mut resume: Vec<&str> = args.to_vec();
    resume.push("--resume");
    let (code, _, stderr) = handme(&resume);
    assert_eq!(code, 0, "{stderr}");
    // The records kept from before the kill were read back and written again.
    assert_same_records(&results, &full.join(bench::RESULTS_FILE));
    // Resuming with other settings is refused.
    let mut other: Vec<&str> = resume.clone();
    other[5] = "8";
    let (code, _, stderr) = handme(&other);
    assert_eq!(code, 1);
    assert!(stderr.contains("seed"), "{stderr}");
    let _ = std::fs::remove_dir_all(&full);
    let _ = std::fs::remove_dir_all(&cut);
}

/// `read_results` then `results_text` (what resume and merge do) gives back the bytes of a
/// results file, floats whose last digit an inexact parser would change included.
fn read_back_records_are_written_again_as_the_same_bytes(run_dir: &Path) {
    let text = std::fs::read_to_string(run_dir.join(bench::RESULTS_FILE)).unwrap();
    // The episode's simulated seconds (the last field before `timing`) set to HARD_FLOAT.
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let (head, tail) = lines[0].split_once(",\"timing\":").unwrap();
    let at = head.rfind("\"sim_s\":").unwrap() + "\"sim_s\":".len();
    lines[0] = format!("{}{HARD_FLOAT},\"timing\":{tail}", &head[..at]);
    let file = run_dir.join("roundtrip.jsonl");
    std::fs::write(&file, lines.join("\n") + "\n").unwrap();
    let (records, _) = bench::read_results(&file).unwrap();
    assert_eq!(records[0].sim_s.to_string(), HARD_FLOAT);
    assert_eq!(
        bench::results_text(&records).unwrap(),
        std::fs::read_to_string(&file).unwrap(),
        "records read back were written as other bytes"
    );
    std::fs::remove_file(&file).unwrap();
}

/// `handme bench` arguments for the small scene with the oracle, into `out`.
fn oracle_args(out: &str, episodes: &str) -> Vec<String> {
    let scene = small_scene().to_string_lossy().to_string();
    [
        "bench",
        &scene,
        "--episodes",
        episodes,
        "--seed",
        "7",
        "--retriever",
        "oracle",
        "--jobs",
        "1",
        "--out",
        out,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// Waits (up to 120 s) until `path` exists or `child` has exited.
fn wait_for_file(path: &Path, child: &mut std::process::Child) {
    let t0 = Instant::now();
    while !path.exists() && t0.elapsed() < Duration::from_secs(120) {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// One run per folder: a run holds `bench.lock` (its pid and host); a second `bench` into
/// the folder exits 1 naming the first and changes nothing; the lock of a killed run is
/// taken over; a lock of another host is never taken over.
#[test]
fn a_second_run_into_a_busy_folder_is_refused_and_a_killed_runs_lock_taken_over() {
    let out = tmp_dir("lock");
    let out_s = out.to_string_lossy().to_string();
    let lock = out.join(bench::LOCK_FILE);
    let busy = oracle_args(&out_s, "40");
    let mut child = Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(&busy)
        .current_dir(root())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    wait_for_file(&out.join(bench::MANIFEST_FILE), &mut child);
    assert!(
        child.try_wait().unwrap().is_none(),
        "the first run ended early"
    );
    let owner: bench::LockOwner =
        serde_json::from_str(&std::fs::read_to_string(&lock).unwrap()).unwrap();
    assert_eq!(owner.pid, child.id());
    assert_eq!(owner.host, bench::host_name());

    // A second run, fresh or resumed, is refused while the first runs.
    let manifest = std::fs::read(out.join(bench::MANIFEST_FILE)).unwrap();
    for extra in [None, Some("--resume")] {
        let owned = oracle_args(&out_s, "1");
        let mut args: Vec<&str> = owned.iter().map(String::as_str).collect();
        args.extend(extra);
        let (code, _, stderr) = handme(&args);
        assert_eq!(code, 1, "{stderr}");
        assert!(
            stderr.contains(&format!("pid {} on host {}", owner.pid, owner.host))
                && stderr.contains("bench.lock"),
            "{stderr}"
        );
        assert_eq!(
            std::fs::read(out.join(bench::MANIFEST_FILE)).unwrap(),
            manifest
        );
    }
    assert!(
        child.try_wait().unwrap().is_none(),
        "the first run was disturbed"
    );

    // SIGKILL leaves the lock behind; the next run sees its process is gone and takes over.
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(lock.exists(), "a killed run cannot remove its lock");
    let owned = oracle_args(&out_s, "1");
    let args: Vec<&str> = owned.iter().map(String::as_str).collect();
    let (code, _, stderr) = handme(&args);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(untimed(&out.join(bench::RESULTS_FILE)).len(), 1);
    assert!(!lock.exists(), "a finished run removes its lock");

    // A lock of another host: its process cannot be checked from here.
    let elsewhere = bench::LockOwner {
        pid: 1,
        host: "elsewhere.invalid".into(),
    };
    std::fs::write(&lock, serde_json::to_string(&elsewhere).unwrap()).unwrap();
    let (code, _, stderr) = handme(&args);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains("pid 1 on host elsewhere.invalid"),
        "{stderr}"
    );
    assert!(lock.exists());
    let _ = std::fs::remove_dir_all(&out);
}

/// A default `handme bench` where no `XDG_RUNTIME_DIR` is set (a container, a cron job, CI)
/// prints only handme's own lines on stderr: no Vulkan loader or driver noise such as
/// libwayland's `error: XDG_RUNTIME_DIR is invalid or not set in the environment.`.
#[test]
fn bench_without_a_runtime_dir_prints_only_its_own_lines_on_stderr() {
    let out = tmp_dir("stderr");
    let scene = small_scene().to_string_lossy().to_string();
    let out_s = out.to_string_lossy().to_string();
    let output = Command::new(env!("CARGO_BIN_EXE_handme"))
        .args([
            "bench",
            &scene,
            "--episodes",
            "1",
            "--jobs",
            "1",
            "--out",
            &out_s,
        ])
        .current_dir(root())
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(output.status.success(), "{stderr}");
    // Without a terminal handme prints two lines: which classes are real scans, and what it
    // runs and where (no progress bar).
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert!(
        lines.len() == 2
            && lines[0].starts_with("real scans from ")
            && lines[1].starts_with("bench: 1 scene(s), retriever embedding"),
        "stderr has lines that are not handme's:\n{stderr}"
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn shards_are_a_partition_of_the_episodes() {
    let shards: Vec<Shard> = (1..=3)
        .map(|i| Shard::parse(&format!("{i}/3")).unwrap())
        .collect();
    for i in 0..20 {
        assert_eq!(shards.iter().filter(|s| s.contains(i)).count(), 1);
    }
    for bad in ["0/3", "4/3", "1/0", "x/2", "1-2", ""] {
        assert!(Shard::parse(bad).is_err(), "{bad} accepted");
    }
}

#[test]
fn bad_flags_and_scene_paths_exit_1_with_clear_errors() {
    let out = tmp_dir("bad");
    let out_s = out.to_string_lossy().to_string();
    let scene = small_scene().to_string_lossy().to_string();
    let cases: &[(&[&str], &str)] = &[
        (
            &["bench", "no/such/scene.toml", "--out", &out_s],
            "no/such/scene.toml",
        ),
        (
            &["bench", &scene, "--retriever", "clever", "--out", &out_s],
            "--retriever",
        ),
        (
            &["bench", &scene, "--shard", "4/3", "--out", &out_s],
            "--shard",
        ),
        (
            &["bench", &scene, "--episodes", "0", "--out", &out_s],
            "--episodes",
        ),
        (&["bench", &scene, "--jobs", "0", "--out", &out_s], "--jobs"),
        (
            &["bench", &scene, "--episodes", "many", "--out", &out_s],
            "many",
        ),
        (
            &["bench", &scene, "--retriever", "external:", "--out", &out_s],
            "external",
        ),
        (
            &["bench", &scene, "--model", "no/such/model", "--out", &out_s],
            "no/such/model",
        ),
    ];
    for (args, needle) in cases {
        let (code, _, stderr) = handme(args);
        assert_eq!(code, 1, "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
    // A malformed scene names its file and line.
    let bad = root().join("tests/fixtures/cli/out_of_range.toml");
    {
        let (code, _, stderr) = handme(&["bench", &bad.to_string_lossy(), "--out", &out_s]);
        assert_eq!(code, 1, "{stderr}");
        assert!(stderr.contains("out_of_range.toml"), "{stderr}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn merged_shards_equal_the_unsharded_run() {
    let whole = tmp_dir("whole");
    let w = run(&config(&whole, RetrieverSpec::Random, 3, 2));
    let mut dirs = Vec::new();
    for i in 1..=3 {
        let d = tmp_dir(&format!("shard{i}"));
        let mut cfg = config(&d, RetrieverSpec::Random, 3, 1);
        cfg.shard = Some(Shard::parse(&format!("{i}/3")).unwrap());
        let r = run(&cfg);
        assert_eq!(r.records.len(), 1, "shard {i}/3 of 3 episodes");
        dirs.push(d);
    }
    let merged = tmp_dir("merged");
    // A folder that a live run holds is refused (this process's own lock stands for it).
    std::fs::create_dir_all(&merged).unwrap();
    let held = bench::RunLock::acquire(&merged).unwrap();
    let err = bench::merge(&dirs, &merged).unwrap_err();
    assert!(matches!(err, bench::BenchError::Locked { .. }), "{err}");
    assert!(
        !merged.join(bench::RESULTS_FILE).exists(),
        "nothing written"
    );
    drop(held);
    assert!(
        !merged.join(bench::LOCK_FILE).exists(),
        "a dropped lock is removed"
    );
    // Missing a shard is refused.
    let lib_err = bench::merge(&dirs[..2], &merged).unwrap_err().to_string();
    assert!(lib_err.contains("3/3"), "{lib_err}");
    let (_, summary) = bench::merge(&dirs, &merged).unwrap();
    assert_same_records(
        &merged.join(bench::RESULTS_FILE),
        &whole.join(bench::RESULTS_FILE),
    );
    let strip = |s: &bench::Summary| {
        let mut v = serde_json::to_value(s).unwrap();
        for k in ["timing", "episodes_per_s", "environment", "out"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    assert_eq!(strip(&summary), strip(&w.summary));
    // The merged folder has the same files as a run, crops included.
    for f in ["summary.json", "summary.md", "report.html", "run.json"] {
        assert!(merged.join(f).is_file(), "{f} missing");
    }
    for r in &w.records {
        for c in r.candidates.iter().filter_map(|c| c.crop.as_ref()) {
            assert!(merged.join(c).is_file(), "{c} not copied");
        }
    }
    for d in dirs.iter().chain([&whole, &merged]) {
        let _ = std::fs::remove_dir_all(d);
    }
}

fn external(out: &Path, policy: &str, episodes: usize, timeout_s: f64) -> bench::RunOutput {
    let mut cfg = config(
        out,
        RetrieverSpec::External {
            command: format!("python3 {policy}"),
        },
        episodes,
        1,
    );
    cfg.policy_timeout_s = timeout_s;
    run(&cfg)
}

#[test]
fn the_example_policy_runs_the_benchmark() {
    let out = tmp_dir("example");
    let policy = root().join("examples/policy.py");
    let r = external(&out, &policy.to_string_lossy(), 2, 20.0);
    assert_eq!(r.records.len(), 2);
    for rec in &r.records {
        assert!(rec.retriever.starts_with("external:"));
        assert!(
            !matches!(
                rec.failure.map(EpisodeFailure::as_str),
                Some("policy_error" | "policy_timeout")
            ),
            "{:?}: {}",
            rec.failure,
            rec.failure_detail
        );
        assert!(
            rec.candidates
                .iter()
                .filter(|c| c.visible)
                .all(|c| c.score.is_some())
        );
        assert!(rec.grasp.is_some());
    }
    // External policies get the frames too.
    assert!(out.join("episodes/small/0000/rgb.png").is_file());
    assert!(out.join("episodes/small/0000/depth.png").is_file());
    assert_eq!(r.policy_restarts, 0);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn broken_policies_fail_only_their_episodes_with_the_right_reason() {
    let fixtures = root().join("tests/fixtures/policies");
    for (policy, reason, timeout_s) in [
        ("crash.py", "policy_error", 20.0),
        ("garbage.py", "policy_error", 20.0),
        ("hang.py", "policy_timeout", 1.5),
    ] {
        let out = tmp_dir(&format!("broken-{policy}"));
        let r = external(&out, &fixtures.join(policy).to_string_lossy(), 2, timeout_s);
        assert_eq!(r.records.len(), 2, "{policy}: the run went on");
        for rec in &r.records {
            assert_eq!(
                rec.failure.map(EpisodeFailure::as_str),
                Some(reason),
                "{policy}: {}",
                rec.failure_detail
            );
            assert!(rec.grasp.is_none(), "{policy}: no grasp without a choice");
            assert!(!rec.end_to_end_success);
        }
        assert!(
            r.summary.failures.get(reason).copied() == Some(2),
            "{policy}"
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn a_policy_that_crashes_on_one_episode_is_restarted_for_the_next() {
    let out = tmp_dir("flaky");
    let policy = root().join("tests/fixtures/policies/flaky.py");
    let r = external(
        &out,
        &format!("{} small/0001", policy.to_string_lossy()),
        3,
        20.0,
    );
    let failures: Vec<Option<&str>> = r
        .records
        .iter()
        .map(|r| r.failure.map(EpisodeFailure::as_str))
        .collect();
    assert_eq!(failures[1], Some("policy_error"), "{failures:?}");
    for k in [0, 2] {
        assert_ne!(failures[k], Some("policy_error"), "{failures:?}");
        // flaky.py scores c0 highest.
        let first_visible = r.records[k].candidates.iter().find(|c| c.visible).unwrap();
        assert_eq!(r.records[k].chosen.as_ref(), Some(&first_visible.name));
    }
    assert_eq!(r.policy_restarts, 1);
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn planned_episodes_follow_the_candidate_rule_with_fetchable_answers() {
    let lib = ObjectLibrary::bundled().unwrap();
    let mut cfg = BenchConfig::defaults(tmp_dir("plan")).unwrap();
    cfg.episodes_per_scene = Some(60);
    let suite = bench::load_suite(&cfg, &lib).unwrap();
    assert_eq!(suite.episodes.len(), 60 * suite.scenes.len());
    let mut verbs = std::collections::BTreeSet::new();
    for (i, e) in suite.episodes.iter().enumerate() {
        assert_eq!(e.index, i);
        let scene = &suite.scenes[e.scene_index];
        let mut classes: Vec<String> = scene
            .objects
            .placed
            .iter()
            .map(|p| p.class.clone())
            .collect();
        classes.extend(e.sampled_classes.iter().cloned());
        let n = scene.objects.placed.len() + scene.objects.sample.as_ref().map_or(0, |s| s.count);
        assert_eq!(classes.len(), n, "{}: every object is placed", e.episode_id);
        let pos: Vec<&String> = classes
            .iter()
            .filter(|c| lib.get(c).unwrap().verbs.contains(&e.verb))
            .collect();
        match scene.episodes.candidates {
            handme::scene::Candidates::ExactlyOne => assert_eq!(pos.len(), 1, "{}", e.episode_id),
            handme::scene::Candidates::OneOrMore => assert!(!pos.is_empty(), "{}", e.episode_id),
        }
        for c in &pos {
            assert!(
                lib.get(c).unwrap().graspable,
                "{}: {c} affords {} but is ungraspable",
                e.episode_id,
                e.verb
            );
        }
        assert!(e.command.contains(&e.verb), "{}", e.command);
        if scene.episodes.command_style == handme::scene::CommandStyle::NounAndVerb {
            assert!(
                pos.iter().any(|c| lib
                    .get(c)
                    .unwrap()
                    .nouns
                    .iter()
                    .any(|n| e.command.contains(n.as_str()))),
                "{}: {} names none of {pos:?}",
                e.episode_id,
                e.command
            );
        }
        // The bundled scenes ask in the held-out phrasings.
        let held = handme::lang::templates(
            match scene.episodes.command_style {
                handme::scene::CommandStyle::VerbOnly => handme::lang::TemplateKind::VerbOnly,
                handme::scene::CommandStyle::NounAndVerb => handme::lang::TemplateKind::NounAndVerb,
            },
            handme::lang::TemplateRole::HeldOut,
        );
        assert!(held.contains(&e.template.as_str()), "{}", e.template);
        // By default every object that affords the verb is of a test class.
        let split = cfg.split.as_ref().unwrap();
        for c in &pos {
            assert_eq!(
                split.side(c),
                Some(handme::model::Side::Test),
                "{}: {c}",
                e.episode_id
            );
        }
        assert_eq!(e.answer_side, Some(handme::model::Side::Test));
        assert!(pos.contains(&&e.answer_class), "{}", e.episode_id);
        verbs.insert(e.verb.clone());
    }
    assert!(
        verbs.len() >= 10,
        "only {} verbs asked: {verbs:?}",
        verbs.len()
    );
    // Planning is a function of the seed: the same list again, another list for another seed.
    let again = bench::load_suite(&cfg, &lib).unwrap();
    assert_eq!(again.episodes, suite.episodes);
    cfg.seed = 1;
    let other = bench::load_suite(&cfg, &lib).unwrap();
    assert_ne!(other.episodes, suite.episodes);
    // Seen classes only, and both mixed: every episode names its answer's side.
    cfg.answers = bench::Answers::Train;
    let seen = bench::load_suite(&cfg, &lib).unwrap();
    assert!(
        seen.episodes
            .iter()
            .all(|e| e.answer_side == Some(handme::model::Side::Train))
    );
    cfg.answers = bench::Answers::Any;
    let mixed = bench::load_suite(&cfg, &lib).unwrap();
    let sides: std::collections::BTreeSet<_> =
        mixed.episodes.iter().map(|e| e.answer_side).collect();
    assert!(
        sides.contains(&Some(handme::model::Side::Train)),
        "{sides:?}"
    );
    assert!(
        sides.contains(&Some(handme::model::Side::Test)),
        "{sides:?}"
    );
    // A scene with no class of the side to ask for is left out, named, not run.
    cfg.answers = bench::Answers::Val;
    cfg.scenes = vec![root().join("scenes/workshop_bench.toml"), small_scene()];
    let val = bench::load_suite(&cfg, &lib).unwrap();
    assert!(
        val.manifest.skipped_scenes.contains_key("workshop_bench"),
        "{:?}",
        val.manifest
    );
    assert!(val.episodes.iter().all(|e| e.scene == "small"));
    cfg.scenes = vec![root().join("scenes/workshop_bench.toml")];
    let err = bench::load_suite(&cfg, &lib).err().unwrap().to_string();
    assert!(
        err.contains("--answers") && err.contains("workshop_bench"),
        "{err}"
    );
}

/// By default the episodes use the bundled real scans of the classes that have one (named
/// in `run.json`, `summary.json` and each candidate's record), and a resume with
/// `--proxies` is refused because the objects would differ.
#[test]
fn bench_uses_the_bundled_scans_by_default() {
    let out = tmp_dir("scans");
    let out_s = out.to_string_lossy().to_string();
    let scene = small_scene().to_string_lossy().to_string();
    let args = [
        "bench",
        &scene,
        "--episodes",
        "2",
        "--retriever",
        "oracle",
        "--jobs",
        "1",
        "--json",
        "--out",
        &out_s,
    ];
    let (code, json, stderr) = handme(&args);
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("real scans from"), "{stderr}");
    assert_eq!(json["episodes"], 2, "{json}");
    let manifest = bench::Manifest::load(&out).unwrap();
    let bundled = crate::common::ycb_assets().join("ycb");
    for (id, ycb) in [
        ("mug", "025_mug"),
        ("banana", "011_banana"),
        ("tomato_soup_can", "005_tomato_soup_can"),
        ("scissors", "037_scissors"),
        ("hammer", "048_hammer"),
    ] {
        let s = manifest.scans.iter().find(|s| s.class == id);
        let s = s.unwrap_or_else(|| panic!("{id} not in {:?}", manifest.scans));
        assert_eq!(s.ycb, ycb);
        assert!(s.dir.ends_with(ycb) && s.dir.starts_with(&bundled), "{s:?}");
        assert!(s.dir.join("textured.obj").is_file(), "{s:?}");
    }
    assert_eq!(
        json["config"]["scans"].as_array().map(Vec::len),
        Some(manifest.scans.len())
    );
    // Every candidate of a class with a scan names it; the others are proxies.
    let records = untimed(&out.join(bench::RESULTS_FILE));
    let mut scanned = 0;
    for c in records
        .iter()
        .flat_map(|r| r["candidates"].as_array().unwrap())
    {
        let expected = manifest.scans.iter().find(|s| s.class == c["class_id"]);
        let scan = c["scan"].as_str();
        assert_eq!(scan, expected.map(|s| s.ycb.as_str()), "{c}");
        scanned += usize::from(scan.is_some());
    }
    assert!(scanned > 0, "no candidate was a scan");
    // The scans were drawn at the default level of detail, which is recorded too.
    assert_eq!(manifest.lod_error_m, 0.0002, "{manifest:?}");
    assert_eq!(records.len(), 2);
    let exact: Vec<&str> = args
        .iter()
        .copied()
        .chain(["--resume", "--lod-error-mm", "0"])
        .collect();
    let (code, _, stderr) = handme(&exact);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("lod_error_m"), "{stderr}");
    // With --proxies the objects are the proxies: not the same run.
    let proxies: Vec<&str> = args
        .iter()
        .copied()
        .chain(["--resume", "--proxies"])
        .collect();
    let (code, _, stderr) = handme(&proxies);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("scans"), "{stderr}");
    let _ = std::fs::remove_dir_all(&out);
}

/// An episode whose answer is out of view fails as `target_not_visible` (not `wrong_object`,
/// which blames the retriever), and still records the grasp of what the policy chose.
#[test]
fn a_target_out_of_view_fails_as_not_visible() {
    let out = tmp_dir("hidden");
    let mut cfg = config(&out, RetrieverSpec::Oracle, 6, 1);
    cfg.scenes = vec![root().join("tests/fixtures/bench/hidden_target.toml")];
    // Visibility, not the split: the mug and the scissors are both training classes.
    cfg.answers = bench::Answers::Any;
    let res = run(&cfg);
    assert_eq!(res.records.len(), 6);
    let mut hidden = 0;
    for r in &res.records {
        let seen: Vec<&str> = r
            .candidates
            .iter()
            .filter(|c| c.visible)
            .map(|c| c.class_id.as_str())
            .collect();
        assert_eq!(seen, ["scissors"], "only the scissors are in view: {r:?}");
        if r.candidates.iter().any(|c| c.affords && c.visible) {
            assert_ne!(
                r.failure.map(EpisodeFailure::as_str),
                Some("target_not_visible"),
                "{r:?}"
            );
            continue;
        }
        hidden += 1;
        assert_ne!(r.verb, "cut", "the scissors in view answer \"cut\"");
        assert!(!r.retrieval_top1 && !r.end_to_end_success);
        assert_eq!(
            r.failure.map(EpisodeFailure::as_str),
            Some("target_not_visible"),
            "{r:?}"
        );
        assert!(
            r.failure_detail.contains("mug") && r.failure_detail.contains(&r.verb),
            "{}",
            r.failure_detail
        );
        assert_eq!(r.chosen.as_deref(), Some(r.candidates[0].name.as_str()));
        assert!(r.grasp.is_some(), "the chosen object was still grasped");
    }
    assert!(hidden > 0, "some episode asks for the mug's verbs");
    let _ = std::fs::remove_dir_all(&out);
}

/// The oracle is the one retriever given the ground truth, through its own table
/// (`GroundTruth`, which `run_episode` fills): without it the oracle fails the episode
/// rather than guess.
#[test]
fn the_oracle_reads_the_truth_from_its_own_table() {
    use handme::bench::{Candidate, GroundTruth, Observation, OracleRetriever, Retriever};
    let cand = |name: &str| Candidate {
        name: name.to_string(),
        instance_id: 16,
        crop: image::RgbImage::new(4, 4),
        crop_png: PathBuf::from("c.png"),
        box_px: [0, 0, 4],
        visible_px: 16,
        occluded_fraction: 0.0,
        flagged_low_visibility: false,
    };
    let obs = Observation {
        episode_id: "small/0000".into(),
        command: "Hand me something to cut".into(),
        candidates: vec![cand("mug_0"), cand("knife_1"), cand("banana_2")],
        camera: Value::Null,
        rgb_png: None,
        depth_png: None,
    };
    let truth = GroundTruth::new();
    let mut oracle = OracleRetriever::new(truth.clone());
    let err = oracle.score(&obs).unwrap_err();
    assert_eq!(err.reason(), EpisodeFailure::PolicyError);
    assert!(err.to_string().contains("small/0000"), "{err}");
    let affords = [("mug_0", false), ("knife_1", true), ("banana_2", false)];
    truth.set("small/0000", affords.map(|(n, a)| (n.to_string(), a)));
    assert_eq!(oracle.score(&obs).unwrap(), [0.0, 1.0, 0.0]);
    // Each episode's truth is read once.
    assert!(oracle.score(&obs).is_err());
}

/// README's table of failure reasons is exactly `EpisodeFailure` (whose JSON names serde
/// derives from the enum), `grasp_error` included; the grasp's own reasons are among them.
#[test]
fn readme_lists_every_failure_reason() {
    let names: std::collections::BTreeSet<&str> =
        EpisodeFailure::ALL.iter().map(|f| f.as_str()).collect();
    assert_eq!(names.len(), EpisodeFailure::ALL.len());
    // serde's own list of the enum's variants (its error for an unknown one).
    let err = serde_json::from_str::<EpisodeFailure>("\"?\"")
        .unwrap_err()
        .to_string();
    let serde_names: std::collections::BTreeSet<&str> = err
        .split("expected one of")
        .nth(1)
        .expect(&err)
        .split('`')
        .skip(1)
        .step_by(2)
        .collect();
    assert_eq!(serde_names, names, "EpisodeFailure::ALL misses a variant");
    for f in EpisodeFailure::ALL {
        let json = serde_json::to_string(&f).unwrap();
        assert_eq!(json, format!("\"{f}\""));
        assert_eq!(serde_json::from_str::<EpisodeFailure>(&json).unwrap(), f);
    }
    use handme::grasp::FailureReason as R;
    for g in [
        R::NoGraspCandidate,
        R::IkFailed,
        R::PlanFailed,
        R::Collision,
        R::Slipped,
        R::Dropped,
        R::SimUnstable,
    ] {
        assert_eq!(EpisodeFailure::from(g).as_str(), g.as_str());
    }
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let section = readme
        .split("### Failure reasons")
        .nth(1)
        .and_then(|s| s.split("\n#").next())
        .expect("README has a Failure reasons section");
    let listed: Vec<&str> = section
        .lines()
        .filter_map(|l| l.strip_prefix("| `"))
        .filter_map(|l| l.split('`').next())
        .collect();
    let listed_set: std::collections::BTreeSet<&str> = listed.iter().copied().collect();
    assert_eq!(listed.len(), listed_set.len(), "a reason listed twice");
    assert_eq!(listed_set, names, "README's failure reasons");
}

/// `--answers val` on a scene with no validation class to ask for: the scene is left out,
/// said on stderr and in summary.md, and the run goes on with the others.
#[test]
fn a_scene_without_answers_of_the_side_is_left_out_and_said() {
    let out = tmp_dir("answers-val");
    let out_s = out.to_string_lossy().to_string();
    // The workshop's pool holds no class of the official split's `val` side.
    let workshop = root().join("scenes/workshop_bench.toml");
    let small = small_scene();
    let (code, json, stderr) = handme(&[
        "bench",
        &workshop.to_string_lossy(),
        &small.to_string_lossy(),
        "--answers",
        "val",
        "--episodes",
        "1",
        "--retriever",
        "random",
        "--jobs",
        "1",
        "--out",
        &out_s,
        "--json",
    ]);
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(json["episodes"], 1, "only the small scene ran");
    assert!(stderr.contains("scene workshop_bench left out"), "{stderr}");
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("scene `workshop_bench` left out"), "{md}");
    assert_eq!(json["by_answer_side"]["val"]["episodes"], 1);
    let _ = std::fs::remove_dir_all(&out);
}
