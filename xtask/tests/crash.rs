//! Runs that survive anything, with real processes and real signals on the built `xtask`
//! binary: `kill -9` during an epoch, while a checkpoint's temporary file is written (a
//! test-only pause point, `QMDRL_TEST_PAUSE`), right after a checkpoint is renamed, and between
//! the two final writes; SIGTERM and SIGHUP; a second signal; a sweep killed and run again.
//!
//! The pause points exist only with the `failpoints` cargo feature, which the binary users run
//! does not carry (tested here: its bytes hold no pause-point variable and setting one changes
//! nothing). The tests that pause build their own `xtask --features failpoints` into
//! `target/failpoints` ([`xtask_with_failpoints`]), so the workspace's main build compiles the
//! trainer once, without it.
//!
//! What "identical" means here ([`assert_same_run`]): the two run folders hold the same set of
//! files, and every file is byte-identical except `timing.csv` (wall clock), `run.lock` (it
//! names the pid of its last holder), `summary.json` (compared as JSON without its wall-time
//! fields `wall_seconds` and `env_steps_per_s`) and the TensorBoard event files (named after
//! the time and pid, and stamped with wall times), which Python TensorBoard's
//! `EventAccumulator` must read back with exactly one value per (tag, step), equal to the
//! uninterrupted run's, and the same images.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::Duration;
use testkit::{line_count, wait_until};

/// `EX_TEMPFAIL`: interrupted after checkpointing, run the same command again.
const EXIT_INTERRUPTED: i32 = 75;
/// A second signal aborts at once.
const EXIT_ABORTED: i32 = 130;
const EPOCHS: &str = "400";

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The `xtask` binary built with the `failpoints` feature, once per test binary, in its own
/// target folder (as `sse2.rs` builds the baseline in `target/sse2`).
fn xtask_with_failpoints() -> PathBuf {
    static BIN: OnceLock<PathBuf> = OnceLock::new();
    BIN.get_or_init(|| {
        let target = repo().join("target/failpoints");
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let status = Command::new(cargo)
            .current_dir(repo())
            .args([
                "build",
                "--release",
                "-p",
                "xtask",
                "--features",
                "failpoints",
            ])
            .env("CARGO_TARGET_DIR", &target)
            .status()
            .expect("cargo runs");
        assert!(status.success(), "the failpoints build of xtask failed");
        target.join("release/xtask")
    })
    .clone()
}

/// The binary users run (the test build's `xtask`, no `failpoints` feature).
fn release_xtask() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_xtask"))
}

fn xtask_at(bin: &Path) -> Command {
    let mut cmd = Command::new(bin);
    cmd.current_dir(repo())
        .env_remove("QMDRL_TEST_PAUSE")
        .env_remove("QMDRL_TEST_PAUSE_MARKER")
        .env_remove("QMDRL_SWEEP_STOP_AFTER")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

fn xtask() -> Command {
    xtask_at(&release_xtask())
}

/// `train` of the smoke scenario (checkpoints every 50 epochs, evaluations every 20).
fn train(out: &Path, extra: &[&str]) -> Command {
    train_with(xtask(), out, extra)
}

/// [`train`] on the `failpoints` build, whose pause points a test can select.
fn train_pausable(out: &Path, extra: &[&str]) -> Command {
    train_with(xtask_at(&xtask_with_failpoints()), out, extra)
}

fn train_with(mut cmd: Command, out: &Path, extra: &[&str]) -> Command {
    cmd.args(["train", "--scenario", "scenarios/smoke.toml"])
        .args(["--policy", "quantum", "--seed", "3", "--threads", "1"])
        .args(["--epochs", EPOCHS, "--out"])
        .arg(out)
        .args(extra);
    cmd
}

/// Run to completion; return (status, stdout, stderr).
fn finish(mut cmd: Command) -> (ExitStatus, String, String) {
    let out = cmd.output().expect("xtask runs");
    (
        out.status,
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn wait(child: Child) -> (ExitStatus, String, String) {
    let out = child.wait_with_output().expect("waits");
    (
        out.status,
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn signal(child: &Child, sig: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{sig}"), &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(ok.success(), "kill -{sig}");
}

/// Kill -9 once `metrics.csv` has at least `n` rows (header included).
fn kill_after_rows(mut cmd: Command, dir: &Path, n: usize) {
    let mut child = cmd.spawn().expect("spawns");
    let metrics = dir.join("metrics.csv");
    wait_until(&mut child, &format!("{n} lines of metrics.csv"), || {
        line_count(&metrics) >= n
    });
    signal(&child, "KILL");
    let (status, _, _) = wait(child);
    assert_eq!(status.code(), None, "killed by a signal");
}

/// Start with the pause point `point`, wait until the process reports it is paused there,
/// then `kill -9` it.
fn kill_at_pause(mut cmd: Command, marker: &Path, point: &str) {
    let _ = std::fs::remove_file(marker);
    cmd.env("QMDRL_TEST_PAUSE", point)
        .env("QMDRL_TEST_PAUSE_MARKER", marker);
    let mut child = cmd.spawn().expect("spawns");
    wait_until(&mut child, &format!("the pause at {point}"), || {
        marker.exists()
    });
    signal(&child, "KILL");
    let (status, _, _) = wait(child);
    assert_eq!(status.code(), None, "killed by a signal");
}

/// Whether a checkpoint a resume can continue from is on file: `state.bin`, or — when the
/// kill landed inside a checkpoint write, after the current one was renamed to
/// `previous.bin` and before the new one took its place — `previous.bin`. (The logs reach
/// `metrics.csv` when a checkpoint syncs them, so a kill triggered by their row count often
/// lands in that write.)
fn a_checkpoint_on_file(run: &Path) -> bool {
    ["state.bin", "previous.bin"]
        .iter()
        .any(|f| run.join("checkpoint").join(f).is_file())
}

fn temporaries(dir: &Path) -> Vec<PathBuf> {
    files(dir)
        .into_iter()
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with(".qmdrl-tmp-"))
        })
        .collect()
}

/// Every file under `dir`, relative to it, sorted.
fn files(dir: &Path) -> Vec<PathBuf> {
    fn walk(root: &Path, d: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(d).expect("ls").map(|e| e.expect("entry")) {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.push(p.strip_prefix(root).expect("under root").to_path_buf());
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, dir, &mut out);
    out.sort();
    out
}

fn is_event_file(p: &Path) -> bool {
    p.file_name()
        .is_some_and(|n| n.to_string_lossy().starts_with("events.out.tfevents."))
}

/// `summary.json` without its wall-time fields.
fn deterministic_summary(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(path).expect("summary.json")).expect("json");
    let obj = v.as_object_mut().expect("an object");
    for wall in ["wall_seconds", "env_steps_per_s"] {
        assert!(obj.remove(wall).is_some(), "summary.json has {wall}");
    }
    v
}

/// A Python that can import TensorBoard's `EventAccumulator` (`$QMDRL_PYTHON`, the
/// workspace's `.venv`, `python3`); `None` (skip) on a developer's machine without one, a
/// failure when `CI=true`.
fn python() -> Option<PathBuf> {
    testkit::python_with(
        "tensorboard.backend.event_processing.event_accumulator",
        "for the TensorBoard part; set up: python3 -m venv .venv && .venv/bin/pip install tensorboard",
    )
}

/// `{tag: [(step, value as text)]}` of scalars and `{tag: [(step, base64 PNG)]}` of images,
/// every event kept (`size_guidance` 0), in file order.
const READER: &str = r#"
import sys, json, base64
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
ea = EventAccumulator(sys.argv[1], size_guidance={"scalars": 0, "images": 0})
ea.Reload()
tags = ea.Tags()
print(json.dumps({
    "scalars": {t: [[e.step, repr(e.value)] for e in ea.Scalars(t)] for t in tags["scalars"]},
    "images": {t: [[e.step, base64.b64encode(e.encoded_image_string).decode()]
                   for e in ea.Images(t)] for t in tags["images"]},
}))
"#;

type Series = BTreeMap<String, Vec<(i64, String)>>;

#[derive(serde::Deserialize, Debug, PartialEq)]
struct Board {
    scalars: Series,
    images: Series,
}

fn read_board(python: &Path, dir: &Path) -> Board {
    let out = Command::new(python)
        .args(["-c", READER])
        .arg(dir)
        .output()
        .expect("python runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("reader output")
}

fn assert_one_value_per_step(board: &Board, what: &str) {
    for (tag, points) in board.scalars.iter().chain(&board.images) {
        let steps: Vec<i64> = points.iter().map(|p| p.0).collect();
        assert!(
            steps.windows(2).all(|w| w[0] < w[1]),
            "{what}: {tag} has a repeated or out-of-order step: {steps:?}"
        );
    }
}

/// Equal boards, reporting the first difference.
fn assert_same_board(whole: &Board, cut: &Board) {
    for (kind, w, c) in [
        ("scalar", &whole.scalars, &cut.scalars),
        ("image", &whole.images, &cut.images),
    ] {
        let tags = |s: &Series| s.keys().cloned().collect::<Vec<_>>();
        assert_eq!(tags(w), tags(c), "{kind} tags");
        for (tag, points) in w {
            let steps = |p: &[(i64, String)]| p.iter().map(|x| x.0).collect::<Vec<_>>();
            assert_eq!(steps(points), steps(&c[tag]), "{kind} {tag}: steps");
            for (a, b) in points.iter().zip(&c[tag]) {
                assert!(a == b, "{kind} {tag} at step {}: differs", a.0);
            }
        }
    }
}

/// The comparison described in the crate docs.
fn assert_same_run(whole: &Path, cut: &Path) {
    let compared =
        |d: &Path| -> Vec<PathBuf> { files(d).into_iter().filter(|p| !is_event_file(p)).collect() };
    let (a, b) = (compared(whole), compared(cut));
    assert_eq!(a, b, "the same files");
    for rel in &a {
        let name = rel.to_string_lossy();
        match name.as_ref() {
            "timing.csv" | "run.lock" => {}
            "summary.json" => assert_eq!(
                deterministic_summary(&whole.join(rel)),
                deterministic_summary(&cut.join(rel)),
                "summary.json"
            ),
            _ => assert!(
                std::fs::read(whole.join(rel)).expect("r")
                    == std::fs::read(cut.join(rel)).expect("r"),
                "{name} differs"
            ),
        }
    }
    let events = |d: &Path| files(d).into_iter().filter(|p| is_event_file(p)).count();
    assert_eq!(events(cut), 1, "one event file after the restarts");
    if let Some(py) = python() {
        let w = read_board(&py, &whole.join("tensorboard"));
        let c = read_board(&py, &cut.join("tensorboard"));
        assert_one_value_per_step(&w, "uninterrupted");
        assert_one_value_per_step(&c, "resumed");
        assert!(w.scalars.contains_key("charts/support_rate"), "{w:?}");
        assert_same_board(&w, &c);
    }
}

/// The uninterrupted run, once per test binary (in cargo's scratch folder for tests).
fn whole() -> PathBuf {
    static WHOLE: OnceLock<PathBuf> = OnceLock::new();
    WHOLE
        .get_or_init(|| {
            // named `run` like the tests' folders: the replay page's title names the folder
            let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
                .join("crash-whole")
                .join("run");
            let _ = std::fs::remove_dir_all(&dir);
            let (status, stdout, stderr) = finish(train(&dir, &[]));
            assert!(status.success(), "{stdout}\n{stderr}");
            dir
        })
        .clone()
}

#[test]
fn kill_9_anywhere_then_resume_matches_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cut = tmp.path().join("run");
    let marker = tmp.path().join("paused");
    let ckpt = cut.join("checkpoint/state.bin");

    // 1. during the first checkpoint write: the temporary file is written, not renamed
    kill_at_pause(train_pausable(&cut, &[]), &marker, "checkpoint-temp@1");
    assert!(!ckpt.exists());
    let stale = temporaries(&cut.join("checkpoint"));
    assert_eq!(stale.len(), 1);
    assert!(
        cut.join("run.lock").exists(),
        "the dead process's lock file"
    );

    // 2. during an epoch (no checkpoint yet, so this attempt starts from scratch; killed
    // after its checkpoints at 50 and 100)
    kill_after_rows(train_pausable(&cut, &["--resume"]), &cut, 130);
    // the kill itself may land inside a later checkpoint write and leave a temporary of its
    // own; the one the first process left must be gone
    let left = temporaries(&cut.join("checkpoint"));
    assert!(
        stale.iter().all(|t| !left.contains(t)),
        "the stale temporary is removed: {left:?}"
    );
    assert!(a_checkpoint_on_file(&cut));

    // 3. right after a checkpoint is in place, before the recorders are flushed: the
    // TensorBoard events it covers must already be on file
    kill_at_pause(
        train_pausable(&cut, &["--resume"]),
        &marker,
        "checkpoint-done@1",
    );

    // 4. during a later checkpoint write (the attempt's first checkpoint is renamed, its
    // second is not)
    kill_at_pause(
        train_pausable(&cut, &["--resume"]),
        &marker,
        "checkpoint-temp@2",
    );
    assert_eq!(temporaries(&cut.join("checkpoint")).len(), 1);

    // 5. between the final writes: summary.json written, the full checkpoint not yet
    // replaced by the final one
    kill_at_pause(
        train_pausable(&cut, &["--resume"]),
        &marker,
        "after-summary",
    );
    assert!(cut.join("summary.json").exists());

    // 6. resume once more: finishes
    let (status, stdout, stderr) = finish(train_pausable(&cut, &["--resume"]));
    assert!(status.success(), "{stdout}\n{stderr}");
    assert!(stdout.contains("Finished"), "{stdout}");
    assert_same_run(&whole(), &cut);
}

/// The learners beside the paper loop carry state of their own between epochs — VDN's and
/// QMIX's mixers and target networks, PPO's rollout that may end inside an episode, QMACN's
/// critic: each is killed with `kill -9` in the middle of training (after its checkpoints at
/// epochs 50 and 100) and resumed, and must end as its uninterrupted run.
#[test]
fn kill_9_mid_training_then_resume_matches_for_every_learner() {
    for algorithm in ["vdn", "qmix", "ippo", "mappo", "qmacn"] {
        let set = format!("train.algorithm={algorithm}");
        let tmp = tempfile::tempdir().expect("tmp");
        // both folders named `run`: the replay page's title names the folder
        let (whole, cut) = (tmp.path().join("a/run"), tmp.path().join("b/run"));
        let (status, stdout, stderr) = finish(train(&whole, &["--set", &set]));
        assert!(status.success(), "{algorithm}: {stdout}\n{stderr}");

        kill_after_rows(train(&cut, &["--set", &set]), &cut, 130);
        assert!(
            a_checkpoint_on_file(&cut),
            "{algorithm}: a checkpoint before the kill"
        );
        assert!(
            !cut.join("summary.json").exists(),
            "{algorithm}: killed early"
        );

        let (status, stdout, stderr) = finish(train(&cut, &["--set", &set, "--resume"]));
        assert!(status.success(), "{algorithm}: {stdout}\n{stderr}");
        assert_same_run(&whole, &cut);
    }
}

#[test]
fn sigterm_and_sighup_checkpoint_exit_75_and_resume_matches() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cut = tmp.path().join("run");
    // SIGTERM during the first attempt, SIGHUP during the resumed one
    for (sig, at, extra) in [("TERM", 60, &[][..]), ("HUP", 200, &["--resume"][..])] {
        let mut child = train(&cut, extra).spawn().expect("spawns");
        let metrics = cut.join("metrics.csv");
        wait_until(&mut child, "training under way", || {
            line_count(&metrics) >= at
        });
        signal(&child, sig);
        let (status, stdout, stderr) = wait(child);
        assert_eq!(
            status.code(),
            Some(EXIT_INTERRUPTED),
            "SIG{sig}: {stdout}\n{stderr}"
        );
        assert!(
            stdout.contains("Interrupted after epoch") && stdout.contains("--resume"),
            "{stdout}"
        );
        assert!(cut.join("checkpoint/state.bin").is_file());
        assert!(!cut.join("summary.json").exists());
    }
    let (status, stdout, stderr) = finish(train(&cut, &["--resume"]));
    assert!(status.success(), "{stdout}\n{stderr}");
    assert_same_run(&whole(), &cut);
}

#[test]
fn a_second_signal_aborts_at_once_with_130() {
    let tmp = tempfile::tempdir().expect("tmp");
    let cut = tmp.path().join("run");
    let marker = tmp.path().join("paused");
    // paused inside the first checkpoint write, the epoch cannot end: only the second
    // signal can end the process (two different signals, which the kernel never merges)
    let mut cmd = train_pausable(&cut, &[]);
    cmd.env("QMDRL_TEST_PAUSE", "checkpoint-temp@1")
        .env("QMDRL_TEST_PAUSE_MARKER", &marker);
    let mut child = cmd.spawn().expect("spawns");
    wait_until(&mut child, "the pause", || marker.exists());
    signal(&child, "TERM");
    std::thread::sleep(Duration::from_millis(200));
    assert!(
        child.try_wait().expect("try_wait").is_none(),
        "one signal waits"
    );
    signal(&child, "INT");
    let (status, _, stderr) = wait(child);
    assert_eq!(status.code(), Some(EXIT_ABORTED), "{stderr}");
    assert!(stderr.contains("second signal"), "{stderr}");
    assert!(!cut.join("checkpoint/state.bin").exists());
}

/// A sweep over the smoke scenario: quantum and random, seeds 0 and 1, 200 epochs.
fn sweep_file(dir: &Path) -> PathBuf {
    let smoke = repo().join("scenarios/smoke.toml");
    let text = format!(
        "[sweep]\nname = \"crash\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"random\"]\n\
         seeds = [0, 1]\n\n[set]\n\"train.epochs\" = 200\n",
        smoke.to_string_lossy()
    );
    let path = dir.join("crash.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

fn sweep(file: &Path, out: &Path) -> Command {
    let mut cmd = xtask();
    cmd.arg("sweep")
        .arg(file)
        .args(["--jobs", "1", "--out"])
        .arg(out);
    cmd
}

#[test]
fn a_sweep_killed_or_stopped_and_run_again_ends_with_the_same_summary() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = sweep_file(tmp.path());
    let whole = tmp.path().join("whole");
    let cut = tmp.path().join("cut");
    let (status, stdout, stderr) = finish(sweep(&file, &whole));
    assert!(status.success(), "{stdout}\n{stderr}");

    // SIGTERM during the first run: it checkpoints, the sweep exits 75
    let mut child = sweep(&file, &cut).spawn().expect("spawns");
    let first = cut.join("smoke__quantum__s0/metrics.csv");
    wait_until(&mut child, "the first run under way", || {
        line_count(&first) >= 60
    });
    signal(&child, "TERM");
    let (status, _, stderr) = wait(child);
    assert_eq!(status.code(), Some(EXIT_INTERRUPTED), "{stderr}");
    assert!(stderr.contains("Run the same command again"), "{stderr}");
    assert!(!cut.join("summary.csv").exists());

    // kill -9 during the second run, leaving its lock file and a torn epoch
    kill_after_rows(sweep(&file, &cut), &cut.join("smoke__quantum__s1"), 120);
    assert!(cut.join("smoke__quantum__s1/run.lock").exists());

    // the very same command finishes the sweep
    let (status, stdout, stderr) = finish(sweep(&file, &cut));
    assert!(status.success(), "{stdout}\n{stderr}");
    assert_eq!(
        std::fs::read(cut.join("summary.csv")).expect("summary.csv"),
        std::fs::read(whole.join("summary.csv")).expect("summary.csv"),
        "summary.csv"
    );
    for run in ["smoke__quantum__s0", "smoke__quantum__s1"] {
        assert_same_run(&whole.join(run), &cut.join(run));
    }
}

#[test]
fn the_binary_users_run_carries_no_pause_point() {
    let needle = b"QMDRL_TEST_PAUSE";
    let holds = |bin: &Path| {
        let bytes = std::fs::read(bin).expect("the binary");
        bytes.windows(needle.len()).any(|w| w == needle)
    };
    assert!(
        holds(&xtask_with_failpoints()),
        "the failpoints build names its variable (so this check can fail)"
    );
    assert!(
        !holds(&release_xtask()),
        "the release binary holds QMDRL_TEST_PAUSE"
    );

    // and setting the variable changes nothing: no pause, no marker, the run finishes
    let tmp = tempfile::tempdir().expect("tmp");
    let (out, marker) = (tmp.path().join("run"), tmp.path().join("paused"));
    let mut cmd = xtask();
    cmd.args([
        "train",
        "--scenario",
        "scenarios/smoke.toml",
        "--policy",
        "mlp",
    ])
    .args(["--seed", "1", "--threads", "1", "--epochs", "60", "--out"])
    .arg(&out)
    .env("QMDRL_TEST_PAUSE", "checkpoint-temp@1")
    .env("QMDRL_TEST_PAUSE_MARKER", &marker);
    let (status, stdout, stderr) = finish(cmd);
    assert!(status.success(), "{stdout}\n{stderr}");
    assert!(!marker.exists(), "the release binary paused");
    assert!(!stderr.contains("test hook"), "{stderr}");
}
