//! The breakdown tables of the page: by group (side, verb, class, scene), cluster-bootstrap
//! intervals, reason counts, grasps by class and stage times.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use crate::bench::markdown::duration;
use crate::bench::metrics::{GroupStats, Summary};

use super::html::{esc, outcome_class, pct, rate_td};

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
        let attr = link_attr(filter, k);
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
        let attr = link_attr(filter, reason);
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

/// Grasps by class of the grasped object (nothing when no grasp was attempted).
fn grasp_class_table(out: &mut String, s: &Summary) {
    if s.grasp_by_class.is_empty() {
        return;
    }
    out.push_str(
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
            out,
            "<tr><td class=\"key\">{}</td><td class=\"n\">{}</td>{}<td class=\"fails\">{}</td></tr>",
            esc(k),
            g.attempts,
            rate_td(g.grasp_success, g.grasp_success_ci95, g.attempts),
            fails.join(", ")
        );
    }
    out.push_str("</tbody></table></div>");
}

/// The "Breakdown" section: by answer side (with the cluster intervals), verb, class and
/// scene, failure reasons, grasp failures, grasps by class, stage times.
pub(super) fn breakdown(h: &mut String, s: &Summary) {
    h.push_str("<h2>Breakdown</h2><section class=\"grid\">");
    let sides: BTreeMap<String, GroupStats> = s
        .by_answer_side
        .iter()
        .map(|(k, v)| (k.clone(), v.stats.clone()))
        .collect();
    group_table(
        h,
        "By side of the answer's class (official split; test = unseen in training)",
        "answers",
        &sides,
        None,
    );
    side_cluster_note(h, s);
    group_table(h, "By verb", "verb", &s.by_verb, Some("verb"));
    group_table(
        h,
        "By class of the right object",
        "class",
        &s.by_class,
        None,
    );
    group_table(h, "By scene", "scene", &s.by_scene, Some("scene"));
    count_table(
        h,
        "Failure reasons",
        "reason",
        &s.failures,
        s.episodes,
        "episodes",
        Some("outcome"),
    );
    count_table(
        h,
        "Grasp failures",
        "reason",
        &s.grasp_failures,
        s.grasp_attempts,
        "grasps",
        None,
    );
    grasp_class_table(h, s);
    timing_table(h, s);
    h.push_str("</section>");
}

/// The attributes that make a table row set the episode filter `filter` to `value` when
/// clicked; empty when the table has no filter.
fn link_attr(filter: Option<&str>, value: &str) -> String {
    filter.map_or(String::new(), |f| {
        format!(
            " class=\"link\" data-set=\"{}\" data-value=\"{}\" title=\"show these episodes\"",
            f,
            esc(value)
        )
    })
}
