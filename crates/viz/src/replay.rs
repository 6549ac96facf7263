//! The replay page: one self-contained HTML file per episode — the episode JSON embedded,
//! no network, no build step — drawing the same scene as [`crate::render_snapshot`] on a
//! canvas, with play/pause, a step slider, a speed choice and a chart of support rate and
//! QoS over the episode with a marker at the current step.
//!
//! URL fragments: `#step=N` opens at step `N` (paused); `#selftest` steps through the whole
//! episode, checks the page's own state and writes a verdict into `<div id="selftest">`
//! (`SELFTEST PASS` / `SELFTEST FAIL: …`). Script errors are written into
//! `<pre id="errors">` by `window.onerror`. Both are what the headless-Chromium test reads.

use crate::{VizError, image::write_atomic, snapshot::validate};
use drone_env::EpisodeRecord;
use std::path::Path;

const TEMPLATE: &str = include_str!("replay.html");

/// Escape text for an HTML element or attribute.
fn escape_html(s: &str) -> String {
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

/// The replay page of `record` as a string. The record is validated first (all frames).
pub fn replay_html(record: &EpisodeRecord, title: &str) -> Result<String, VizError> {
    let last = record
        .frames
        .len()
        .checked_sub(1)
        .ok_or_else(|| VizError::InvalidRecord("the episode has no frames".into()))?;
    validate(record, last)?;
    // `<` only occurs inside JSON strings, where `\u003c` means the same; this keeps
    // `</script>` and `<!--` out of the script element.
    let json = serde_json::to_string(record)?.replace('<', "\\u003c");
    let title = escape_html(title);
    let (head, tail) = TEMPLATE
        .split_once("__EPISODE_JSON__")
        .ok_or_else(|| VizError::Draw("replay template lacks its JSON slot".into()))?;
    let mut page = String::with_capacity(TEMPLATE.len() + json.len() + 2 * title.len());
    page.push_str(&head.replace("__TITLE__", &title));
    page.push_str(&json);
    page.push_str(&tail.replace("__TITLE__", &title));
    Ok(page)
}

/// Write the replay page of `record` to `path` (atomically).
pub fn write_replay(record: &EpisodeRecord, title: &str, path: &Path) -> Result<(), VizError> {
    write_atomic(path, replay_html(record, title)?.as_bytes())
}
