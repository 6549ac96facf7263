//! The replay page: one self-contained HTML file — the episodes' JSON embedded, no network, no
//! build step — playing one episode, or the same episode of two runs side by side in lockstep.
//! Each pane draws the scene of [`crate::render_snapshot`] on a canvas with the chosen actions
//! as arrows, a chart of support rate and QoS with a marker at the current step, and (when the
//! run recorded them) a decision panel: per drone the five actions' values as bars with the
//! chosen one marked, the readout before the head, and what the drone saw (unserved users per
//! quadrant, the fraction it serves); a failed drone's panel is greyed from its failure step.
//! Controls: play/pause, a step slider, a speed choice; keyboard space (play/pause), ← and →
//! (one step); hovering a drone highlights its users and its panel (in every pane).
//!
//! Step `t` (`t ≥ 1`) shows state `t` and the decisions of step `t`, the ones that led from
//! state `t − 1` to it (so the arrows point along the move just made); state 0 has none.
//!
//! URL fragments: `#step=N` opens at step `N` (paused); `#selftest` steps through the whole
//! episode, checks the page's own state (every panel against the embedded decisions, the
//! keyboard, hovering, that no resource was loaded) and writes a verdict into
//! `<div id="selftest">` (`SELFTEST PASS` / `SELFTEST FAIL: …`). Script errors are written into
//! `<pre id="errors">` by `window.onerror`. Both are what the headless-Chromium tests read.

use crate::{VizError, image::write_atomic, snapshot::validate};
use drone_env::{ACTION_COUNT, ACTION_NAMES, EpisodeRecord, ObservationLayout};
use serde::Serialize;
use std::path::Path;
use trainer::DecisionRecord;

const TEMPLATE: &str = include_str!("replay.html");

/// One run's side of a replay page.
#[derive(Debug, Clone, Copy)]
pub struct ReplayPane<'a> {
    /// The pane's heading (e.g. the run folder's name).
    pub label: &'a str,
    /// The episode.
    pub record: &'a EpisodeRecord,
    /// The run's decisions in it, when it recorded them (a network's run).
    pub decisions: Option<&'a DecisionRecord>,
}

/// What the page's script reads.
#[derive(Serialize)]
struct PageData<'a> {
    actions: &'a [&'a str],
    panes: Vec<PaneData<'a>>,
}

#[derive(Serialize)]
struct PaneData<'a> {
    label: &'a str,
    episode: &'a EpisodeRecord,
    decisions: Option<&'a DecisionRecord>,
    layout: ObservationLayout,
}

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

/// The replay page of one episode without decisions, as a string.
pub fn replay_html(record: &EpisodeRecord, title: &str) -> Result<String, VizError> {
    replay_page(
        title,
        &[ReplayPane {
            label: "",
            record,
            decisions: None,
        }],
    )
}

/// Write the replay page of one episode without decisions to `path` (atomically).
pub fn write_replay(record: &EpisodeRecord, title: &str, path: &Path) -> Result<(), VizError> {
    write_atomic(path, replay_html(record, title)?.as_bytes())
}

/// The replay page of `panes` (one, or two played in lockstep) as a string. Every record is
/// validated (all frames), every decision record against its episode, and two panes must show
/// the same episode: the same world, reset seed, length and failures.
pub fn replay_page(title: &str, panes: &[ReplayPane<'_>]) -> Result<String, VizError> {
    let Some(first) = panes.first() else {
        return Err(VizError::InvalidInput(
            "a replay page needs an episode".into(),
        ));
    };
    for pane in panes {
        let last = pane
            .record
            .frames
            .len()
            .checked_sub(1)
            .ok_or_else(|| VizError::InvalidRecord("the episode has no frames".into()))?;
        validate(pane.record, last)?;
        if let Some(d) = pane.decisions {
            check_decisions(pane.record, d)?;
        }
        check_same_episode(first, pane)?;
    }
    let data = PageData {
        actions: &ACTION_NAMES,
        panes: panes
            .iter()
            .map(|p| PaneData {
                label: p.label,
                episode: p.record,
                decisions: p.decisions,
                layout: ObservationLayout::of(p.record.world.n_drones),
            })
            .collect(),
    };
    // `<` only occurs inside JSON strings, where `\u003c` means the same; this keeps
    // `</script>` and `<!--` out of the script element.
    let json = serde_json::to_string(&data)?.replace('<', "\\u003c");
    let title = escape_html(title);
    let (head, tail) = TEMPLATE
        .split_once("__REPLAY_JSON__")
        .ok_or_else(|| VizError::Draw("replay template lacks its JSON slot".into()))?;
    let mut page = String::with_capacity(TEMPLATE.len() + json.len() + 2 * title.len());
    page.push_str(&head.replace("__TITLE__", &title));
    page.push_str(&json);
    page.push_str(&tail.replace("__TITLE__", &title));
    Ok(page)
}

/// Write [`replay_page`] to `path` (atomically).
pub fn write_replay_page(
    title: &str,
    panes: &[ReplayPane<'_>],
    path: &Path,
) -> Result<(), VizError> {
    write_atomic(path, replay_page(title, panes)?.as_bytes())
}

/// A decision record fits its episode: one step per environment step; per step the agents
/// alive before it, in id order, each with an observation row of the environment's width,
/// one value per action, an action in range, and the action the episode records for it.
pub(crate) fn check_decisions(record: &EpisodeRecord, d: &DecisionRecord) -> Result<(), VizError> {
    let bad = |what: String| Err(VizError::InvalidRecord(format!("decision record: {what}")));
    let steps = record.frames.len().saturating_sub(1);
    if d.steps.len() != steps {
        return bad(format!("{} steps for an episode of {steps}", d.steps.len()));
    }
    let n = record.world.n_drones;
    let obs_dim = ObservationLayout::of(n).served + 1;
    for (k, step) in d.steps.iter().enumerate() {
        let t = k + 1;
        let (before, after) = (&record.frames[k], &record.frames[t]);
        let mut previous = None;
        for dec in step {
            let i = dec.agent;
            if i >= n || previous.is_some_and(|p| p >= i) || !before.alive[i] {
                return bad(format!(
                    "step {t}: agent {i} is not a drone alive before the step, in id order"
                ));
            }
            previous = Some(i);
            if dec.values.len() != ACTION_COUNT || dec.obs.len() != obs_dim {
                return bad(format!(
                    "step {t}, drone {i}: {} values and {} observation entries, expected {ACTION_COUNT} and {obs_dim}",
                    dec.values.len(),
                    dec.obs.len()
                ));
            }
            if after.actions[i].is_some_and(|a| a != dec.action) || dec.action >= ACTION_COUNT {
                return bad(format!(
                    "step {t}, drone {i}: action {} is not the episode's {:?}",
                    dec.action, after.actions[i]
                ));
            }
        }
    }
    Ok(())
}

/// Two panes show the same evaluation episode: the same world (layout), reset seed, length
/// and failures.
fn check_same_episode(a: &ReplayPane<'_>, b: &ReplayPane<'_>) -> Result<(), VizError> {
    let (ra, rb) = (a.record, b.record);
    let failures = |r: &EpisodeRecord| -> Vec<(usize, Vec<usize>)> {
        r.frames
            .iter()
            .filter(|f| !f.newly_failed.is_empty())
            .map(|f| (f.t, f.newly_failed.clone()))
            .collect()
    };
    let differ = |what: &str, x: String, y: String| {
        Err(VizError::InvalidInput(format!(
            "`{}` and `{}` are not the same episode: {what} {x} vs {y}",
            a.label, b.label
        )))
    };
    if ra.world != rb.world {
        return differ(
            "world (area, hotspots, drones, users)",
            format!("{:?}", ra.world.hotspots),
            format!("{:?}", rb.world.hotspots),
        );
    }
    if ra.seed != rb.seed {
        return differ(
            "reset seed",
            format!("{:?}", ra.seed),
            format!("{:?}", rb.seed),
        );
    }
    if ra.frames.len() != rb.frames.len() {
        return differ(
            "frames",
            ra.frames.len().to_string(),
            rb.frames.len().to_string(),
        );
    }
    let (fa, fb) = (failures(ra), failures(rb));
    if fa != fb {
        return differ(
            "failures (step, drones)",
            format!("{fa:?}"),
            format!("{fb:?}"),
        );
    }
    Ok(())
}
