//! The episodes of the page: one card per episode (command, crops ranked by score, the
//! grasp) and the filters above them.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use crate::bench::markdown::duration;
use crate::bench::record::{CandidateRecord, EpisodeRecord};

use super::html::{crop_data_uri, esc, outcome_class};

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

/// The "Episodes" section: the filters (verb, outcome, scene, text) with counts, the legend
/// and every episode's card, in order.
pub(super) fn episodes_section(h: &mut String, run_dir: &Path, sorted: &[&EpisodeRecord]) {
    let mut verbs: BTreeMap<String, usize> = BTreeMap::new();
    let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
    let mut scenes: BTreeMap<String, usize> = BTreeMap::new();
    for r in sorted {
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
    select(h, "verb", "verb", &verbs);
    select(h, "outcome", "outcome", &outcomes);
    select(h, "scene", "scene", &scenes);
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
    for r in sorted {
        episode_card(h, run_dir, r);
    }
    if sorted.is_empty() {
        h.push_str("<p class=\"empty\">No episodes.</p>");
    }
    h.push_str(
        "<p id=\"none\" class=\"empty\" hidden>No episode matches the filters.</p></section>",
    );
}
