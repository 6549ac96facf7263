//! TensorBoard's HParams dashboard over a grid sweep, read back by TensorBoard's own Python
//! code (`tests/support/read_hparams.py`): one session per run whose hyperparameters are the
//! run's scenario, policy, algorithm, seed and grid axes and whose metrics equal its
//! `summary.json`; the experiment at the sweep's root with every axis's values as its domain.
//! Without Python's `tensorboard` the test skips, and fails under `CI=true` (testkit).

use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::Path;
use sweep::SweepOptions;

/// A grid sweep on the smoke scenario with held-out layouts (`users.layout = "fixed"`): a
/// numeric and a string axis of the quantum policy, and the greedy controller that neither
/// axis changes — 2 × 2 × 2 quantum runs and 2 greedy runs.
fn sweep_file(dir: &Path) -> std::path::PathBuf {
    let smoke = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/smoke.toml");
    let text = format!(
        "[sweep]\nname = \"hp\"\nscenarios = [{:?}]\npolicies = [\"quantum\", \"greedy\"]\n\
         seeds = [0, 1]\n\n[set]\n\"train.epochs\" = 4\n\"train.eval_every\" = 2\n\
         \"env.users.layout\" = \"fixed\"\n\"env.users.positions\" = []\n\"eval.held_out_layouts\" = 2\n\n[grid]\n\
         \"policy.quantum.learning_rate\" = {{ label = \"lr\", values = [0.003, 0.1] }}\n\
         \"policy.quantum.gradient\" = [\"adjoint\", \"parameter_shift\"]\n",
        smoke.to_string_lossy()
    );
    let path = dir.join("hp.toml");
    std::fs::write(&path, text).expect("write the sweep file");
    path
}

/// The hyperparameters TensorBoard must show for a run, from its `summary.json` alone: the
/// cell label `lr=0.1,gradient=adjoint` split into its axes, `lr` a number and `gradient` a
/// string (as the sweep file writes them).
fn expected_hparams(summary: &Value) -> BTreeMap<String, Value> {
    let text = |v: &Value| json!({ "text": v.as_str().expect("a string") });
    let mut want = BTreeMap::from([
        ("scenario".to_string(), text(&summary["scenario"])),
        ("policy".to_string(), text(&summary["policy"])),
        ("algorithm".to_string(), text(&summary["algorithm"])),
        (
            "seed".to_string(),
            json!({ "text": summary["seed"].as_u64().expect("seed").to_string() }),
        ),
    ]);
    let cell = summary["cell"].as_str().expect("cell");
    for part in cell.split(',').filter(|p| !p.is_empty()) {
        let (label, value) = part.split_once('=').expect("label=value");
        let v = match label {
            "lr" => json!({ "number": value.parse::<f64>().expect("a number") }),
            "gradient" => json!({ "text": value }),
            other => panic!("unexpected axis {other}"),
        };
        want.insert(label.to_string(), v);
    }
    want
}

/// The metrics TensorBoard must show, from `summary.json`, as `f32` (TensorBoard's scalars).
fn expected_metrics(summary: &Value) -> BTreeMap<String, f32> {
    let f = |v: &Value| v.as_f64().expect("a number") as f32;
    BTreeMap::from([
        (
            "eval/support_rate".to_string(),
            f(&summary["final_metrics"]["support_rate"]),
        ),
        ("eval/qos".to_string(), f(&summary["final_metrics"]["qos"])),
        (
            "eval/held_out_support_rate".to_string(),
            f(&summary["held_out"]["mean"]["support_rate"]),
        ),
    ])
}

fn read_back(python: &Path, out: &Path) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/support/read_hparams.py");
    let res = std::process::Command::new(python)
        .arg(&script)
        .arg(out)
        .output()
        .expect("run python");
    assert!(
        res.status.success(),
        "read_hparams.py failed: {}",
        String::from_utf8_lossy(&res.stderr)
    );
    serde_json::from_slice(&res.stdout).expect("JSON from read_hparams.py")
}

fn hparams_of(v: &Value) -> BTreeMap<String, Value> {
    let map = v.as_object().expect("an hparams object");
    map.iter().map(|(k, v)| (k.clone(), v.clone())).collect()
}

fn metrics_of(v: &Value, tags: &BTreeMap<String, f32>) -> BTreeMap<String, f32> {
    tags.keys()
        .map(|t| (t.clone(), v[t].as_f64().unwrap_or(f64::NAN) as f32))
        .collect()
}

#[test]
fn tensorboard_lists_every_run_of_a_grid_sweep_as_an_hparams_session() {
    let Some(python) = testkit::python_with(
        "tensorboard.plugins.hparams.list_session_groups",
        "set up: python3 -m venv .venv && .venv/bin/pip install tensorboard",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tmp");
    let s = sweep::load_sweep(&sweep_file(tmp.path()), &[]).expect("sweep");
    assert_eq!(s.jobs.len(), 10);
    let out = tmp.path().join("out");
    sweep::run_sweep(&s, SweepOptions::new(out.clone())).expect("sweep runs");
    // a second invocation skips every run and replaces the experiment's event file
    let again = sweep::run_sweep(&s, SweepOptions::new(out.clone())).expect("again");
    assert_eq!(again.skipped, 10);
    let root_events = std::fs::read_dir(&out)
        .expect("out")
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tfevents."))
        .count();
    assert_eq!(
        root_events, 1,
        "one experiment event file at the sweep's root"
    );

    let got = read_back(&python, &out);
    eprintln!("TensorBoard's HParams experiment: {}", got["experiment"]);
    for g in got["groups"].as_array().into_iter().flatten() {
        eprintln!("session {}: {} {}", g["name"], g["hparams"], g["metrics"]);
    }

    // every run folder is one session; the root holds the experiment
    let runs = got["runs"].as_object().expect("runs");
    let mut want_runs: Vec<String> = s
        .jobs
        .iter()
        .map(|j| format!("{}/{}", j.folder_name(), drone_run::TENSORBOARD_DIR))
        .collect();
    want_runs.push(".".into());
    want_runs.sort();
    assert_eq!(runs.keys().cloned().collect::<Vec<_>>(), want_runs);
    assert_eq!(runs["."]["experiment_name"], "hp");

    let mut summaries = BTreeMap::new();
    for job in &s.jobs {
        let dir = out.join(job.folder_name());
        let summary: Value =
            serde_json::from_slice(&std::fs::read(dir.join("summary.json")).expect("summary.json"))
                .expect("summary");
        let run = &runs[&format!("{}/{}", job.folder_name(), drone_run::TENSORBOARD_DIR)];
        let name = job.folder_name();
        assert_eq!(
            hparams_of(&run["hparams"]),
            expected_hparams(&summary),
            "{name}"
        );
        assert_eq!(run["status"], "STATUS_SUCCESS", "{name}");
        assert_eq!(run["start_records"], 1, "{name}");
        let want = expected_metrics(&summary);
        assert_eq!(metrics_of(&run["metrics"], &want), want, "{name}");
        summaries.insert(format!("{name}/{}", drone_run::TENSORBOARD_DIR), summary);
    }

    // the dashboard: the experiment's columns and domains, one group of one session per run
    let exp = &got["experiment"];
    assert_eq!(exp["name"], "hp");
    let hp = exp["hparams"].as_object().expect("hparams");
    let names: Vec<&str> = hp.keys().map(String::as_str).collect();
    let mut want_names = vec!["algorithm", "gradient", "lr", "policy", "scenario", "seed"];
    want_names.sort();
    assert_eq!(names, want_names);
    assert_eq!(hp["lr"]["type"], "DATA_TYPE_FLOAT64");
    assert_eq!(
        hp["lr"]["domain"],
        json!([{ "number": 0.003 }, { "number": 0.1 }])
    );
    assert_eq!(hp["gradient"]["type"], "DATA_TYPE_STRING");
    assert_eq!(
        hp["gradient"]["domain"],
        json!([{ "text": "adjoint" }, { "text": "parameter_shift" }])
    );
    assert_eq!(
        hp["policy"]["domain"],
        json!([{ "text": "quantum" }, { "text": "greedy" }])
    );
    assert_eq!(
        hp["seed"]["domain"],
        json!([{ "text": "0" }, { "text": "1" }])
    );
    assert_eq!(
        exp["metrics"],
        json!([
            "eval/support_rate",
            "eval/qos",
            "eval/held_out_support_rate"
        ])
    );
    let groups = got["groups"].as_array().expect("groups");
    assert_eq!(groups.len(), 10, "one session group per run");
    for g in groups {
        let sessions = g["sessions"].as_array().expect("sessions");
        assert_eq!(sessions.len(), 1);
        let name = sessions[0]["name"].as_str().expect("session name");
        assert_eq!(sessions[0]["status"], "STATUS_SUCCESS", "{name}");
        let summary = &summaries[name];
        assert_eq!(
            hparams_of(&g["hparams"]),
            expected_hparams(summary),
            "{name}"
        );
        let want = expected_metrics(summary);
        assert_eq!(metrics_of(&g["metrics"], &want), want, "{name}");
    }
}
