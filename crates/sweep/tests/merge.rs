//! `merge` reads what a run is from the run's own files: the grid cell from `summary.json`
//! (the folder name only for a `summary.json` written before the field existed), and a policy
//! name that is not a policy is an error naming the run folder — never a reference level.

use std::path::{Path, PathBuf};
use sweep::SweepOptions;

mod support;

/// Run a sweep on the smoke scenario (seed 0, 6 epochs) with `policies` and `[grid]` lines
/// into `dir/out`; returns that folder.
fn run(dir: &Path, policies: &str, grid: &str) -> PathBuf {
    let out = dir.join("out");
    let file = support::sweep_file(dir, "m", policies, "0", grid);
    let s = sweep::load_sweep(&file, &[]).expect("sweep");
    let mut opts = SweepOptions::new(out.clone());
    opts.jobs = 2;
    sweep::run_sweep(&s, opts).expect("sweep runs");
    out
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).expect("mkdir");
    for e in std::fs::read_dir(from).expect("ls") {
        let p = e.expect("entry").path();
        let target = to.join(p.file_name().expect("name"));
        if p.is_dir() {
            copy_dir(&p, &target);
        } else {
            std::fs::copy(&p, &target).expect("copy");
        }
    }
}

/// Rewrite a run's `summary.json` with `edit`.
fn edit_summary(run: &Path, edit: impl FnOnce(&mut serde_json::Map<String, serde_json::Value>)) {
    let path = run.join("summary.json");
    let mut v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).expect("read")).expect("json");
    edit(v.as_object_mut().expect("an object"));
    std::fs::write(&path, serde_json::to_vec_pretty(&v).expect("json")).expect("write");
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// `merge` of the run folders under `runs` writes the `summary.csv` the sweep wrote into `out`.
fn assert_merges_to_the_sweeps_summary(runs: &Path, out: &Path) {
    let merged = out.with_file_name("merged");
    sweep::merge(&[runs.to_path_buf()], &merged).expect("merge");
    assert_eq!(
        read(&merged.join("summary.csv")),
        read(&out.join("summary.csv"))
    );
}

const GAMMA_AXIS: &str = "\"train.gamma\" = [0.9, 0.99]\n";
/// The run folders of [`GAMMA_AXIS`] for the MLP.
const GAMMA_RUNS: [&str; 2] = ["smoke__mlp__gamma=0.9__s0", "smoke__mlp__gamma=0.99__s0"];

#[test]
fn the_cell_comes_from_summary_json_whatever_the_folders_are_called() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = run(tmp.path(), "\"mlp\"", GAMMA_AXIS);
    for name in GAMMA_RUNS {
        let json: serde_json::Value =
            serde_json::from_slice(&read(&out.join(name).join("summary.json"))).expect("json");
        assert_eq!(json["cell"].as_str(), name.split("__").nth(2), "{name}");
    }
    // the same runs in folders named otherwise: the same groups
    let renamed = tmp.path().join("renamed");
    for (i, name) in GAMMA_RUNS.iter().enumerate() {
        copy_dir(&out.join(name), &renamed.join(format!("run-{i}")));
    }
    assert_merges_to_the_sweeps_summary(&renamed, &out);
}

#[test]
fn a_summary_json_without_a_cell_falls_back_to_the_folder_name() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = run(tmp.path(), "\"mlp\"", GAMMA_AXIS);
    // as an older version wrote them
    for name in GAMMA_RUNS {
        edit_summary(&out.join(name), |s| {
            assert!(
                s.remove("cell").is_some(),
                "{name}: summary.json has a cell"
            );
        });
    }
    assert_merges_to_the_sweeps_summary(&out, &out);
}

#[test]
fn a_policy_name_that_is_no_policy_is_an_error_naming_the_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = run(tmp.path(), "\"random\", \"mlp\"", "");
    let run_dir = out.join("smoke__random__s0");
    edit_summary(&run_dir, |s| {
        s.insert("policy".into(), "randomm".into());
    });
    let merged = tmp.path().join("merged");
    match sweep::merge(std::slice::from_ref(&out), &merged) {
        Ok(files) => panic!("merged into {files:?}: `randomm` drawn as a reference level"),
        Err(e) => {
            let msg = e.to_string();
            assert!(msg.contains(&run_dir.display().to_string()), "{msg}");
            assert!(msg.contains("`randomm`"), "{msg}");
        }
    }
}
