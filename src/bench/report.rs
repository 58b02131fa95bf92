//! `report.html`: one self-contained page (inline CSS and JS, crops embedded as base64 PNG
//! data URIs, no network) with a run's headline rates and breakdowns and every episode
//! (command, crops with scores, chosen and right objects marked, grasp outcome), filterable
//! by verb, outcome and scene; and [`write_summary_files`], which writes `summary.json`,
//! `summary.md` and `report.html` into a run folder, each atomically.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Component, Path};

use base64::Engine as _;

use super::error::BenchError;
use super::markdown::{duration, summary_markdown};
use super::metrics::{GroupStats, Summary};
use super::record::{CandidateRecord, EpisodeRecord};

/// Writes `bytes` to `path` atomically: to a temporary file beside it, then renamed over it,
/// so a reader never sees a half-written file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), BenchError> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .ok_or_else(|| BenchError::InvalidArgument {
            field: "path".to_string(),
            value: path.display().to_string(),
            expected: "a file path with a file name".to_string(),
        })?;
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let result = std::fs::write(&tmp, bytes)
        .map_err(|e| BenchError::io(&tmp, e))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| BenchError::io(path, e)));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Writes `summary.json` (pretty), `summary.md` and `report.html` into `run_dir`, each
/// atomically.
pub fn write_summary_files(
    run_dir: &Path,
    summary: &Summary,
    records: &[EpisodeRecord],
) -> Result<(), BenchError> {
    let json_path = run_dir.join("summary.json");
    let mut json = serde_json::to_string_pretty(summary).map_err(|e| BenchError::Malformed {
        path: json_path.clone(),
        line: 0,
        message: format!("cannot serialise the summary: {e}"),
    })?;
    json.push('\n');
    write_atomic(&json_path, json.as_bytes())?;
    write_atomic(
        &run_dir.join("summary.md"),
        summary_markdown(summary).as_bytes(),
    )?;
    write_report_html(&run_dir.join("report.html"), run_dir, summary, records)
}

/// Writes `report.html` to `path` atomically. Crops are read from
/// `run_dir/<candidate.crop>`; a missing or unreadable crop shows a placeholder.
pub fn write_report_html(
    path: &Path,
    run_dir: &Path,
    summary: &Summary,
    records: &[EpisodeRecord],
) -> Result<(), BenchError> {
    let html = report_html(run_dir, summary, records);
    write_atomic(path, html.as_bytes())
}

/// Escapes text for HTML element content and quoted attribute values.
fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// The crop at `run_dir/rel` as a `data:image/png;base64,` URI, or `None` when the path is
/// not a plain relative one, the file is missing or it is not a PNG.
fn crop_data_uri(run_dir: &Path, rel: &str) -> Option<String> {
    let rel_path = Path::new(rel);
    if rel.is_empty()
        || rel_path
            .components()
            .any(|c| !matches!(c, Component::Normal(_) | Component::CurDir))
    {
        return None;
    }
    let bytes = std::fs::read(run_dir.join(rel_path)).ok()?;
    if !bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        return None;
    }
    Some(format!(
        "data:image/png;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&bytes)
    ))
}

/// `0.8` → `80.0%`.
fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// An interval bar: the 95% interval as a band, the rate as a tick, on a 0-100% track.
fn ci_bar(rate: f64, ci: [f64; 2], class: &str) -> String {
    let lo = (100.0 * ci[0]).clamp(0.0, 100.0);
    let hi = (100.0 * ci[1]).clamp(lo, 100.0);
    let pt = (100.0 * rate).clamp(0.0, 100.0);
    format!(
        "<div class=\"{class}\"><span class=\"band\" style=\"left:{lo:.2}%;width:{:.2}%\"></span>\
         <span class=\"tick\" style=\"left:{pt:.2}%\"></span></div>",
        hi - lo
    )
}

/// A table cell with a rate, its interval and a small bar; `-` over no trials.
fn rate_td(rate: f64, ci: [f64; 2], n: usize) -> String {
    if n == 0 {
        return "<td class=\"rate none\">-</td>".to_string();
    }
    format!(
        "<td class=\"rate\"><div class=\"rc\">{}<span class=\"num\">{:.0}%</span>\
         <span class=\"ci\">{:.0}-{:.0}</span></div></td>",
        ci_bar(rate, ci, "mini"),
        100.0 * rate,
        100.0 * ci[0],
        100.0 * ci[1]
    )
}

/// A headline card.
fn card(out: &mut String, label: &str, rate: f64, ci: [f64; 2], k: usize, n: usize, of: &str) {
    let big = if n == 0 { "-".to_string() } else { pct(rate) };
    let _ = write!(
        out,
        "<div class=\"card\"><div class=\"label\">{}</div><div class=\"big\">{}</div>{}\
         <div class=\"sub\">95% interval <b>{} - {}</b></div>\
         <div class=\"sub\">{k} of {n} {}</div></div>",
        esc(label),
        big,
        ci_bar(rate, ci, "bar"),
        pct(ci[0]),
        pct(ci[1]),
        esc(of)
    );
}

/// A breakdown table of groups; `filter` names the episode filter a row click sets.
fn group_table(
    out: &mut String,
    title: &str,
    first: &str,
    groups: &BTreeMap<String, GroupStats>,
    filter: Option<&str>,
) {
    let _ = write!(
        out,
        "<div class=\"panel wide\"><h3>{}</h3><table><thead><tr><th>{}</th><th class=\"n\">episodes</th>\
         <th>top-1</th><th>top-2</th><th class=\"n\">grasps</th><th>grasp</th><th>end-to-end</th>\
         </tr></thead><tbody>",
        esc(title),
        esc(first)
    );
    for (k, g) in groups {
        let attr = filter.map_or(String::new(), |f| {
            format!(
                " class=\"link\" data-set=\"{}\" data-value=\"{}\" title=\"show these episodes\"",
                f,
                esc(k)
            )
        });
        let _ = write!(
            out,
            "<tr{attr}><td class=\"key\">{}</td><td class=\"n\">{}</td>{}{}<td class=\"n\">{}</td>{}{}</tr>",
            esc(k),
            g.episodes,
            rate_td(g.retrieval_top1, g.retrieval_top1_ci95, g.episodes),
            rate_td(g.retrieval_top2, g.retrieval_top2_ci95, g.episodes),
            g.grasp_attempts,
            rate_td(g.grasp_success, g.grasp_success_ci95, g.grasp_attempts),
            rate_td(g.end_to_end_success, g.end_to_end_success_ci95, g.episodes),
        );
    }
    out.push_str("</tbody></table></div>");
}

/// The cluster-bootstrap intervals (by answer class) of the whole run and of each side.
fn side_cluster_note(out: &mut String, s: &Summary) {
    let span = |c: [f64; 2]| format!("{:.0}-{:.0}%", 100.0 * c[0], 100.0 * c[1]);
    let _ = write!(
        out,
        "<div class=\"panel wide\"><h3>Cluster-bootstrap 95% intervals (resampling answer classes)</h3>\
         <table><thead><tr><th>answers</th><th class=\"n\">classes</th><th>top-1</th>\
         <th>end-to-end</th></tr></thead><tbody>"
    );
    let rows = s
        .by_answer_side
        .iter()
        .map(|(k, v)| (k.as_str(), &v.cluster))
        .chain(std::iter::once(("all", &s.cluster)));
    for (k, c) in rows {
        let _ = write!(
            out,
            "<tr><td class=\"key\">{}</td><td class=\"n\">{}</td><td>{}</td><td>{}</td></tr>",
            esc(k),
            c.clusters,
            span(c.retrieval_top1_ci95),
            span(c.end_to_end_success_ci95)
        );
    }
    out.push_str("</tbody></table></div>");
}

/// A reason → count table with share bars.
fn count_table(
    out: &mut String,
    title: &str,
    first: &str,
    counts: &BTreeMap<String, usize>,
    total: usize,
    of: &str,
    filter: Option<&str>,
) {
    let _ = write!(out, "<div class=\"panel\"><h3>{}</h3>", esc(title));
    if counts.is_empty() {
        out.push_str("<p class=\"empty\">None.</p></div>");
        return;
    }
    let _ = write!(
        out,
        "<table><thead><tr><th>{}</th><th class=\"n\">{}</th><th>share</th></tr></thead><tbody>",
        esc(first),
        esc(of)
    );
    let mut rows: Vec<(&String, &usize)> = counts.iter().collect();
    rows.sort_by(|a, b| b.1.cmp(a.1).then_with(|| a.0.cmp(b.0)));
    for (reason, n) in rows {
        let share = *n as f64 / total.max(1) as f64;
        let attr = filter.map_or(String::new(), |f| {
            format!(
                " class=\"link\" data-set=\"{}\" data-value=\"{}\" title=\"show these episodes\"",
                f,
                esc(reason)
            )
        });
        let _ = write!(
            out,
            "<tr{attr}><td class=\"key\"><span class=\"dot {}\"></span>{}</td><td class=\"n\">{n}</td>\
             <td class=\"share\"><div class=\"hbar\"><span style=\"width:{:.2}%\"></span></div>{}</td></tr>",
            outcome_class(reason),
            esc(reason),
            100.0 * share,
            pct(share)
        );
    }
    out.push_str("</tbody></table></div>");
}

/// The CSS class of an outcome's colour.
fn outcome_class(outcome: &str) -> &'static str {
    match outcome {
        "success" => "ok",
        "wrong_object" => "warn",
        "no_visible_candidates"
        | "target_not_visible"
        | "policy_error"
        | "policy_timeout"
        | "setup_failed" => "muted",
        _ => "bad",
    }
}

/// The stage timing table.
fn timing_table(out: &mut String, s: &Summary) {
    let t = &s.timing;
    out.push_str(
        "<div class=\"panel\"><h3>Stage times (wall clock, per episode)</h3><table><thead><tr>\
         <th>stage</th><th class=\"n\">median</th><th class=\"n\">p95</th><th class=\"n\">mean</th>\
         <th>share of episode time</th></tr></thead><tbody>",
    );
    for (name, st) in [
        ("setup", &t.setup),
        ("render", &t.render),
        ("retrieve", &t.retrieve),
        ("plan", &t.plan),
        ("execute", &t.execute),
        ("total", &t.total),
    ] {
        let _ = write!(
            out,
            "<tr><td class=\"key\">{name}</td><td class=\"n\">{}</td><td class=\"n\">{}</td>\
             <td class=\"n\">{}</td><td class=\"share\"><div class=\"hbar t\"><span style=\"width:{:.2}%\">\
             </span></div>{}</td></tr>",
            duration(st.median_s),
            duration(st.p95_s),
            duration(st.mean_s),
            (100.0 * st.share).clamp(0.0, 100.0),
            pct(st.share)
        );
    }
    let _ = write!(
        out,
        "</tbody></table><p class=\"note\">{} simulated in all; {:.2} simulated s per wall s of \
         setup + execute.</p></div>",
        duration(t.sim_s_total),
        t.sim_to_wall
    );
}

/// One crop figure.
fn crop_figure(
    out: &mut String,
    run_dir: &Path,
    r: &EpisodeRecord,
    c: &CandidateRecord,
    rank: Option<usize>,
) {
    let chosen = r.chosen.as_deref() == Some(c.name.as_str());
    let mut classes = vec!["crop"];
    classes.push(if c.affords { "truth" } else { "other" });
    if chosen {
        classes.push(if c.affords { "chosen" } else { "chosen wrong" });
    }
    if !c.visible {
        classes.push("hidden");
    }
    let _ = write!(out, "<figure class=\"{}\">", classes.join(" "));
    if chosen {
        out.push_str("<span class=\"tag\">chosen</span>");
    }
    let img = c
        .crop
        .as_deref()
        .and_then(|rel| crop_data_uri(run_dir, rel));
    match img {
        Some(uri) => {
            let _ = write!(
                out,
                "<img src=\"{uri}\" alt=\"{}\" width=\"100\" height=\"100\">",
                esc(&c.name)
            );
        }
        None => {
            let why = if !c.visible {
                "not visible"
            } else if c.crop.is_none() {
                "no crop"
            } else {
                "crop missing"
            };
            let _ = write!(out, "<div class=\"ph\">{why}</div>");
        }
    }
    let score = c.score.map_or("-".to_string(), |s| format!("{s:.3}"));
    let rank = rank.map_or(String::new(), |k| {
        format!("<span class=\"rank\">#{k}</span>")
    });
    let flag = if c.flagged_low_visibility {
        "<span class=\"flag\" title=\"below the visibility thresholds\">low vis</span>"
    } else {
        ""
    };
    let _ = write!(
        out,
        "<figcaption><div class=\"nm\" title=\"{name}\">{name}</div>\
         <div class=\"cls\" title=\"{class}\">{class}</div>\
         <div class=\"sc\">{rank}<span class=\"score\">{score}</span>{flag}</div></figcaption></figure>",
        name = esc(&c.name),
        class = esc(&c.class_id)
    );
}

/// One episode card.
fn episode_card(out: &mut String, run_dir: &Path, r: &EpisodeRecord) {
    let outcome = r.failure.map_or("success", |f| f.as_str());
    let text = format!("{} {}", r.episode_id, r.command).to_lowercase();
    let _ = write!(
        out,
        "<article class=\"ep\" data-verb=\"{}\" data-outcome=\"{}\" data-scene=\"{}\" data-text=\"{}\">\
         <div class=\"ep-head\"><span class=\"id\">{}</span><span class=\"chip\">{}</span>\
         <span class=\"badge {}\">{}</span></div><p class=\"cmd\">&ldquo;{}&rdquo;</p>\
         <p class=\"style\">{} · template &ldquo;{}&rdquo; · seed {}</p><div class=\"crops\">",
        esc(&r.verb),
        esc(outcome),
        esc(&r.scene),
        esc(&text),
        esc(&r.episode_id),
        esc(&r.verb),
        outcome_class(outcome),
        esc(&outcome.replace('_', " ")),
        esc(&r.command),
        esc(&r.command_style),
        esc(&r.template),
        r.seed,
    );
    // Best score first; candidates without a score keep their world order after them.
    let mut order: Vec<&CandidateRecord> = r.candidates.iter().collect();
    order.sort_by(|a, b| match (a.score, b.score) {
        (Some(x), Some(y)) => y.total_cmp(&x),
        (Some(_), None) => std::cmp::Ordering::Less,
        (None, Some(_)) => std::cmp::Ordering::Greater,
        (None, None) => std::cmp::Ordering::Equal,
    });
    for (i, c) in order.iter().enumerate() {
        let rank = c.score.map(|_| i + 1);
        crop_figure(out, run_dir, r, c, rank);
    }
    if r.candidates.is_empty() {
        out.push_str("<p class=\"empty\">No objects recorded.</p>");
    }
    out.push_str("</div><div class=\"outcome\">");
    match &r.grasp {
        Some(g) => {
            let status = match &g.failure {
                None if g.success => "<span class=\"g ok\">grasped</span>".to_string(),
                None => "<span class=\"g bad\">failed</span>".to_string(),
                Some(f) => format!(
                    "<span class=\"g {}\">{}</span>",
                    outcome_class(f.as_str()),
                    esc(&f.as_str().replace('_', " "))
                ),
            };
            let mut facts = vec![
                format!("lift {:.3} m", g.lift_m),
                format!("{:.3} m above table", g.lowest_above_table_m),
            ];
            if let Some(a) = &g.approach {
                facts.push(esc(&a.replace('_', "-")));
            }
            if let Some(k) = g.candidate_rank {
                facts.push(format!("grasp {} of {}", k + 1, g.candidates));
            } else {
                facts.push(format!("{} grasp candidates", g.candidates));
            }
            facts.push(format!(
                "fingers {}{}",
                if g.finger_contacts[0] { "●" } else { "○" },
                if g.finger_contacts[1] { "●" } else { "○" }
            ));
            facts.push(format!("sim {}", duration(g.sim_s)));
            if !g.knocked_off.is_empty() {
                facts.push(format!("knocked off: {}", esc(&g.knocked_off.join(", "))));
            }
            let _ = write!(
                out,
                "<div><b>Grasp</b> {} <span class=\"cls\">({})</span> {status} \
                 <span class=\"facts\">{}</span></div>",
                esc(&g.object),
                esc(&g.class_id),
                facts.join(" · ")
            );
            if !g.detail.is_empty() && g.detail != r.failure_detail {
                let _ = write!(out, "<div class=\"detail\">{}</div>", esc(&g.detail));
            }
        }
        None => out.push_str("<div><b>Grasp</b> <span class=\"facts\">not attempted</span></div>"),
    }
    if !r.failure_detail.is_empty() {
        let _ = write!(
            out,
            "<div class=\"detail\">{}</div>",
            esc(&r.failure_detail)
        );
    }
    out.push_str("</div></article>");
}

/// A filter select with an "all" option and a count per value.
fn select(out: &mut String, id: &str, label: &str, values: &BTreeMap<String, usize>) {
    let _ = write!(
        out,
        "<label>{}<select id=\"f-{id}\" data-key=\"{id}\"><option value=\"\">all</option>",
        esc(label)
    );
    for (v, n) in values {
        let _ = write!(
            out,
            "<option value=\"{}\">{} ({n})</option>",
            esc(v),
            esc(v)
        );
    }
    out.push_str("</select></label>");
}

/// The whole page.
fn report_html(run_dir: &Path, s: &Summary, records: &[EpisodeRecord]) -> String {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by(|a, b| {
        a.index
            .cmp(&b.index)
            .then_with(|| a.episode_id.cmp(&b.episode_id))
    });

    let mut h = String::with_capacity(64 * 1024);
    let _ = write!(
        h,
        "<!doctype html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>handme bench: {}</title><style>{CSS}</style></head><body>",
        esc(&s.out)
    );
    let _ = write!(
        h,
        "<header class=\"top\"><div class=\"wrap\"><h1>handme <span>bench report</span></h1>\
         <p class=\"meta\"><span>retriever <code>{}</code></span><span>grasper <code>{}</code></span>\
         <span>seed <code>{}</code></span><span><b>{}</b> episodes</span><span>{} wall</span>\
         <span>{:.2} episodes/s</span><span class=\"out\">{}</span></p></div></header><main class=\"wrap\">",
        esc(&s.retriever),
        esc(&s.grasper),
        s.seed,
        s.episodes,
        duration(s.timing.wall_s),
        s.episodes_per_s,
        esc(&s.out)
    );

    h.push_str("<section class=\"cards\">");
    card(
        &mut h,
        "Retrieval top-1",
        s.retrieval_top1,
        s.retrieval_top1_ci95,
        s.retrieval_correct,
        s.episodes,
        "episodes",
    );
    card(
        &mut h,
        "Retrieval top-2",
        s.retrieval_top2,
        s.retrieval_top2_ci95,
        s.retrieval_top2_correct,
        s.episodes,
        "episodes",
    );
    card(
        &mut h,
        "Grasp success",
        s.grasp_success,
        s.grasp_success_ci95,
        s.grasp_successes,
        s.grasp_attempts,
        "attempted grasps",
    );
    card(
        &mut h,
        "End-to-end success",
        s.end_to_end_success,
        s.end_to_end_success_ci95,
        s.end_to_end_successes,
        s.episodes,
        "episodes",
    );
    h.push_str("</section>");

    h.push_str("<h2>Breakdown</h2><section class=\"grid\">");
    let sides: BTreeMap<String, GroupStats> = s
        .by_answer_side
        .iter()
        .map(|(k, v)| (k.clone(), v.stats.clone()))
        .collect();
    group_table(
        &mut h,
        "By side of the answer's class (official split; test = unseen in training)",
        "answers",
        &sides,
        None,
    );
    side_cluster_note(&mut h, s);
    group_table(&mut h, "By verb", "verb", &s.by_verb, Some("verb"));
    group_table(
        &mut h,
        "By class of the right object",
        "class",
        &s.by_class,
        None,
    );
    group_table(&mut h, "By scene", "scene", &s.by_scene, Some("scene"));
    count_table(
        &mut h,
        "Failure reasons",
        "reason",
        &s.failures,
        s.episodes,
        "episodes",
        Some("outcome"),
    );
    count_table(
        &mut h,
        "Grasp failures",
        "reason",
        &s.grasp_failures,
        s.grasp_attempts,
        "grasps",
        None,
    );
    if !s.grasp_by_class.is_empty() {
        h.push_str(
            "<div class=\"panel\"><h3>Grasps by class of the grasped object</h3><table><thead><tr>\
             <th>class</th><th class=\"n\">grasps</th><th>success</th><th>failures</th></tr></thead><tbody>",
        );
        for (k, g) in &s.grasp_by_class {
            let fails: Vec<String> = g
                .failures
                .iter()
                .map(|(r, n)| format!("{} {n}", esc(r)))
                .collect();
            let _ = write!(
                h,
                "<tr><td class=\"key\">{}</td><td class=\"n\">{}</td>{}<td class=\"fails\">{}</td></tr>",
                esc(k),
                g.attempts,
                rate_td(g.grasp_success, g.grasp_success_ci95, g.attempts),
                fails.join(", ")
            );
        }
        h.push_str("</tbody></table></div>");
    }
    timing_table(&mut h, s);
    h.push_str("</section>");

    // Episodes with their filters.
    let mut verbs: BTreeMap<String, usize> = BTreeMap::new();
    let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
    let mut scenes: BTreeMap<String, usize> = BTreeMap::new();
    for r in &sorted {
        *verbs.entry(r.verb.clone()).or_default() += 1;
        *outcomes
            .entry(r.failure.map_or("success", |f| f.as_str()).to_string())
            .or_default() += 1;
        *scenes.entry(r.scene.clone()).or_default() += 1;
    }
    let _ = write!(
        h,
        "<h2 id=\"episodes\">Episodes</h2><section class=\"filters\">"
    );
    select(&mut h, "verb", "verb", &verbs);
    select(&mut h, "outcome", "outcome", &outcomes);
    select(&mut h, "scene", "scene", &scenes);
    let _ = write!(
        h,
        "<label>search<input id=\"f-text\" type=\"search\" placeholder=\"id or command\"></label>\
         <button id=\"f-reset\" type=\"button\">reset</button>\
         <span id=\"count\" class=\"count\">{n} of {n} episodes shown</span></section>\
         <div class=\"legend\"><span><i class=\"sw truth\"></i>affords the verb (a right answer)</span>\
         <span><i class=\"sw other\"></i>does not afford it</span>\
         <span><i class=\"sw chosen\"></i>chosen, right</span>\
         <span><i class=\"sw chosen wrong\"></i>chosen, wrong</span>\
         <span><i class=\"sw hidden\"></i>not visible (not scored)</span>\
         <span>crops ordered by score, <b>#k</b> = rank</span></div><section class=\"eps\">",
        n = sorted.len()
    );
    for r in &sorted {
        episode_card(&mut h, run_dir, r);
    }
    if sorted.is_empty() {
        h.push_str("<p class=\"empty\">No episodes.</p>");
    }
    h.push_str(
        "<p id=\"none\" class=\"empty\" hidden>No episode matches the filters.</p></section>",
    );

    let pretty =
        |v: &serde_json::Value| serde_json::to_string_pretty(v).unwrap_or_else(|_| v.to_string());
    let _ = writeln!(
        h,
        "<h2>Run</h2><section class=\"run\"><details><summary>Configuration</summary><pre>{}</pre>\
         </details><details><summary>Environment</summary><pre>{}</pre></details></section></main>\
         <footer class=\"wrap\">Rates with 95% Wilson intervals. Grasp success is over attempted \
         grasps; the other rates are over all episodes. Generated by <code>handme</code>; \
         this page is self-contained.</footer><script>{JS}</script></body></html>",
        esc(&pretty(&s.config)),
        esc(&pretty(&s.environment))
    );
    h
}

/// The page's style (inline: the page must work offline).
const CSS: &str = r#"
:root{--bg:#f4f6fa;--fg:#1b2433;--mut:#667085;--line:#e3e7ee;--card:#fff;--ok:#16a34a;--okbg:#dcfce7;
--bad:#dc2626;--badbg:#fee2e2;--warn:#d97706;--warnbg:#fef3c7;--muted:#6b7280;--mutedbg:#eef0f4;
--acc:#2563eb;--band:#bfd3fb}
*{box-sizing:border-box}
body{margin:0;background:var(--bg);color:var(--fg);font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"Helvetica Neue",Arial,sans-serif}
code,.id,.out,pre{font-family:ui-monospace,SFMono-Regular,Menlo,Consolas,"DejaVu Sans Mono",monospace}
.wrap{max-width:1240px;margin:0 auto;padding:0 24px}
.top{background:linear-gradient(120deg,#0f1b33,#1d3a72);color:#fff;padding:26px 0 22px}
.top h1{margin:0;font-size:26px;letter-spacing:.2px}.top h1 span{font-weight:400;opacity:.7}
.meta{margin:8px 0 0;display:flex;flex-wrap:wrap;gap:6px 18px;opacity:.92}
.meta code{background:rgba(255,255,255,.14);padding:1px 6px;border-radius:4px}
.meta .out{opacity:.7}
h2{font-size:18px;margin:30px 0 12px}
h3{font-size:14px;margin:0 0 10px;color:#344054}
.cards{display:grid;grid-template-columns:repeat(auto-fit,minmax(230px,1fr));gap:14px;margin-top:-0px;padding-top:20px}
.card{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:16px 18px;box-shadow:0 1px 2px rgba(16,24,40,.05)}
.card .label{color:var(--mut);font-size:12px;text-transform:uppercase;letter-spacing:.6px;font-weight:600}
.card .big{font-size:34px;font-weight:700;margin:4px 0 8px;font-variant-numeric:tabular-nums}
.card .sub{color:var(--mut);font-size:12.5px}.card .sub b{color:var(--fg);font-weight:600}
.bar,.mini{position:relative;background:#e9edf4;border-radius:99px}
.bar{height:10px;margin:0 0 8px}.mini{height:6px;width:70px;flex:none}
.band{position:absolute;top:0;bottom:0;background:var(--band);border-radius:99px}
.tick{position:absolute;top:-3px;bottom:-3px;width:3px;margin-left:-1.5px;background:var(--acc);border-radius:2px}
.mini .tick{top:-2px;bottom:-2px;width:2px;margin-left:-1px}
.grid{display:grid;grid-template-columns:repeat(auto-fit,minmax(min(560px,100%),1fr));gap:14px}
.panel.wide{grid-column:1/-1}
.panel{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:14px 16px;overflow-x:auto}
table{border-collapse:collapse;width:100%;font-variant-numeric:tabular-nums}
th{font-size:11.5px;text-transform:uppercase;letter-spacing:.5px;color:var(--mut);font-weight:600;text-align:left;padding:4px 8px;border-bottom:1px solid var(--line)}
td{padding:5px 8px;border-bottom:1px solid #f0f2f6;white-space:nowrap}
tr:last-child td{border-bottom:0}
.n{text-align:right}.key{font-weight:500}
tr.link{cursor:pointer}tr.link:hover td{background:#f5f8ff}
.rc{display:flex;align-items:center;gap:7px}.rc .num{font-weight:600;min-width:34px;text-align:right}
.rc .ci{color:var(--mut);font-size:12px}.rate.none{color:var(--mut)}
.share{display:flex;align-items:center;gap:8px}
.hbar{width:110px;height:6px;background:#e9edf4;border-radius:99px;overflow:hidden}
.hbar span{display:block;height:100%;background:var(--bad);opacity:.75}.hbar.t span{background:var(--acc)}
.dot{display:inline-block;width:8px;height:8px;border-radius:50%;margin-right:7px;background:var(--bad)}
.dot.warn{background:var(--warn)}.dot.muted{background:var(--muted)}.dot.ok{background:var(--ok)}
.note,.empty{color:var(--mut);font-size:12.5px;margin:8px 0 0}.fails{color:var(--mut);font-size:12.5px}
.filters{position:sticky;top:0;z-index:5;display:flex;flex-wrap:wrap;align-items:center;gap:10px 16px;background:rgba(244,246,250,.94);backdrop-filter:blur(6px);padding:10px 0;border-bottom:1px solid var(--line)}
.filters label{display:flex;align-items:center;gap:6px;color:var(--mut);font-size:12.5px}
select,input,button{font:inherit;font-size:13px;border:1px solid #cfd6e2;border-radius:7px;padding:5px 8px;background:#fff;color:var(--fg)}
button{cursor:pointer}button:hover{background:#f2f5fb}
.count{margin-left:auto;font-weight:600}
.legend{display:flex;flex-wrap:wrap;gap:6px 18px;color:var(--mut);font-size:12.5px;margin:10px 0 12px}
.legend span{display:flex;align-items:center;gap:6px}
.sw{display:inline-block;width:16px;height:16px;border-radius:4px;background:#fff;border:3px solid #d0d5dd}
.sw.truth{border-color:var(--ok)}.sw.chosen{border-color:#d0d5dd;box-shadow:0 0 0 2px #fff,0 0 0 4px var(--acc)}
.sw.chosen.wrong{box-shadow:0 0 0 2px #fff,0 0 0 4px var(--bad)}.sw.hidden{border-style:dashed}
.eps{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(580px,100%),1fr));gap:14px}
.ep{background:var(--card);border:1px solid var(--line);border-radius:12px;padding:12px 14px;box-shadow:0 1px 2px rgba(16,24,40,.04)}
.ep[hidden]{display:none}
.ep-head{display:flex;align-items:center;gap:10px;flex-wrap:wrap}
.ep-head .id{font-weight:600}.ep .style{color:var(--mut);font-size:12px;margin:-6px 0 10px}
.chip{background:#e8efff;color:#1d4ed8;border-radius:99px;padding:1px 9px;font-size:12px;font-weight:600}
.badge{margin-left:auto;border-radius:99px;padding:2px 10px;font-size:12px;font-weight:600}
.badge.ok,.g.ok{background:var(--okbg);color:#166534}.badge.bad,.g.bad{background:var(--badbg);color:#991b1b}
.badge.warn,.g.warn{background:var(--warnbg);color:#92400e}.badge.muted,.g.muted{background:var(--mutedbg);color:#374151}
.g{border-radius:5px;padding:1px 7px;font-size:12px;font-weight:600}
.cmd{font-size:16px;margin:8px 0 8px;font-weight:500}
.crops{display:flex;flex-wrap:wrap;gap:12px 10px;padding-top:4px}
.crop{position:relative;margin:0;width:100px}
.crop img,.crop .ph{display:block;width:100px;height:100px;border-radius:8px;border:4px solid #d0d5dd;object-fit:cover;background:#f2f4f7}
.crop.truth img,.crop.truth .ph{border-color:var(--ok)}
.crop.chosen img,.crop.chosen .ph{box-shadow:0 0 0 2px #fff,0 0 0 5px var(--acc)}
.crop.chosen.wrong img,.crop.chosen.wrong .ph{box-shadow:0 0 0 2px #fff,0 0 0 5px var(--bad)}
.crop.hidden img,.crop.hidden .ph{border-style:dashed;opacity:.8}
.ph{display:flex!important;align-items:center;justify-content:center;color:#98a2b3;font-size:12px;text-align:center}
.tag{position:absolute;top:-8px;left:50%;transform:translateX(-50%);z-index:2;background:var(--acc);color:#fff;font-size:10.5px;font-weight:700;letter-spacing:.4px;text-transform:uppercase;padding:1px 7px;border-radius:99px}
.crop.wrong .tag{background:var(--bad)}
figcaption{margin-top:5px;font-size:12px;line-height:1.3}
figcaption .nm,figcaption .cls{overflow:hidden;text-overflow:ellipsis;white-space:nowrap}figcaption .nm{font-weight:600}
.cls{color:var(--mut);font-size:12px}
.sc{display:flex;gap:6px;align-items:center;font-variant-numeric:tabular-nums}
.rank{color:var(--mut)}.score{font-weight:600}
.flag{position:absolute;top:74px;left:7px;white-space:nowrap;background:var(--warnbg);color:#92400e;border-radius:4px;padding:0 4px;font-size:10.5px}
.outcome{margin-top:10px;padding-top:9px;border-top:1px solid #f0f2f6;font-size:13px}
.facts{color:var(--mut)}.detail{color:#475467;font-size:12.5px;margin-top:4px;white-space:pre-wrap}
.run details{background:var(--card);border:1px solid var(--line);border-radius:10px;padding:8px 14px;margin-bottom:10px}
.run summary{cursor:pointer;font-weight:600}
pre{font-size:12px;overflow:auto;max-height:420px;margin:8px 0 0}
footer{color:var(--mut);font-size:12px;padding:24px 24px 40px}
"#;

/// The page's script: the episode filters.
const JS: &str = r#"
(function(){
  var eps=[].slice.call(document.querySelectorAll('.ep'));
  var sels=[].slice.call(document.querySelectorAll('.filters select'));
  var text=document.getElementById('f-text'),count=document.getElementById('count');
  var none=document.getElementById('none');
  function apply(){
    var q=text.value.trim().toLowerCase(),n=0;
    eps.forEach(function(e){
      var ok=sels.every(function(s){return !s.value||e.getAttribute('data-'+s.getAttribute('data-key'))===s.value;})
        &&(!q||e.getAttribute('data-text').indexOf(q)>=0);
      e.hidden=!ok;if(ok)n++;
    });
    count.textContent=n+' of '+eps.length+' episodes shown';
    none.hidden=n>0||eps.length===0;
  }
  sels.forEach(function(s){s.addEventListener('change',apply);});
  text.addEventListener('input',apply);
  document.getElementById('f-reset').addEventListener('click',function(){
    sels.forEach(function(s){s.value='';});text.value='';apply();
  });
  [].slice.call(document.querySelectorAll('tr.link')).forEach(function(tr){
    tr.addEventListener('click',function(){
      var s=document.getElementById('f-'+tr.getAttribute('data-set'));
      if(!s)return;s.value=tr.getAttribute('data-value');apply();
      document.getElementById('episodes').scrollIntoView({behavior:'smooth'});
    });
  });
  apply();
})();
"#;
