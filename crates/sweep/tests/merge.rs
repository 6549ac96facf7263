//! `merge` reads what a run is from the run's own files: the grid cell from `summary.json`
//! (the folder name only for a `summary.json` written before the field existed), and a policy
//! name that is not a policy is an error naming the run folder — never a reference level.

use std::path::{Path, PathBuf};
use sweep::SweepOptions;

fn smoke() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/smoke.toml")
        .to_string_lossy()
        .into_owned()
}

/// A sweep file on the smoke scenario: `policies`, seed 0, 6 epochs, and the `[grid]` lines.
fn sweep_file(dir: &Path, policies: &str, grid: &str) -> PathBuf {
    let text = format!(
        "[sweep]\nname = \"m\"\nscenarios = [{:?}]\npolicies = [{policies}]\nseeds = [0]\n\n\
         [set]\n\"train.epochs\" = 6\n\"train.eval_every\" = 3\n\n[grid]\n{grid}",
        smoke()
    );
    let path = dir.join("m.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

/// Run the sweep into `out`.
fn run(file: &Path, out: &Path) {
    let s = sweep::load_sweep(file, &[]).expect("sweep");
    let mut opts = SweepOptions::new(out.to_path_buf());
    opts.jobs = 2;
    sweep::run_sweep(&s, opts).expect("sweep runs");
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

const GAMMA_AXIS: &str = "\"train.gamma\" = [0.9, 0.99]\n";

#[test]
fn the_cell_comes_from_summary_json_whatever_the_folders_are_called() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    run(&sweep_file(tmp.path(), "\"mlp\"", GAMMA_AXIS), &out);
    let names = ["smoke__mlp__gamma=0.9__s0", "smoke__mlp__gamma=0.99__s0"];
    for name in names {
        let json: serde_json::Value =
            serde_json::from_slice(&read(&out.join(name).join("summary.json"))).expect("json");
        assert_eq!(json["cell"].as_str(), name.split("__").nth(2), "{name}");
    }
    // the same runs in folders named otherwise: the same groups
    let renamed = tmp.path().join("renamed");
    for (i, name) in names.iter().enumerate() {
        copy_dir(&out.join(name), &renamed.join(format!("run-{i}")));
    }
    let merged = tmp.path().join("merged");
    sweep::merge(std::slice::from_ref(&renamed), &merged).expect("merge");
    assert_eq!(
        read(&merged.join("summary.csv")),
        read(&out.join("summary.csv"))
    );
}

#[test]
fn a_summary_json_without_a_cell_falls_back_to_the_folder_name() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    run(&sweep_file(tmp.path(), "\"mlp\"", GAMMA_AXIS), &out);
    // as an older version wrote them
    for name in ["smoke__mlp__gamma=0.9__s0", "smoke__mlp__gamma=0.99__s0"] {
        edit_summary(&out.join(name), |s| {
            assert!(
                s.remove("cell").is_some(),
                "{name}: summary.json has a cell"
            );
        });
    }
    let merged = tmp.path().join("merged");
    sweep::merge(std::slice::from_ref(&out), &merged).expect("merge");
    assert_eq!(
        read(&merged.join("summary.csv")),
        read(&out.join("summary.csv"))
    );
}

#[test]
fn a_policy_name_that_is_no_policy_is_an_error_naming_the_run() {
    let tmp = tempfile::tempdir().expect("tmp");
    let out = tmp.path().join("out");
    run(&sweep_file(tmp.path(), "\"random\", \"mlp\"", ""), &out);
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
