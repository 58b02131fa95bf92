//! The page's small pieces: escaping, crops as data URIs, percentages, interval bars, rate
//! cells, headline cards and outcome colours.

use std::fmt::Write as _;
use std::path::{Component, Path};

use base64::Engine as _;

/// Escapes text for HTML element content and quoted attribute values.
pub(super) fn esc(s: &str) -> String {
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
pub(super) fn crop_data_uri(run_dir: &Path, rel: &str) -> Option<String> {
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
pub(super) fn pct(x: f64) -> String {
    format!("{:.1}%", 100.0 * x)
}

/// An interval bar: the 95% interval as a band, the rate as a tick, on a 0-100% track.
pub(super) fn ci_bar(rate: f64, ci: [f64; 2], class: &str) -> String {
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
pub(super) fn rate_td(rate: f64, ci: [f64; 2], n: usize) -> String {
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
pub(super) fn card(
    out: &mut String,
    label: &str,
    rate: f64,
    ci: [f64; 2],
    k: usize,
    n: usize,
    of: &str,
) {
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

/// The CSS class of an outcome's colour.
pub(super) fn outcome_class(outcome: &str) -> &'static str {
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
