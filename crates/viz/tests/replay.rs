//! The replay page: self-contained (no network), the embedded episode round-trips, and in
//! headless Chromium its self-test passes, it reports no script error, and screenshots at
//! two steps are non-blank and differ. Chromium tests skip with a message when it is
//! absent, and fail when `CI=true`.

mod support;

use drone_env::EpisodeRecord;
use std::path::{Path, PathBuf};
use std::process::Command;
use viz::synthetic::{SyntheticSpec, episode};
use viz::{RgbImage, VizError, replay_html, write_replay};

fn ep() -> EpisodeRecord {
    episode(&SyntheticSpec {
        t_max: 30,
        ..SyntheticSpec::default()
    })
}

fn embedded_json(html: &str) -> &str {
    let open = r#"<script id="episode" type="application/json">"#;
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
    let embedded = embedded_json(&html);
    let back: EpisodeRecord = serde_json::from_str(embedded).expect("embedded JSON parses");
    assert_eq!(
        (back.frames.len(), back.world.n_users, back.seed),
        (rec.frames.len(), rec.world.n_users, rec.seed)
    );
    // Exactly the record's JSON (serde_json's float parsing may differ in the last ulp, so
    // the text is compared rather than the parsed numbers).
    let want = serde_json::to_string(&rec).expect("json");
    assert!(
        embedded.replace("\\u003c", "<") == want,
        "embedded JSON is not the record's JSON"
    );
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
