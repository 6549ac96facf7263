//! End to end: a two-seed mini sweep stopped after its first finished run and started again
//! ends with the same `summary.csv` as an uninterrupted one, and the merge of two shards equals
//! the unsharded sweep's `summary.csv`.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn xtask(args: &[&str], envs: &[(&str, &str)]) -> std::process::Output {
    xtask_status(args, envs, 0)
}

/// Run xtask and require exit status `code`.
fn xtask_status(args: &[&str], envs: &[(&str, &str)], code: i32) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_xtask"));
    cmd.args(args)
        .current_dir(repo())
        .env_remove("QMDRL_SWEEP_STOP_AFTER");
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("the xtask binary runs");
    assert!(
        out.status.code() == Some(code),
        "xtask {args:?} failed:\nstdout:\n{}\nstderr:\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A sweep file over the smoke scenario: 2 policies × 2 seeds, 30 epochs.
fn sweep_file(dir: &Path) -> PathBuf {
    let smoke = repo().join("scenarios/smoke.toml");
    let text = format!(
        "[sweep]\nname = \"mini\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"random\"]\nseeds = [0, 1]\n\n[set]\n\"train.epochs\" = 30\n\"train.eval_every\" = 10\n",
        smoke.to_string_lossy()
    );
    let path = dir.join("mini.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

fn finished_runs(dir: &Path) -> usize {
    std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok())
                .filter(|e| e.path().join("summary.json").is_file())
                .count()
        })
        .unwrap_or(0)
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()))
}

#[test]
fn stopped_and_restarted_sweep_equals_uninterrupted_and_shards_merge_to_it() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let file = sweep_file(tmp.path());
    let file = file.to_str().expect("utf-8 path");
    let whole = tmp.path().join("whole");
    let resumed = tmp.path().join("resumed");
    let (a, b, merged) = (
        tmp.path().join("a"),
        tmp.path().join("b"),
        tmp.path().join("merged"),
    );

    xtask(
        &[
            "sweep",
            file,
            "--jobs",
            "2",
            "--out",
            whole.to_str().expect("utf-8 path"),
        ],
        &[],
    );
    let expected = read(&whole.join("summary.csv"));
    assert_eq!(
        expected.lines().count(),
        3,
        "header + quantum + random:\n{expected}"
    );
    assert!(whole.join("curves-smoke.png").is_file());
    assert!(whole.join("trajectories-smoke__quantum.png").is_file());
    assert!(whole.join("replay-smoke__quantum.html").is_file());

    // the documented test hook: stop after the first finished run (deterministic with --jobs 1);
    // a stopped sweep exits with 75, "interrupted, resumable"
    xtask_status(
        &[
            "sweep",
            file,
            "--jobs",
            "1",
            "--out",
            resumed.to_str().expect("utf-8 path"),
        ],
        &[("QMDRL_SWEEP_STOP_AFTER", "1")],
        75,
    );
    assert_eq!(finished_runs(&resumed), 1);
    assert!(
        !resumed.join("summary.csv").exists(),
        "a stopped sweep writes no summary"
    );
    let out = xtask(
        &[
            "sweep",
            file,
            "--jobs",
            "1",
            "--out",
            resumed.to_str().expect("utf-8 path"),
        ],
        &[],
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("skipped"),
        "the finished run is skipped"
    );
    assert_eq!(read(&resumed.join("summary.csv")), expected);

    xtask(
        &[
            "sweep",
            file,
            "--shard",
            "1/2",
            "--out",
            a.to_str().expect("utf-8 path"),
        ],
        &[],
    );
    xtask(
        &[
            "sweep",
            file,
            "--shard",
            "2/2",
            "--out",
            b.to_str().expect("utf-8 path"),
        ],
        &[],
    );
    assert_eq!(finished_runs(&a) + finished_runs(&b), 4);
    assert_eq!(finished_runs(&a), 2);
    xtask(
        &[
            "merge",
            a.to_str().expect("utf-8 path"),
            b.to_str().expect("utf-8 path"),
            "--out",
            merged.to_str().expect("utf-8 path"),
        ],
        &[],
    );
    assert_eq!(read(&merged.join("summary.csv")), expected);
}

#[test]
fn a_bad_sweep_file_names_file_key_and_line() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let path = tmp.path().join("bad.toml");
    std::fs::write(&path, "[sweep]\nname = \"x\"\nscenarios = [\"nominal\"]\npolicies = [\"quantum\"]\nseeds = [0]\ncolour = 3\n")
        .expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["sweep", path.to_str().expect("utf-8 path")])
        .current_dir(repo())
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("colour") && err.contains("line 6"),
        "{err}"
    );

    std::fs::write(
        &path,
        format!(
            "[sweep]\nname = \"x\"\nscenarios = [{:?}]\npolicies = [\"quantum\"]\nseeds = [0]\n[set]\n\"train.epochs\" = \"many\"\n",
            repo().join("scenarios/smoke.toml").to_string_lossy()
        ),
    )
    .expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["sweep", path.to_str().expect("utf-8 path")])
        .current_dir(repo())
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("train.epochs") && err.contains("line 7"),
        "{err}"
    );
}

#[test]
fn eval_under_overrides_writes_its_own_file_and_leaves_eval_csv_alone() {
    let tmp = tempfile::tempdir().expect("tmp");
    let run = tmp.path().join("run");
    let run_s = run.to_string_lossy().into_owned();
    let smoke = repo().join("scenarios/smoke.toml");
    xtask(
        &[
            "train",
            "--scenario",
            &smoke.to_string_lossy(),
            "--policy",
            "quantum",
            "--seed",
            "0",
            "--out",
            &run_s,
            "--set",
            "train.epochs=10",
        ],
        &[],
    );
    let eval_before = read(&run.join("eval.csv"));
    let out = xtask(
        &[
            "eval",
            &run_s,
            "--episodes",
            "2",
            "--set",
            "policy.quantum.noise.depolarizing=0.05",
        ],
        &[],
    );
    let file = run.join("eval-policy.quantum.noise.depolarizing=0.05.csv");
    assert!(
        String::from_utf8_lossy(&out.stdout).contains(&format!("wrote {}", file.display())),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let text = read(&file);
    let lines: Vec<&str> = text.lines().collect();
    // eval.csv's header, one row after the last epoch trained (index 9)
    assert_eq!(lines[0], eval_before.lines().next().expect("header"));
    assert_eq!(lines.len(), 2);
    assert!(lines[1].starts_with("9,"), "{text}");
    assert_eq!(read(&run.join("eval.csv")), eval_before);
}
