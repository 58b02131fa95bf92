//! `summary.md`: a run's summary as Markdown tables whose columns are padded, so the same
//! text reads well in a terminal (`handme bench` prints it at the end, ≤ 100 columns for
//! usual names) and renders as Markdown.

use std::fmt::Write as _;

use super::metrics::{GroupStats, SideStats, StageTiming, Summary};

/// Column alignment.
#[derive(Clone, Copy)]
enum Align {
    Left,
    Right,
}

/// A Markdown table padded to its column widths.
fn table(header: &[&str], align: &[Align], rows: &[Vec<String>]) -> String {
    let cols = header.len();
    let mut widths: Vec<usize> = header.iter().map(|h| h.chars().count().max(3)).collect();
    for row in rows {
        for (w, cell) in widths.iter_mut().zip(row) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let pad = |s: &str, w: usize, a: Align| {
        let n = w.saturating_sub(s.chars().count());
        match a {
            Align::Left => format!("{s}{}", " ".repeat(n)),
            Align::Right => format!("{}{s}", " ".repeat(n)),
        }
    };
    let line = |cells: Vec<String>| format!("| {} |\n", cells.join(" | "));
    let mut out = line(
        (0..cols)
            .map(|i| pad(header[i], widths[i], align[i]))
            .collect(),
    );
    out.push_str(&line(
        (0..cols)
            .map(|i| match align[i] {
                Align::Left => format!(":{}", "-".repeat(widths[i] - 1)),
                Align::Right => format!("{}:", "-".repeat(widths[i] - 1)),
            })
            .collect(),
    ));
    for row in rows {
        out.push_str(&line(
            (0..cols)
                .map(|i| pad(row.get(i).map_or("", String::as_str), widths[i], align[i]))
                .collect(),
        ));
    }
    out
}

/// `0.8` → `80.0%`.
fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// A rate with its interval in a compact cell: `80% (49-94)`; `-` over no trials.
fn rate_cell(rate: f64, ci: [f64; 2], n: usize) -> String {
    if n == 0 {
        "-".to_string()
    } else {
        format!(
            "{:.0}% ({:.0}-{:.0})",
            100.0 * rate,
            100.0 * ci[0],
            100.0 * ci[1]
        )
    }
}

/// Seconds in a readable unit: `850 µs`, `12.3 ms`, `1.23 s`, `2.5 min`.
pub(crate) fn duration(s: f64) -> String {
    if !s.is_finite() || s <= 0.0 {
        "0".to_string()
    } else if s < 1e-3 {
        format!("{:.0} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:.1} ms", s * 1e3)
    } else if s < 120.0 {
        format!("{s:.2} s")
    } else if s < 7200.0 {
        format!("{:.1} min", s / 60.0)
    } else {
        format!("{:.1} h", s / 3600.0)
    }
}

/// The most characters of the grasp-by-class failures cell, so the table fits 100 columns.
const FAILURES_CELL_CHARS: usize = 44;

/// `slipped 4, dropped 2, +3 more`: reasons by count (most first), as many as fit in
/// `max_chars`, then how many were left out.
fn failure_list(failures: &std::collections::BTreeMap<String, usize>, max_chars: usize) -> String {
    let mut items: Vec<(&String, &usize)> = failures.iter().collect();
    items.sort_by(|a, b| b.1.cmp(a.1).then_with(|| a.0.cmp(b.0)));
    let mut out = String::new();
    for (i, (reason, n)) in items.iter().enumerate() {
        let item = format!("{reason} {n}");
        let left = items.len() - i - 1;
        let tail = if left > 0 {
            format!(", +{left} more")
        } else {
            String::new()
        };
        let sep = if out.is_empty() { "" } else { ", " };
        if out.chars().count() + sep.len() + item.chars().count() + tail.chars().count() > max_chars
            && !out.is_empty()
        {
            let _ = write!(out, ", +{} more", items.len() - i);
            return out;
        }
        out.push_str(sep);
        out.push_str(&item);
    }
    out
}

fn group_rows(groups: &std::collections::BTreeMap<String, GroupStats>) -> Vec<Vec<String>> {
    groups
        .iter()
        .map(|(k, g)| {
            vec![
                k.clone(),
                g.episodes.to_string(),
                rate_cell(g.retrieval_top1, g.retrieval_top1_ci95, g.episodes),
                g.grasp_attempts.to_string(),
                rate_cell(g.grasp_success, g.grasp_success_ci95, g.grasp_attempts),
                rate_cell(g.end_to_end_success, g.end_to_end_success_ci95, g.episodes),
            ]
        })
        .collect()
}

fn group_table(first: &str, groups: &std::collections::BTreeMap<String, GroupStats>) -> String {
    use Align::{Left, Right};
    table(
        &[first, "episodes", "top-1", "grasps", "grasp", "end-to-end"],
        &[Left, Right, Right, Right, Right, Right],
        &group_rows(groups),
    )
}

/// A cluster interval cell: `41-63`.
fn span(ci: [f64; 2]) -> String {
    format!("{:.0}-{:.0}", 100.0 * ci[0], 100.0 * ci[1])
}

fn side_row(name: &str, g: &GroupStats, classes: usize, c: &super::ClusterInterval) -> Vec<String> {
    vec![
        name.to_string(),
        g.episodes.to_string(),
        classes.to_string(),
        rate_cell(g.retrieval_top1, g.retrieval_top1_ci95, g.episodes),
        span(c.retrieval_top1_ci95),
        rate_cell(g.retrieval_top2, g.retrieval_top2_ci95, g.episodes),
        rate_cell(g.end_to_end_success, g.end_to_end_success_ci95, g.episodes),
        span(c.end_to_end_success_ci95),
    ]
}

/// The answers by side of the official class split, beside the whole run, with Wilson and
/// cluster-bootstrap intervals.
fn side_section(s: &Summary) -> String {
    use Align::{Left, Right};
    let mut md = String::from(
        "\n## By side of the answer's class (official split: test = unseen in training)\n\n",
    );
    let mut rows: Vec<Vec<String>> = s
        .by_answer_side
        .iter()
        .map(|(k, v): (&String, &SideStats)| side_row(k, &v.stats, v.answer_classes, &v.cluster))
        .collect();
    let all = GroupStats {
        episodes: s.episodes,
        retrieval_correct: s.retrieval_correct,
        retrieval_top1: s.retrieval_top1,
        retrieval_top1_ci95: s.retrieval_top1_ci95,
        retrieval_top2_correct: s.retrieval_top2_correct,
        retrieval_top2: s.retrieval_top2,
        retrieval_top2_ci95: s.retrieval_top2_ci95,
        grasp_attempts: s.grasp_attempts,
        grasp_successes: s.grasp_successes,
        grasp_success: s.grasp_success,
        grasp_success_ci95: s.grasp_success_ci95,
        end_to_end_successes: s.end_to_end_successes,
        end_to_end_success: s.end_to_end_success,
        end_to_end_success_ci95: s.end_to_end_success_ci95,
    };
    rows.push(side_row("all", &all, s.cluster.clusters, &s.cluster));
    md.push_str(&table(
        &[
            "answers",
            "episodes",
            "classes",
            "top-1",
            "by class",
            "top-2",
            "end-to-end",
            "by class",
        ],
        &[Left, Right, Right, Right, Right, Right, Right, Right],
        &rows,
    ));
    md.push_str(
        "\n`by class`: 95% cluster-bootstrap interval, resampling answer classes\n\
         (episodes of one class are not independent).\n",
    );
    md
}

/// The scenes the run left out because none of their verbs could be asked for with an answer
/// of the run's side (`run.json` `skipped_scenes`), by name.
pub(crate) fn skipped_scenes(s: &Summary) -> Vec<(String, String)> {
    s.config["skipped_scenes"]
        .as_object()
        .map(|m| {
            m.iter()
                .map(|(k, v)| (k.clone(), v.as_str().unwrap_or_default().to_string()))
                .collect()
        })
        .unwrap_or_default()
}

/// Which objects the run used: how many classes were real scans (named in `run.json`'s
/// `scans`), or the procedural proxies only.
fn objects_line(s: &Summary) -> String {
    match s.config["scans"].as_array().map_or(0, Vec::len) {
        0 => "objects: procedural proxies only".to_string(),
        n => format!(
            "objects: real YCB scans for {n} classes (run.json `scans`), proxies for the rest"
        ),
    }
}

/// `summary.md`: the headline rates with 95% intervals, then breakdowns by verb, class and
/// scene, failure reasons and stage times. Also the table `handme bench` prints at the end.
pub fn summary_markdown(s: &Summary) -> String {
    let mut md = String::new();
    head_lines(&mut md, s);
    headline_table(&mut md, s);
    md.push_str(
        "\nGrasp success is over attempted grasps; the other rates are over all episodes.\n",
    );
    md.push_str("Breakdown cells: rate (95% interval), in percent.\n");
    md.push_str(&side_section(s));

    md.push_str("\n## By verb\n\n");
    md.push_str(&group_table("verb", &s.by_verb));
    md.push_str("\n## By class of the right object\n\n");
    md.push_str(&group_table("class", &s.by_class));

    grasp_class_section(&mut md, s);
    if s.by_scene.len() > 1 {
        md.push_str("\n## By scene\n\n");
        md.push_str(&group_table("scene", &s.by_scene));
    }

    failure_sections(&mut md, s);
    timing_section(&mut md, s);
    md
}

/// The title, the run line (retriever, grasper, seed, episodes, wall time), the objects
/// line and the scenes left out.
fn head_lines(md: &mut String, s: &Summary) {
    let _ = writeln!(md, "# handme bench: {}\n", s.out);
    let _ = writeln!(
        md,
        "retriever `{}`, grasper `{}`, seed {}: {} episodes in {} ({:.2} episodes/s)\n",
        s.retriever,
        s.grasper,
        s.seed,
        s.episodes,
        duration(s.timing.wall_s),
        s.episodes_per_s
    );
    let _ = writeln!(md, "{}\n", objects_line(s));
    for (scene, why) in skipped_scenes(s) {
        let _ = writeln!(md, "scene `{scene}` left out: {why}\n");
    }
}

/// The headline rates with their intervals and counts.
fn headline_table(md: &mut String, s: &Summary) {
    use Align::{Left, Right};
    let headline = |name: &str, k: usize, n: usize, rate: f64, ci: [f64; 2]| {
        vec![
            name.to_string(),
            if n == 0 { "-".to_string() } else { pct(rate) },
            format!("{} - {}", pct(ci[0]), pct(ci[1])),
            format!("{k}/{n}"),
        ]
    };
    let rows = vec![
        headline(
            "retrieval top-1",
            s.retrieval_correct,
            s.episodes,
            s.retrieval_top1,
            s.retrieval_top1_ci95,
        ),
        headline(
            "retrieval top-2",
            s.retrieval_top2_correct,
            s.episodes,
            s.retrieval_top2,
            s.retrieval_top2_ci95,
        ),
        headline(
            "grasp success",
            s.grasp_successes,
            s.grasp_attempts,
            s.grasp_success,
            s.grasp_success_ci95,
        ),
        headline(
            "end-to-end success",
            s.end_to_end_successes,
            s.episodes,
            s.end_to_end_success,
            s.end_to_end_success_ci95,
        ),
    ];
    md.push_str(&table(
        &["metric", "rate", "95% interval", "n"],
        &[Left, Right, Right, Right],
        &rows,
    ));
}

/// Grasps by class of the grasped object (nothing when no grasp was attempted).
fn grasp_class_section(md: &mut String, s: &Summary) {
    use Align::{Left, Right};
    if !s.grasp_by_class.is_empty() {
        md.push_str("\n## Grasps by class of the grasped object\n\n");
        let rows: Vec<Vec<String>> = s
            .grasp_by_class
            .iter()
            .map(|(k, g)| {
                vec![
                    k.clone(),
                    g.attempts.to_string(),
                    rate_cell(g.grasp_success, g.grasp_success_ci95, g.attempts),
                    failure_list(&g.failures, FAILURES_CELL_CHARS),
                ]
            })
            .collect();
        md.push_str(&table(
            &["class", "grasps", "success", "failures"],
            &[Left, Right, Right, Left],
            &rows,
        ));
    }
}

/// Failure reasons over episodes, then grasp failures over grasps.
fn failure_sections(md: &mut String, s: &Summary) {
    use Align::{Left, Right};
    md.push_str("\n## Failure reasons\n\n");
    if s.failures.is_empty() {
        md.push_str("No failures.\n");
    } else {
        let rows: Vec<Vec<String>> = s
            .failures
            .iter()
            .map(|(r, n)| {
                let share = *n as f64 / s.episodes.max(1) as f64;
                vec![r.clone(), n.to_string(), pct(share)]
            })
            .collect();
        md.push_str(&table(
            &["reason", "episodes", "of episodes"],
            &[Left, Right, Right],
            &rows,
        ));
    }
    if !s.grasp_failures.is_empty() {
        md.push('\n');
        let rows: Vec<Vec<String>> = s
            .grasp_failures
            .iter()
            .map(|(r, n)| {
                let share = *n as f64 / s.grasp_attempts.max(1) as f64;
                vec![r.clone(), n.to_string(), pct(share)]
            })
            .collect();
        md.push_str(&table(
            &["grasp failure", "grasps", "of grasps"],
            &[Left, Right, Right],
            &rows,
        ));
    }
}

/// Stage times (median, p95, mean, share) and the simulated-to-wall ratio.
fn timing_section(md: &mut String, s: &Summary) {
    use Align::{Left, Right};
    md.push_str("\n## Stage times (wall clock, per episode)\n\n");
    let t = &s.timing;
    let stage = |name: &str, st: &StageTiming| {
        vec![
            name.to_string(),
            duration(st.median_s),
            duration(st.p95_s),
            duration(st.mean_s),
            pct(st.share),
        ]
    };
    let rows = vec![
        stage("setup", &t.setup),
        stage("render", &t.render),
        stage("retrieve", &t.retrieve),
        stage("plan", &t.plan),
        stage("execute", &t.execute),
        stage("total", &t.total),
    ];
    md.push_str(&table(
        &["stage", "median", "p95", "mean", "share"],
        &[Left, Right, Right, Right, Right],
        &rows,
    ));
    let _ = writeln!(
        md,
        "\nSimulated {} in all; {:.2} simulated s per wall s of setup + execute.",
        duration(t.sim_s_total),
        t.sim_to_wall
    );
}
