//! The pictures of a run folder, drawn from its recorded evaluation episodes and the decisions
//! beside them: `trajectories.png`, `decisions.png`, one replay page per episode — and the
//! side-by-side replay page of two runs.

use std::path::{Path, PathBuf};

use drone_env::EpisodeRecord;
use trainer::DecisionRecord;

use crate::one::RunError;

/// One recorded episode of a run folder: its name (`final_eval_0`, …), the record and the
/// decisions beside it.
struct Episode {
    name: String,
    record: EpisodeRecord,
    decisions: Option<DecisionRecord>,
}

/// A run folder's recorded episodes, sorted by name, each with its decisions (`None` for a
/// scripted run or a folder from before decisions were recorded).
fn load_run(dir: &Path) -> Result<Vec<Episode>, RunError> {
    let failed = |cause| RunError::Train {
        dir: dir.to_path_buf(),
        cause: Box::new(cause),
    };
    let episodes = trainer::load_episodes::<EpisodeRecord>(dir).map_err(failed)?;
    episodes
        .into_iter()
        .map(|(name, record)| {
            let decisions = trainer::load_decisions(dir, &name).map_err(failed)?;
            Ok(Episode {
                name,
                record,
                decisions,
            })
        })
        .collect()
}

/// The folder's name, for titles.
fn run_name(dir: &Path) -> String {
    dir.file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("run")
        .to_string()
}

fn draw_error(path: &Path) -> impl FnOnce(viz::VizError) -> RunError {
    let path = path.to_path_buf();
    move |cause| RunError::Draw {
        path,
        cause: Box::new(cause),
    }
}

/// The evaluation episode index of a recorded episode's name (`final_eval_3_malfunction` → 3).
fn episode_index(name: &str) -> Option<usize> {
    let rest = name.strip_prefix("final_eval_")?;
    rest.split('_').next()?.parse().ok()
}

/// `trajectories.png` (the first recorded episode), `decisions.png` (the episode with a
/// malfunction when one was recorded, else the first; only when the run recorded decisions)
/// and one replay page per recorded episode — with its decision panel when it has decisions —
/// in the run folder. Returns the files written.
pub fn draw_run_pictures(dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let episodes = load_run(dir)?;
    let run = run_name(dir);
    let mut written = Vec::new();
    if let Some(first) = episodes.first() {
        let t_max = first.record.frames.len().saturating_sub(1);
        let path = dir.join("trajectories.png");
        viz::trajectories_png(&first.record, &path, &viz::snapshot_steps(t_max, 5))
            .map_err(draw_error(&path))?;
        written.push(path);
    }
    let pick = episodes
        .iter()
        .find(|e| e.name.ends_with("_malfunction") && e.decisions.is_some())
        .or_else(|| episodes.iter().find(|e| e.decisions.is_some()));
    if let Some(e) = pick
        && let Some(d) = &e.decisions
    {
        let path = dir.join("decisions.png");
        let title = format!("{run} — {} (decisions)", e.name);
        viz::decisions_png(&e.record, d, &title, &path).map_err(draw_error(&path))?;
        written.push(path);
    }
    for e in &episodes {
        let path = dir.join(format!("replay-{}.html", e.name));
        let pane = viz::ReplayPane {
            label: &run,
            record: &e.record,
            decisions: e.decisions.as_ref(),
        };
        viz::write_replay_page(&format!("{run} — {}", e.name), &[pane], &path)
            .map_err(draw_error(&path))?;
        written.push(path);
    }
    Ok(written)
}

/// The episode of evaluation index `index` in `episodes` of run `dir`, or — with no index — the
/// one with a malfunction when recorded, else index 0. Missing: an error for the page `out`.
fn choose<'a>(
    dir: &Path,
    episodes: &'a [Episode],
    index: Option<usize>,
    out: &Path,
) -> Result<&'a Episode, RunError> {
    let found = match index {
        Some(k) => episodes.iter().find(|e| episode_index(&e.name) == Some(k)),
        None => episodes
            .iter()
            .find(|e| e.name.ends_with("_malfunction"))
            .or_else(|| episodes.iter().find(|e| episode_index(&e.name) == Some(0))),
    };
    found.ok_or_else(|| {
        let names: Vec<&str> = episodes.iter().map(|e| e.name.as_str()).collect();
        let held = if names.is_empty() {
            "none".to_string()
        } else {
            names.join(", ")
        };
        let wanted = index.map_or("to compare".to_string(), |k| k.to_string());
        draw_error(out)(viz::VizError::InvalidInput(format!(
            "{}: no recorded evaluation episode {wanted} (episodes/ holds: {held})",
            dir.display()
        )))
    })
}

/// One page playing the same evaluation episode of runs `a` and `b` in lockstep, with both
/// decision panels, written to `out`. The episode is evaluation episode `index` (default: run
/// `a`'s episode with a malfunction when it recorded one, else episode 0), which both runs must
/// have recorded, with the same layout, reset seed, length and failures (else an error saying
/// what differs). Returns the episode's name.
pub fn write_side_by_side(
    a: &Path,
    b: &Path,
    index: Option<usize>,
    out: &Path,
) -> Result<String, RunError> {
    let (ea, eb) = (load_run(a)?, load_run(b)?);
    let first = choose(a, &ea, index, out)?;
    let k = episode_index(&first.name);
    let second = choose(b, &eb, k, out)?;
    let (name_a, name_b) = (run_name(a), run_name(b));
    let panes = [
        viz::ReplayPane {
            label: &name_a,
            record: &first.record,
            decisions: first.decisions.as_ref(),
        },
        viz::ReplayPane {
            label: &name_b,
            record: &second.record,
            decisions: second.decisions.as_ref(),
        },
    ];
    let title = format!("{name_a} vs {name_b} — {}", first.name);
    viz::write_replay_page(&title, &panes, out).map_err(draw_error(out))?;
    Ok(first.name.clone())
}

#[cfg(test)]
mod tests {
    use super::episode_index;

    #[test]
    fn episode_names_give_their_evaluation_index() {
        let check = |name: &str, k: Option<usize>| assert_eq!(episode_index(name), k, "{name}");
        check("final_eval_0", Some(0));
        check("final_eval_3_malfunction", Some(3));
        check("final_eval_12", Some(12));
        check("other", None);
        check("final_eval_x", None);
    }
}
