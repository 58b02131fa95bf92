//! `report.html`: one self-contained page (inline CSS and JS, crops embedded as base64 PNG
//! data URIs, no network) with a run's headline rates and breakdowns and every episode
//! (command, crops with scores, chosen and right objects marked, grasp outcome), filterable
//! by verb, outcome and scene; and [`write_summary_files`], which writes `summary.json`,
//! `summary.md` and `report.html` into a run folder, each atomically. The page is built in
//! sections: `tables.rs` (the breakdown), `episodes.rs` (the episode cards and filters), from
//! the pieces of `html.rs`, with the style and script of `style.rs`.

mod episodes;
mod html;
mod style;
mod tables;

use std::fmt::Write as _;
use std::path::Path;

use super::error::BenchError;
use super::markdown::{duration, summary_markdown};
use super::metrics::Summary;
use super::record::EpisodeRecord;

use episodes::episodes_section;
use html::{card, esc};
use style::{CSS, JS};
use tables::breakdown;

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

/// The whole page.
fn report_html(run_dir: &Path, s: &Summary, records: &[EpisodeRecord]) -> String {
    let mut sorted: Vec<&EpisodeRecord> = records.iter().collect();
    sorted.sort_by(|a, b| {
        a.index
            .cmp(&b.index)
            .then_with(|| a.episode_id.cmp(&b.episode_id))
    });
    let mut h = String::with_capacity(64 * 1024);
    page_head(&mut h, s);
    headline_cards(&mut h, s);
    breakdown(&mut h, s);
    episodes_section(&mut h, run_dir, &sorted);
    run_footer(&mut h, s);
    h
}

/// The document head and the page header: retriever, grasper, seed, episodes, wall time.
fn page_head(h: &mut String, s: &Summary) {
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
}

/// The four headline cards: retrieval top-1 and top-2, grasp success, end-to-end success.
fn headline_cards(h: &mut String, s: &Summary) {
    h.push_str("<section class=\"cards\">");
    card(
        h,
        "Retrieval top-1",
        s.retrieval_top1,
        s.retrieval_top1_ci95,
        s.retrieval_correct,
        s.episodes,
        "episodes",
    );
    card(
        h,
        "Retrieval top-2",
        s.retrieval_top2,
        s.retrieval_top2_ci95,
        s.retrieval_top2_correct,
        s.episodes,
        "episodes",
    );
    card(
        h,
        "Grasp success",
        s.grasp_success,
        s.grasp_success_ci95,
        s.grasp_successes,
        s.grasp_attempts,
        "attempted grasps",
    );
    card(
        h,
        "End-to-end success",
        s.end_to_end_success,
        s.end_to_end_success_ci95,
        s.end_to_end_successes,
        s.episodes,
        "episodes",
    );
    h.push_str("</section>");
}

/// The run's configuration and environment, the footer and the script.
fn run_footer(h: &mut String, s: &Summary) {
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
}
