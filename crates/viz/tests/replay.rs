//! The replay page: self-contained (no network), the embedded episode round-trips, and in
//! headless Chromium its self-test passes, it reports no script error, and screenshots at
//! two steps are non-blank and differ; its decision panels (read from the DOM) show each
//! drone's recorded values and action at the step shown, and a side-by-side page keeps both
//! episodes at the same step. Chromium tests skip with a message when it is absent, and fail
//! when `CI=true`.

mod support;

use drone_env::EpisodeRecord;
use std::path::{Path, PathBuf};
use std::process::Command;
use trainer::{DecisionRecord, ValueKind};
use viz::synthetic::{SyntheticSpec, decisions, episode};
use viz::{
    ReplayPane, RgbImage, VizError, replay_html, replay_page, write_replay, write_replay_page,
};

fn ep() -> EpisodeRecord {
    episode(&SyntheticSpec {
        t_max: 30,
        ..SyntheticSpec::default()
    })
}

fn embedded_json(html: &str) -> &str {
    let open = r#"<script id="replay" type="application/json">"#;
    let start = html.find(open).expect("episode script") + open.len();
    let len = html[start..]
        .find("</script>")
        .expect("end of episode script");
    &html[start..start + len]
}

#[test]
fn the_page_is_self_contained_and_embeds_the_episode() {
    let rec = ep();
    let title = "nominal </script><b>\"quantum\" & co</b>";
    let html = replay_html(&rec, title).expect("page");
    for banned in ["http://", "https://", "src=", "<link", "import(", "fetch("] {
        assert!(
            !html.contains(banned),
            "page refers to something outside itself: {banned}"
        );
    }
    let embedded: serde_json::Value =
        serde_json::from_str(embedded_json(&html)).expect("embedded JSON parses");
    let back: EpisodeRecord =
        serde_json::from_value(embedded["panes"][0]["episode"].clone()).expect("record");
    assert_eq!(back, rec, "the embedded episode is the record, bit for bit");
    assert!(embedded["panes"][0]["decisions"].is_null());
    assert!(
        html.contains("nominal &lt;/script&gt;&lt;b&gt;&quot;quantum&quot; &amp; co&lt;/b&gt;")
    );
    assert_eq!(
        html.matches("</script>").count(),
        2,
        "the title or data closed a script element"
    );
}

#[test]
fn bad_records_are_refused() {
    let mut rec = ep();
    rec.frames.clear();
    assert!(matches!(
        replay_html(&rec, "x"),
        Err(VizError::InvalidRecord(_))
    ));
    let mut rec = ep();
    rec.frames[30].users.pop();
    assert!(matches!(
        replay_html(&rec, "x"),
        Err(VizError::InvalidRecord(_))
    ));
}

fn chromium_args(profile: &Path) -> Vec<String> {
    [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
    ]
    .iter()
    .map(|s| s.to_string())
    .chain([format!("--user-data-dir={}", profile.display())])
    .collect()
}

fn url(path: &Path, hash: &str) -> String {
    format!(
        "file://{}#{hash}",
        path.canonicalize().expect("absolute path").display()
    )
}

fn dump_dom(chromium: &Path, work: &Path, page: &Path, hash: &str) -> String {
    let profile = tempfile::tempdir_in(work).expect("profile");
    let out = Command::new(chromium)
        .args(chromium_args(profile.path()))
        .arg("--dump-dom")
        .arg(url(page, hash))
        .output()
        .expect("run chromium");
    assert!(
        out.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn screenshot(chromium: &Path, work: &Path, page: &Path, hash: &str, name: &str) -> RgbImage {
    let profile = tempfile::tempdir_in(work).expect("profile");
    let shot = work.join(name);
    let out = Command::new(chromium)
        .args(chromium_args(profile.path()))
        .arg(format!("--screenshot={}", shot.display()))
        .arg("--window-size=640,900")
        .arg(url(page, hash))
        .output()
        .expect("run chromium");
    assert!(
        out.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    RgbImage::from_png(&std::fs::read(&shot).expect("screenshot written"))
        .expect("screenshot decodes")
}

fn page(dir: &Path, rec: &EpisodeRecord) -> PathBuf {
    let path = dir.join("replay.html");
    write_replay(rec, "test episode", &path).expect("write");
    path
}

fn selftest_verdict(dom: &str) -> &str {
    let open = r#"<div id="selftest" data-verdict=""#;
    let start = dom
        .find(open)
        .unwrap_or_else(|| panic!("no verdict in the DOM:\n{dom}"))
        + open.len();
    &dom[start..start + 4]
}

/// The self-test's verdict text (its first 600 characters).
fn verdict_text(dom: &str) -> &str {
    let start = dom.find("SELFTEST").unwrap_or(0);
    let end = dom[start..].find("</div>").map_or(dom.len(), |e| start + e);
    &dom[start..end.min(start + 600)]
}

fn script_errors(dom: &str) -> &str {
    let start = dom.find(r#"<pre id="errors""#).expect("errors element");
    let body = &dom[start..];
    let open_end = body.find('>').expect(">") + 1;
    let close = body.find("</pre>").expect("</pre>");
    &body[open_end..close]
}

#[test]
fn chromium_selftest_passes_without_script_errors() {
    let Some(chromium) = support::chromium() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let page = page(dir.path(), &ep());
    let dom = dump_dom(&chromium, dir.path(), &page, "selftest");
    assert_eq!(script_errors(&dom), "", "the page reported script errors");
    assert_eq!(
        selftest_verdict(&dom),
        "PASS",
        "{}",
        &dom[dom.find("SELFTEST").unwrap_or(0)..][..200.min(dom.len())]
    );
    let dom = dump_dom(&chromium, dir.path(), &page, "step=12");
    assert_eq!(script_errors(&dom), "");
    assert!(
        dom.contains("t = 12 / 30"),
        "the #step= fragment did not select step 12"
    );
}

#[test]
fn chromium_selftest_can_fail() {
    let Some(chromium) = support::chromium() else {
        return;
    };
    // An episode where nothing ever moves: the self-test's "the scene changes" check fails.
    let mut rec = ep();
    let first = rec.frames[0].clone();
    for (t, f) in rec.frames.iter_mut().enumerate() {
        *f = drone_env::Frame { t, ..first.clone() };
    }
    let dir = tempfile::tempdir().expect("tmp");
    let page = page(dir.path(), &rec);
    let dom = dump_dom(&chromium, dir.path(), &page, "selftest");
    assert_eq!(selftest_verdict(&dom), "FAIL");
    assert!(dom.contains("scene at t = 0 differs from t = 30"));
}

#[test]
fn chromium_screenshots_at_two_steps_are_drawn_and_differ() {
    let Some(chromium) = support::chromium() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let page = page(dir.path(), &ep());
    let a = screenshot(&chromium, dir.path(), &page, "step=3", "a.png");
    let b = screenshot(&chromium, dir.path(), &page, "step=25", "b.png");
    assert_eq!((a.width, a.height), (b.width, b.height));
    for (name, img) in [("step 3", &a), ("step 25", &b)] {
        let non_white = img
            .pixels
            .chunks(3)
            .filter(|p| p.iter().any(|&c| c < 240))
            .count();
        let total = (img.width * img.height) as usize;
        assert!(
            non_white * 20 > total,
            "{name}: screenshot is (nearly) blank: {non_white}/{total} drawn pixels"
        );
        let first = &img.pixels[..3];
        assert!(
            img.pixels.chunks(3).any(|p| p != first),
            "{name}: a single colour"
        );
    }
    let differing = a
        .pixels
        .chunks(3)
        .zip(b.pixels.chunks(3))
        .filter(|(x, y)| x != y)
        .count();
    assert!(
        differing > 1000,
        "screenshots at steps 3 and 25 differ in only {differing} pixels"
    );
}

/// The synthetic episode with a failure (drone 1 at step 20) and its synthetic decisions.
fn decided(values: ValueKind, seed: u64) -> (EpisodeRecord, DecisionRecord) {
    let rec = ep();
    let d = decisions(&rec, values, seed);
    (rec, d)
}

#[test]
fn decision_records_that_do_not_fit_their_episode_are_refused() {
    let (rec, good) = decided(ValueKind::QValues, 1);
    let check = |edit: &dyn Fn(&mut DecisionRecord), what: &str| {
        let mut d = good.clone();
        edit(&mut d);
        let pane = ReplayPane {
            label: "a",
            record: &rec,
            decisions: Some(&d),
        };
        match replay_page("x", &[pane]) {
            Err(VizError::InvalidRecord(m)) => assert!(m.contains(what), "{m}"),
            other => panic!("{what}: {:?}", other.map(|_| ())),
        }
    };
    check(&|d| drop(d.steps.pop()), "29 steps for an episode of 30");
    check(
        &|d| d.steps[3][0].values.push(0.0),
        "step 4, drone 0: 6 values",
    );
    check(
        &|d| d.steps[3][0].obs.pop().map(|_| ()).unwrap_or(()),
        "observation entries",
    );
    check(
        &|d| d.steps[0].swap(0, 1),
        "step 1: agent 0 is not a drone alive",
    );
    check(
        &|d| d.steps[25][1].agent = 1,
        "step 26: agent 1 is not a drone alive",
    );
    check(
        &|d| d.steps[2][0].action = (d.steps[2][0].action + 1) % 5,
        "step 3, drone 0: action",
    );
    let ok = ReplayPane {
        label: "a",
        record: &rec,
        decisions: Some(&good),
    };
    assert!(replay_page("x", &[ok]).is_ok());
}

#[test]
fn two_panes_must_show_the_same_episode() {
    let (a, da) = decided(ValueKind::QValues, 1);
    let pane = |label, record, decisions| ReplayPane {
        label,
        record,
        decisions,
    };
    let other_seed = episode(&SyntheticSpec {
        t_max: 30,
        seed: 8,
        ..SyntheticSpec::default()
    });
    let other_failure = episode(&SyntheticSpec {
        t_max: 30,
        failure: Some((2, 20)),
        ..SyntheticSpec::default()
    });
    let mut reseeded = a.clone();
    reseeded.seed = Some(99);
    for (b, what) in [
        (&other_seed, "world (area, hotspots, drones, users)"),
        (&reseeded, "reset seed Some(7) vs Some(99)"),
        (
            &other_failure,
            "failures (step, drones) [(20, [1])] vs [(20, [2])]",
        ),
    ] {
        match replay_page("x", &[pane("run-a", &a, Some(&da)), pane("run-b", b, None)]) {
            Err(VizError::InvalidInput(m)) => {
                assert!(
                    m.contains("`run-a` and `run-b` are not the same episode"),
                    "{m}"
                );
                assert!(m.contains(what), "{m}");
            }
            other => panic!("{what}: {:?}", other.map(|_| ())),
        }
    }
}

/// The value of attribute `name` in the start tag `tag`.
fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
    let open = format!(" {name}=\"");
    let start = tag.find(&open)? + open.len();
    Some(&tag[start..start + tag[start..].find('"')?])
}

/// The start tags of the drone panels inside `<div … id="decisions-{pane}">`, in order.
fn panel_tags(dom: &str, pane: usize) -> Vec<&str> {
    let open = format!("id=\"decisions-{pane}\"");
    let start = dom.find(&open).unwrap_or_else(|| panic!("no panel {pane}"));
    let end = dom[start..]
        .find("class=\"chart\"")
        .map_or(dom.len(), |e| start + e);
    let mut tags = Vec::new();
    let mut rest = &dom[start..end];
    while let Some(k) = rest.find("<div class=\"drone") {
        let tag_end = rest[k..].find('>').expect("end of tag") + k;
        tags.push(&rest[k..=tag_end]);
        rest = &rest[tag_end..];
    }
    tags
}

/// What pane `pane` of the DOM shows for every drone at step `t`, against the decisions of
/// step `t`: the step, the values (every bit), the chosen action, greyed exactly when failed.
fn check_panel_against_record(
    dom: &str,
    pane: usize,
    t: usize,
    rec: &EpisodeRecord,
    d: &DecisionRecord,
) {
    let tags = panel_tags(dom, pane);
    assert_eq!(tags.len(), rec.world.n_drones, "one panel per drone");
    for (i, tag) in tags.iter().enumerate() {
        assert_eq!(attr(tag, "data-drone"), Some(i.to_string().as_str()));
        assert_eq!(
            attr(tag, "data-step"),
            Some(t.to_string().as_str()),
            "pane {pane} drone {i}"
        );
        let failed = !rec.frames[t].alive[i];
        assert_eq!(
            attr(tag, "class").is_some_and(|c| c.contains("failed")),
            failed
        );
        match d.steps[t - 1].iter().find(|x| x.agent == i) {
            Some(dec) => {
                let shown: Vec<u64> = attr(tag, "data-values")
                    .expect("values")
                    .split(' ')
                    .map(|v| v.parse::<f64>().expect("number").to_bits())
                    .collect();
                let recorded: Vec<u64> = dec.values.iter().map(|v| v.to_bits()).collect();
                assert_eq!(shown, recorded, "pane {pane} drone {i} step {t}");
                assert_eq!(
                    attr(tag, "data-action"),
                    Some(dec.action.to_string().as_str())
                );
            }
            None => assert_eq!(attr(tag, "data-values"), None, "drone {i} decided nothing"),
        }
    }
}

#[test]
fn chromium_decision_panel_shows_the_recorded_values_and_action_of_the_step() {
    let Some(chromium) = support::chromium() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let (rec, d) = decided(ValueKind::QValues, 3);
    let path = dir.path().join("decided.html");
    let pane = ReplayPane {
        label: "quantum",
        record: &rec,
        decisions: Some(&d),
    };
    write_replay_page("decisions", &[pane], &path).expect("write");
    let dom = dump_dom(&chromium, dir.path(), &path, "selftest");
    assert_eq!(script_errors(&dom), "");
    assert_eq!(selftest_verdict(&dom), "PASS", "{}", verdict_text(&dom));
    assert!(
        dom.contains("data-resources=\"0\""),
        "the page loaded a resource"
    );
    // before, at and after drone 1's failure (step 20)
    for t in [1, 7, 19, 20, 30] {
        let dom = dump_dom(&chromium, dir.path(), &path, &format!("step={t}"));
        check_panel_against_record(&dom, 0, t, &rec, &d);
    }
    let dom = dump_dom(&chromium, dir.path(), &path, "step=20");
    assert!(
        dom.contains("failed at step 20"),
        "the failed drone's panel says when"
    );
}

#[test]
fn chromium_side_by_side_keeps_both_episodes_at_the_same_step() {
    let Some(chromium) = support::chromium() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tmp");
    let (rec, qd) = decided(ValueKind::QValues, 3);
    let (_, pd) = decided(ValueKind::Probabilities, 4);
    let path = dir.path().join("side.html");
    let panes = [
        ReplayPane {
            label: "quantum",
            record: &rec,
            decisions: Some(&qd),
        },
        ReplayPane {
            label: "qmacn",
            record: &rec,
            decisions: Some(&pd),
        },
    ];
    write_replay_page("side by side", &panes, &path).expect("write");
    let dom = dump_dom(&chromium, dir.path(), &path, "selftest");
    assert_eq!(script_errors(&dom), "");
    assert_eq!(selftest_verdict(&dom), "PASS", "{}", verdict_text(&dom));
    for t in [5, 20, 30] {
        let dom = dump_dom(&chromium, dir.path(), &path, &format!("step={t}"));
        let steps: Vec<&str> = dom
            .match_indices("class=\"pstatus\"")
            .map(|(k, _)| {
                let tag = &dom[dom[..k].rfind('<').expect("<")..];
                attr(&tag[..tag.find('>').expect(">")], "data-step").expect("step")
            })
            .collect();
        assert_eq!(
            steps,
            [t.to_string(), t.to_string()],
            "both panes at step {t}"
        );
        check_panel_against_record(&dom, 0, t, &rec, &qd);
        check_panel_against_record(&dom, 1, t, &rec, &pd);
    }
}
