//! Two sweeps on one output folder, as two real processes of the `xtask` binary: the same
//! command started twice by mistake. The second is refused at once (exit 1, naming the first's
//! pid and the lock file) and runs nothing; the first is not disturbed and finishes every run;
//! once it has exited, the same command runs again (the lock died with its holder) and finds
//! everything finished (docs/cluster.md, "One sweep per output folder").

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use testkit::{line_count, wait_until};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A sweep file over the smoke scenario: the MLP, 4 seeds, 300 epochs each — long enough that
/// a second process started during the first run finds the first still at work.
fn sweep_file(dir: &Path) -> PathBuf {
    let smoke = repo().join("scenarios/smoke.toml");
    let text = format!(
        "[sweep]\nname = \"twice\"\nscenarios = [{:?}]\npolicies = [\"mlp\"]\nseeds = [0, 1, 2, 3]\n\n\
         [set]\n\"train.epochs\" = 300\n\"train.eval_every\" = 50\n",
        smoke.to_string_lossy()
    );
    let path = dir.join("twice.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

/// `xtask sweep FILE --jobs 1 --out OUT`, output captured.
fn sweep(file: &Path, out: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_xtask"));
    cmd.current_dir(repo())
        .env_remove("QMDRL_TEST_PAUSE")
        .env_remove("QMDRL_SWEEP_STOP_AFTER")
        .arg("sweep")
        .arg(file)
        .args(["--jobs", "1", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    cmd
}

fn text(out: &Output) -> String {
    format!(
        "status {}\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

fn finished_runs(out: &Path) -> usize {
    std::fs::read_dir(out)
        .expect("ls")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().join("summary.json").is_file())
        .count()
}

#[test]
fn a_second_sweep_on_a_running_sweeps_folder_is_refused_and_the_first_finishes() {
    let tmp = tempfile::tempdir().expect("tmp");
    let file = sweep_file(tmp.path());
    let out = tmp.path().join("out");

    let mut first = sweep(&file, &out).spawn().expect("spawns");
    let metrics = out.join("smoke__mlp__s0/metrics.csv");
    wait_until(&mut first, "its first run under way", || {
        line_count(&metrics) >= 20
    });

    let second = sweep(&file, &out).output().expect("runs");
    assert!(
        first.try_wait().expect("try_wait").is_none(),
        "the first sweep ended before the second was refused: the two did not overlap"
    );
    assert_eq!(second.status.code(), Some(1), "{}", text(&second));
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert!(
        stderr.contains(&format!("in use by another sweep (pid {})", first.id())),
        "{}",
        text(&second)
    );
    assert!(
        !stderr.contains("smoke__mlp__s"),
        "the second sweep touched a run: {}",
        text(&second)
    );

    let first = first.wait_with_output().expect("waits");
    assert!(first.status.success(), "the first sweep: {}", text(&first));
    assert_eq!(finished_runs(&out), 4);
    let summary = std::fs::read(out.join("summary.csv")).expect("summary.csv");

    // its holder gone, the lock is free: the same command skips every run
    let again = sweep(&file, &out).output().expect("runs");
    assert!(again.status.success(), "{}", text(&again));
    let skipped = String::from_utf8_lossy(&again.stderr)
        .matches("finished earlier, skipped")
        .count();
    assert_eq!(skipped, 4, "{}", text(&again));
    assert_eq!(
        std::fs::read(out.join("summary.csv")).expect("summary.csv"),
        summary
    );
}
