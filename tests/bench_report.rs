//! Benchmark metrics and reports: Wilson intervals, the summary's counts and breakdowns,
//! order independence, `summary.md`, and the self-contained `report.html`.

use std::path::{Path, PathBuf};

use handme::bench::{
    CandidateRecord, EpisodeRecord, GraspRecord, RunInfo, Summary, Timing, summarize,
    summary_markdown, wilson_interval, write_report_html, write_summary_files,
};

/// A scratch folder for one test, emptied first.
fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("handme-bench-report-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("create scratch dir");
    dir
}

/// A failure reason (an `EpisodeFailure` or a grasp's `FailureReason`) from its JSON name.
fn parse_reason<T: serde::de::DeserializeOwned>(name: &str) -> T {
    serde_json::from_value(serde_json::Value::String(name.to_string()))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn cand(
    name: &str,
    class: &str,
    affords: bool,
    score: Option<f64>,
    crop: Option<&str>,
) -> CandidateRecord {
    CandidateRecord {
        name: name.to_string(),
        class_id: class.to_string(),
        scan: None,
        affords,
        visible: score.is_some(),
        score,
        visible_px: if score.is_some() { 900 } else { 0 },
        occluded_fraction: 0.1,
        flagged_low_visibility: false,
        crop: crop.map(str::to_string),
    }
}

fn grasp(object: &str, class: &str, failure: Option<&str>) -> GraspRecord {
    GraspRecord {
        object: object.to_string(),
        class_id: class.to_string(),
        success: failure.is_none(),
        failure: failure.map(parse_reason),
        lift_m: if failure.is_none() { 0.15 } else { 0.01 },
        lowest_above_table_m: 0.12,
        sim_s: 3.0,
        candidates: 12,
        candidate_rank: Some(0),
        approach: Some("top_down".to_string()),
        finger_contacts: [true, failure.is_none()],
        tracking_error_max_rad: 0.01,
        knocked_off: vec![],
        detail: failure.map_or(String::new(), |f| format!("grasp failed: {f}")),
    }
}

/// One episode: `chosen` is an index into `cands` (or none); the grasp outcome is
/// `grasp_failure` (`None` = success) when `attempt`.
#[allow(clippy::too_many_arguments)]
fn episode(
    index: usize,
    scene: &str,
    verb: &str,
    command: &str,
    cands: Vec<CandidateRecord>,
    chosen: Option<usize>,
    attempt: bool,
    grasp_failure: Option<&str>,
    failure: Option<&str>,
    total_s: f64,
) -> EpisodeRecord {
    let chosen_c = chosen.map(|i| cands[i].clone());
    let top1 = chosen_c.as_ref().is_some_and(|c| c.affords);
    let mut scored: Vec<&CandidateRecord> = cands.iter().filter(|c| c.score.is_some()).collect();
    scored.sort_by(|a, b| b.score.unwrap_or(0.0).total_cmp(&a.score.unwrap_or(0.0)));
    let top2 = scored.iter().take(2).any(|c| c.affords);
    let g = if attempt {
        chosen_c
            .as_ref()
            .map(|c| grasp(&c.name, &c.class_id, grasp_failure))
    } else {
        None
    };
    let grasp_success = g.as_ref().is_some_and(|g| g.success);
    let truth = cands
        .iter()
        .filter(|c| c.affords)
        .map(|c| c.name.clone())
        .collect();
    EpisodeRecord {
        episode_id: format!("{scene}/{index:04}"),
        index,
        scene: scene.to_string(),
        episode: index,
        seed: 1000 + index as u64,
        command: command.to_string(),
        verb: verb.to_string(),
        template: "hand me something to {verb}".to_string(),
        command_style: "verb-only".to_string(),
        answer_class: cands
            .iter()
            .find(|c| c.affords)
            .map_or(String::new(), |c| c.class_id.clone()),
        answer_side: Some(if index.is_multiple_of(2) {
            handme::model::Side::Test
        } else {
            handme::model::Side::Train
        }),
        retriever: "oracle".to_string(),
        grasper: "scripted".to_string(),
        candidates: cands,
        chosen: chosen_c.map(|c| c.name),
        truth,
        retrieval_top1: top1,
        retrieval_top2: top2,
        grasp: g,
        grasp_success,
        end_to_end_success: top1 && grasp_success,
        failure: failure.map(parse_reason),
        failure_detail: failure.map_or(String::new(), |f| format!("because {f}")),
        sim_s: 4.0,
        timing: Timing {
            setup_s: 0.5 * total_s,
            render_s: 0.1 * total_s,
            retrieve_s: 0.05 * total_s,
            plan_s: 0.15 * total_s,
            execute_s: 0.2 * total_s,
            total_s,
        },
    }
}

/// Six episodes over two scenes and three verbs with every kind of outcome.
fn records() -> Vec<EpisodeRecord> {
    let crop = |i: usize, k: usize| format!("crops/kitchen/{i:04}/c{k}.png");
    vec![
        // 0: cut, right object, grasped.
        episode(
            0,
            "kitchen",
            "cut",
            "hand me something to cut",
            vec![
                cand("knife_0", "knife", true, Some(0.9), Some(&crop(0, 0))),
                cand("mug_1", "mug", false, Some(0.2), Some(&crop(0, 1))),
            ],
            Some(0),
            true,
            None,
            None,
            2.0,
        ),
        // 1: cut, wrong object, grasped (wrong_object); truth second (top-2 right).
        episode(
            1,
            "kitchen",
            "cut",
            "I need to <script>alert(1)</script> cut",
            vec![
                cand("knife_0", "knife", true, Some(0.4), Some(&crop(1, 0))),
                cand(
                    "mug_1",
                    "mug",
                    false,
                    Some(0.6),
                    Some("crops/kitchen/0001/missing.png"),
                ),
            ],
            Some(1),
            true,
            None,
            Some("wrong_object"),
            4.0,
        ),
        // 2: pour, right object, slipped.
        episode(
            2,
            "kitchen",
            "pour",
            "something to pour with",
            vec![
                cand("pitcher_0", "pitcher", true, Some(0.8), None),
                cand("mug_1", "mug", true, Some(0.7), None),
                cand("knife_2", "knife", false, None, None),
            ],
            Some(0),
            true,
            Some("slipped"),
            Some("slipped"),
            6.0,
        ),
        // 3: pour, nothing visible.
        episode(
            3,
            "workshop",
            "pour",
            "something to pour with",
            vec![cand("mug_0", "mug", true, None, None)],
            None,
            false,
            None,
            Some("no_visible_candidates"),
            1.0,
        ),
        // 4: hammer, right object, ik failed.
        episode(
            4,
            "workshop",
            "hammer",
            "hand me something to hammer",
            vec![
                cand("hammer_0", "hammer", true, Some(0.95), None),
                cand("mug_1", "mug", false, Some(0.1), None),
            ],
            Some(0),
            true,
            Some("ik_failed"),
            Some("ik_failed"),
            3.0,
        ),
        // 5: hammer, right object, grasped.
        episode(
            5,
            "workshop",
            "hammer",
            "hand me something to hammer",
            vec![
                cand("hammer_0", "hammer", true, Some(0.85), None),
                cand("mug_1", "mug", false, Some(0.3), None),
            ],
            Some(0),
            true,
            None,
            None,
            5.0,
        ),
    ]
}

fn run_info() -> RunInfo {
    RunInfo {
        out: "runs/test".to_string(),
        wall_s: 10.0,
        environment: serde_json::json!({"host": "test"}),
        config: serde_json::json!({"episodes": 6, "seed": 7}),
        retriever: "oracle".to_string(),
        grasper: "scripted".to_string(),
        seed: 7,
    }
}

/// A small valid PNG.
fn write_png(path: &Path, rgb: [u8; 3]) {
    std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
    image::RgbImage::from_pixel(8, 8, image::Rgb(rgb))
        .save(path)
        .expect("write png");
}

#[test]
fn wilson_matches_known_values() {
    let tol = 1e-4;
    let close = |got: [f64; 2], want: [f64; 2]| {
        assert!(
            (got[0] - want[0]).abs() < tol && (got[1] - want[1]).abs() < tol,
            "got {got:?}, want {want:?}"
        );
    };
    close(wilson_interval(8, 10), [0.4902, 0.9433]);
    close(wilson_interval(1, 2), [0.0945, 0.9055]);
    close(wilson_interval(45, 100), [0.3561, 0.5476]);
    close(wilson_interval(0, 10), [0.0, 0.2775]);
    close(wilson_interval(10, 10), [0.7225, 1.0]);
    assert_eq!(wilson_interval(0, 0), [0.0, 1.0]);
    // Exact bounds at the ends, so a perfect score reads as 100%.
    assert_eq!(wilson_interval(10, 10)[1], 1.0);
    assert_eq!(wilson_interval(0, 10)[0], 0.0);
    // More trials at the same rate narrow the interval.
    let w = |ci: [f64; 2]| ci[1] - ci[0];
    assert!(w(wilson_interval(80, 100)) < w(wilson_interval(8, 10)));
}

#[test]
fn summary_counts_and_breakdowns() {
    let s = summarize(&records(), &run_info());
    assert_eq!(s.episodes, 6);
    // Top-1 right: 0, 2, 4, 5. Top-2 right: every episode with a scored truth (not 3).
    assert_eq!(s.retrieval_correct, 4);
    assert_eq!(s.retrieval_top2_correct, 5);
    assert!((s.retrieval_top1 - 4.0 / 6.0).abs() < 1e-12);
    assert!((s.retrieval_top2 - 5.0 / 6.0).abs() < 1e-12);
    assert_eq!(s.retrieval_top1_ci95, wilson_interval(4, 6));
    // Grasps attempted in 0, 1, 2, 4, 5; succeeded in 0, 1, 5.
    assert_eq!((s.grasp_attempts, s.grasp_successes), (5, 3));
    assert!((s.grasp_success - 0.6).abs() < 1e-12);
    assert_eq!(s.grasp_success_ci95, wilson_interval(3, 5));
    assert_eq!(s.end_to_end_successes, 2);
    assert!((s.end_to_end_success - 2.0 / 6.0).abs() < 1e-12);
    assert_eq!(s.out, "runs/test");
    assert_eq!(
        (s.retriever.as_str(), s.grasper.as_str(), s.seed),
        ("oracle", "scripted", 7)
    );

    let failures: Vec<(&str, usize)> = s.failures.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    assert_eq!(
        failures,
        [
            ("ik_failed", 1),
            ("no_visible_candidates", 1),
            ("slipped", 1),
            ("wrong_object", 1)
        ]
    );
    let grasp_failures: Vec<(&str, usize)> = s
        .grasp_failures
        .iter()
        .map(|(k, v)| (k.as_str(), *v))
        .collect();
    assert_eq!(grasp_failures, [("ik_failed", 1), ("slipped", 1)]);

    let verbs: Vec<&str> = s.by_verb.keys().map(String::as_str).collect();
    assert_eq!(verbs, ["cut", "hammer", "pour"]);
    let cut = &s.by_verb["cut"];
    assert_eq!(
        (
            cut.episodes,
            cut.retrieval_correct,
            cut.retrieval_top2_correct
        ),
        (2, 1, 2)
    );
    assert_eq!(
        (
            cut.grasp_attempts,
            cut.grasp_successes,
            cut.end_to_end_successes
        ),
        (2, 2, 1)
    );
    let pour = &s.by_verb["pour"];
    assert_eq!(
        (pour.episodes, pour.grasp_attempts, pour.grasp_successes),
        (2, 1, 0)
    );
    assert_eq!(pour.end_to_end_success_ci95, wilson_interval(0, 2));

    // Truth classes: knife (0, 1), mug+pitcher (2), mug (3), hammer (4, 5).
    let classes: Vec<(&str, usize)> = s
        .by_class
        .iter()
        .map(|(k, v)| (k.as_str(), v.episodes))
        .collect();
    assert_eq!(
        classes,
        [("hammer", 2), ("knife", 2), ("mug", 1), ("mug+pitcher", 1)]
    );
    assert_eq!(s.by_class["hammer"].end_to_end_successes, 1);
    assert_eq!(s.by_class["knife"].retrieval_correct, 1);

    // Grasped classes: knife (0), mug (1), pitcher (2, slipped), hammer (4 ik, 5).
    let g = &s.grasp_by_class;
    assert_eq!((g["hammer"].attempts, g["hammer"].successes), (2, 1));
    assert_eq!(g["hammer"].failures.get("ik_failed"), Some(&1));
    assert_eq!((g["mug"].attempts, g["mug"].successes), (1, 1));
    assert_eq!((g["pitcher"].attempts, g["pitcher"].successes), (1, 0));
    assert_eq!(g["pitcher"].grasp_success_ci95, wilson_interval(0, 1));
    assert_eq!(g.len(), 4);

    assert_eq!(s.by_scene["kitchen"].episodes, 3);
    assert_eq!(s.by_scene["workshop"].episodes, 3);
    assert_eq!(s.by_scene["workshop"].grasp_attempts, 2);

    // Timing: totals 2, 4, 6, 1, 3, 5 s → median 3.5, mean 3.5; setup is half of each.
    let t = &s.timing;
    let tol = 1e-9;
    assert!((t.total.median_s - 3.5).abs() < tol, "{}", t.total.median_s);
    assert!((t.total.mean_s - 3.5).abs() < tol);
    assert!((t.total.p95_s - 5.75).abs() < tol, "{}", t.total.p95_s);
    assert!((t.total.share - 1.0).abs() < tol);
    assert!((t.setup.share - 0.5).abs() < tol);
    assert!((t.setup.median_s - 1.75).abs() < tol);
    assert!((t.sim_s_total - 24.0).abs() < tol);
    // sim / (setup + execute) = 24 / (0.7 * 21).
    assert!((t.sim_to_wall - 24.0 / (0.7 * 21.0)).abs() < 1e-9);
    assert!((s.episodes_per_s - 0.6).abs() < tol);
    assert_eq!(t.episodes_per_s, s.episodes_per_s);
}

#[test]
fn summary_of_nothing_has_full_intervals() {
    let s = summarize(&[], &run_info());
    assert_eq!(s.episodes, 0);
    assert_eq!(s.retrieval_top1, 0.0);
    assert_eq!(s.grasp_success_ci95, [0.0, 1.0]);
    assert_eq!(s.end_to_end_success_ci95, [0.0, 1.0]);
    assert!(s.by_verb.is_empty() && s.failures.is_empty());
    assert_eq!(s.timing.total.median_s, 0.0);
    // It still serialises (no NaN) and reads back.
    let json = serde_json::to_string(&s).expect("serialise");
    let back: Summary = serde_json::from_str(&json).expect("read back");
    assert_eq!(back, s);
}

/// The summary with the fields that may vary between runs blanked.
fn stable_part(mut s: Summary) -> Summary {
    s.timing = Default::default();
    s.episodes_per_s = 0.0;
    s.environment = serde_json::Value::Null;
    s.out = String::new();
    s
}

#[test]
fn answer_sides_sum_to_the_run_and_cluster_intervals_are_seeded() {
    let recs = records();
    let s = summarize(&recs, &run_info());
    let sides: Vec<&String> = s.by_answer_side.keys().collect();
    assert_eq!(sides, ["test", "train"]);
    let sum = |f: fn(&handme::bench::SideStats) -> usize| -> usize {
        s.by_answer_side.values().map(f).sum()
    };
    assert_eq!(sum(|v| v.stats.episodes), s.episodes);
    assert_eq!(sum(|v| v.stats.retrieval_correct), s.retrieval_correct);
    assert_eq!(
        sum(|v| v.stats.retrieval_top2_correct),
        s.retrieval_top2_correct
    );
    assert_eq!(
        sum(|v| v.stats.end_to_end_successes),
        s.end_to_end_successes
    );
    assert_eq!(sum(|v| v.stats.grasp_attempts), s.grasp_attempts);
    for v in s.by_answer_side.values() {
        let ci = v.cluster.retrieval_top1_ci95;
        assert!(0.0 <= ci[0] && ci[0] <= ci[1] && ci[1] <= 1.0, "{ci:?}");
        assert_eq!(v.cluster.resamples, 2000);
    }
    // Rows are printed in summary.md beside the whole run.
    let md = handme::bench::summary_markdown(&s);
    assert!(md.contains("By side of the answer's class"), "{md}");
    assert!(
        md.contains("| test ") && md.contains("| train ") && md.contains("| all "),
        "{md}"
    );

    // The bootstrap: seeded, within the range of the clusters' own rates, and wider than
    // nothing when clusters disagree.
    let clusters = [(10, 10, 9), (10, 0, 0), (10, 5, 5), (10, 8, 6)];
    let a = handme::bench::cluster_bootstrap(&clusters, 2000);
    assert_eq!(a, handme::bench::cluster_bootstrap(&clusters, 2000));
    assert_eq!(a.clusters, 4);
    let [lo, hi] = a.retrieval_top1_ci95;
    assert!(
        lo >= 0.0 && hi <= 1.0 && lo < 0.575 && 0.575 < hi,
        "{lo} {hi}"
    );
    assert!(
        hi - lo > 0.2,
        "classes that disagree give a wide interval: {lo} {hi}"
    );
    let same = [(10, 5, 5), (10, 5, 5), (10, 5, 5)];
    let b = handme::bench::cluster_bootstrap(&same, 500);
    assert_eq!(b.retrieval_top1_ci95, [0.5, 0.5]);
    assert_eq!(
        handme::bench::cluster_bootstrap(&[], 10).retrieval_top1_ci95,
        [0.0, 1.0]
    );
    let one = handme::bench::cluster_bootstrap(&[(17, 10, 10)], 100);
    assert_eq!(
        one.retrieval_top1_ci95,
        [0.0, 1.0],
        "one class: unknown spread"
    );
}

#[test]
fn summary_does_not_depend_on_order_or_timing() {
    let recs = records();
    let one = summarize(&recs, &run_info());
    let mut reversed = recs.clone();
    reversed.reverse();
    assert_eq!(summarize(&reversed, &run_info()), one);
    let mut shuffled = recs.clone();
    shuffled.swap(0, 4);
    shuffled.swap(1, 3);
    assert_eq!(summarize(&shuffled, &run_info()), one);

    // Shards merged after another run with other wall times: only timing-like fields change.
    let mut other = recs.clone();
    for (k, r) in other.iter_mut().enumerate() {
        r.timing.total_s *= 1.5 + k as f64;
        r.timing.setup_s += 0.25;
    }
    let mut info = run_info();
    info.wall_s = 33.0;
    info.out = "runs/merged".to_string();
    info.environment = serde_json::json!({"host": "other"});
    let merged = summarize(&other, &info);
    assert_ne!(merged.timing, one.timing);
    assert_eq!(stable_part(merged), stable_part(one));
}

#[test]
fn summary_json_round_trips_and_rejects_unknown_fields() {
    let s = summarize(&records(), &run_info());
    let json = serde_json::to_value(&s).expect("serialise");
    for key in [
        "episodes",
        "retrieval_top1",
        "retrieval_top2",
        "grasp_success",
        "end_to_end_success",
        "episodes_per_s",
    ] {
        assert!(
            json[key].is_number(),
            "{key} must be a plain number: {}",
            json[key]
        );
    }
    assert!(json["out"].is_string());
    assert_eq!(
        json["retrieval_top1_ci95"].as_array().map(Vec::len),
        Some(2)
    );
    let back: Summary = serde_json::from_value(json.clone()).expect("read back");
    assert_eq!(back, s);
    let mut extra = json;
    extra["surprise"] = serde_json::json!(1);
    let err = serde_json::from_value::<Summary>(extra).expect_err("unknown field accepted");
    assert!(err.to_string().contains("surprise"), "{err}");
}

#[test]
fn markdown_has_headline_rows_and_fits_a_terminal() {
    let s = summarize(&records(), &run_info());
    let md = summary_markdown(&s);
    assert!(md.contains("\nobjects: procedural proxies only\n"), "{md}");
    let mut info = run_info();
    info.config["scans"] = serde_json::json!([
        {"class": "mug", "ycb": "025_mug", "dir": "objects/ycb/025_mug"},
        {"class": "apple", "ycb": "013_apple", "dir": "objects/ycb/013_apple"},
    ]);
    let scans = summary_markdown(&summarize(&records(), &info));
    assert!(
        scans.contains("\nobjects: real YCB scans for 2 classes"),
        "{scans}"
    );
    for row in [
        "| retrieval top-1    | 66.7% | 30.0% - 90.3% | 4/6 |",
        "| retrieval top-2    | 83.3% |",
        "| grasp success      | 60.0% |",
        "| end-to-end success | 33.3% |",
    ] {
        assert!(md.contains(row), "missing {row:?} in\n{md}");
    }
    for section in [
        "## By verb",
        "## By class",
        "## Failure reasons",
        "## Stage times",
    ] {
        assert!(md.contains(section), "missing {section} in\n{md}");
    }
    assert!(md.contains("| wrong_object "), "{md}");
    assert!(md.contains("| mug+pitcher "), "{md}");
    for line in md.lines() {
        assert!(
            line.chars().count() <= 100,
            "line over 100 columns: {line:?}"
        );
    }
    // Long class names and many failure kinds still fit.
    let mut many = records();
    for (k, reason) in [
        "collision",
        "dropped",
        "plan_failed",
        "sim_unstable",
        "no_grasp_candidate",
    ]
    .iter()
    .enumerate()
    {
        let mut r = many[4].clone();
        r.index = 10 + k;
        r.episode_id = format!("workshop/{:04}", r.index);
        let g = r.grasp.as_mut().expect("grasp");
        g.class_id = "phillips_screwdriver".to_string();
        g.failure = Some(parse_reason(reason));
        many.push(r);
    }
    let long = summary_markdown(&summarize(&many, &run_info()));
    let row = long
        .lines()
        .find(|l| l.starts_with("| phillips_screwdriver "))
        .expect("grasp row of the long class");
    assert!(
        row.contains(", +") && row.ends_with("more |"),
        "not shortened: {row}"
    );
    for line in long.lines() {
        assert!(
            line.chars().count() <= 100,
            "line over 100 columns: {line:?}"
        );
    }
    // The by-verb table has a row per verb.
    for verb in ["cut", "hammer", "pour"] {
        assert!(
            md.contains(&format!("| {verb} ")),
            "no row for {verb} in\n{md}"
        );
    }
}

#[test]
fn html_report_shows_every_episode_and_is_self_contained() {
    let dir = scratch("html");
    write_png(&dir.join("crops/kitchen/0000/c0.png"), [200, 40, 40]);
    write_png(&dir.join("crops/kitchen/0000/c1.png"), [40, 200, 40]);
    write_png(&dir.join("crops/kitchen/0001/c0.png"), [40, 40, 200]);
    // Not a PNG: shown as a placeholder, not embedded.
    std::fs::write(dir.join("crops/kitchen/0001/c1.png"), b"not a png").expect("write");
    let recs = records();
    let s = summarize(&recs, &run_info());
    let path = dir.join("report.html");
    write_report_html(&path, &dir, &s, &recs).expect("write report");
    let html = std::fs::read_to_string(&path).expect("read report");

    for r in &recs {
        assert!(
            html.contains(&format!(">{}<", r.episode_id)),
            "missing {}",
            r.episode_id
        );
    }
    assert_eq!(html.matches("<article class=\"ep\"").count(), recs.len());
    // Three real crops embedded; the broken and missing ones are placeholders.
    assert_eq!(
        html.matches("src=\"data:image/png;base64,iVBORw0KGgo")
            .count(),
        3
    );
    assert!(html.contains("crop missing"));
    assert!(html.contains("not visible"));
    // The command's markup is escaped, never live.
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
    assert!(!html.contains("<script>alert(1)"));
    assert_eq!(
        html.matches("<script>").count(),
        1,
        "only the page's own script"
    );
    // The filters and the count of shown episodes.
    for id in ["f-verb", "f-outcome", "f-scene", "id=\"count\""] {
        assert!(html.contains(id), "missing {id}");
    }
    assert!(html.contains("<option value=\"wrong_object\">wrong_object (1)</option>"));
    assert!(html.contains("<option value=\"success\">success (2)</option>"));
    assert!(html.contains("data-outcome=\"no_visible_candidates\""));
    assert!(html.contains("6 of 6 episodes shown"));
    // Chosen and truth are marked.
    assert!(html.contains("class=\"crop truth chosen\""));
    assert!(html.contains("class=\"crop other chosen wrong\""));
    // Headline numbers with intervals.
    assert!(html.contains("66.7%") && html.contains("30.0% - 90.3%"));
    // No network: nothing fetched from elsewhere.
    for needle in ["http://", "https://", "<link", "src=\"/"] {
        assert!(!html.contains(needle), "found {needle:?}");
    }
    // Written atomically: no temporary file left beside it.
    let names: Vec<String> = std::fs::read_dir(&dir)
        .expect("list")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    assert!(names.iter().all(|n| !n.contains(".tmp")), "{names:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn crop_paths_outside_the_run_folder_are_not_read() {
    let dir = scratch("escape");
    let run = dir.join("run");
    write_png(&dir.join("secret.png"), [1, 2, 3]);
    std::fs::create_dir_all(&run).expect("mkdir");
    let mut recs = records();
    recs[0].candidates[0].crop = Some("../secret.png".to_string());
    recs[0].candidates[1].crop = Some(dir.join("secret.png").display().to_string());
    let s = summarize(&recs, &run_info());
    write_report_html(&run.join("report.html"), &run, &s, &recs).expect("write report");
    let html = std::fs::read_to_string(run.join("report.html")).expect("read");
    assert!(!html.contains("data:image/png"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `a` and `b` have the same structure and values, numbers equal within 1e-12.
fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (
                x.as_f64().unwrap_or(f64::NAN),
                y.as_f64().unwrap_or(f64::NAN),
            );
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                "{at}: {x} != {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: lengths");
            for (k, (x, y)) in x.iter().zip(y).enumerate() {
                assert_json_close(x, y, &format!("{at}[{k}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(
                x.keys().collect::<Vec<_>>(),
                y.keys().collect::<Vec<_>>(),
                "{at}: keys"
            );
            for (k, x) in x {
                assert_json_close(x, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

#[test]
fn summary_files_are_written_and_read_back() {
    let dir = scratch("files");
    let recs = records();
    let s = summarize(&recs, &run_info());
    write_summary_files(&dir, &s, &recs).expect("write summary files");
    let json = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    assert!(json.contains("\n  \"episodes\": 6,"), "pretty-printed");
    let back: Summary = serde_json::from_str(&json).expect("parse summary.json");
    // serde_json's default float parsing may differ in the last bit: compare with 1e-12.
    assert_json_close(
        &serde_json::to_value(&back).expect("value"),
        &serde_json::to_value(&s).expect("value"),
        "",
    );
    let md = std::fs::read_to_string(dir.join("summary.md")).expect("summary.md");
    assert_eq!(md, summary_markdown(&s));
    let html = std::fs::read_to_string(dir.join("report.html")).expect("report.html");
    assert!(html.starts_with("<!doctype html>") && html.trim_end().ends_with("</html>"));
    // A missing run folder is an error naming the file, not a panic.
    let err = write_summary_files(&dir.join("absent"), &s, &recs).expect_err("absent dir");
    assert!(err.to_string().contains("absent"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
