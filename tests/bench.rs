//! The benchmark: episodes end to end, determinism across jobs, shards and merge, resume
//! after a kill, policies, and bad input to `handme bench`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use handme::assets::ObjectLibrary;
use handme::bench::{self, BenchConfig, EpisodeRecord, RetrieverSpec, Shard};
use serde_json::Value;

use crate::common::root;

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

fn handme(args: &[&str]) -> (i32, Value, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_handme"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("the handme binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let json = serde_json::from_str(stdout.trim()).unwrap_or(Value::Null);
    (out.status.code().unwrap_or(-1), json, stderr)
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
    let model = bench::default_model_dir();
    let cfg = config(
        &out,
        RetrieverSpec::Embedding { model_dir: model },
        1,
        1,
    );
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
    let rec: EpisodeRecord = serde_json::from_value(ra[0].clone()).unwrap();
    let crop = rec.candidates[0].crop.clone().unwrap();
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
    let _ = child.kill();
    let _ = child.wait();
    let before = untimed(&results).len();
    assert!(before < 3, "the run was killed before it finished ({before} lines)");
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
    assert_eq!(
        untimed(&results),
        untimed(&full.join(bench::RESULTS_FILE)),
        "resumed run differs from the uninterrupted one"
    );
    // Resuming with other settings is refused.
    let mut other: Vec<&str> = resume.clone();
    other[6] = "8";
    let (code, _, stderr) = handme(&other);
    assert_eq!(code, 1);
    assert!(stderr.contains("seed"), "{stderr}");
    let _ = std::fs::remove_dir_all(&full);
    let _ = std::fs::remove_dir_all(&cut);
}

#[test]
fn shards_are_a_partition_of_the_episodes() {
    let shards: Vec<Shard> = (1..=3).map(|i| Shard::parse(&format!("{i}/3")).unwrap()).collect();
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
        (&["bench", "no/such/scene.toml", "--out", &out_s], "no/such/scene.toml"),
        (&["bench", &scene, "--retriever", "clever", "--out", &out_s], "--retriever"),
        (&["bench", &scene, "--shard", "4/3", "--out", &out_s], "--shard"),
        (&["bench", &scene, "--episodes", "0", "--out", &out_s], "--episodes"),
        (&["bench", &scene, "--jobs", "0", "--out", &out_s], "--jobs"),
        (&["bench", &scene, "--episodes", "many", "--out", &out_s], "many"),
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
