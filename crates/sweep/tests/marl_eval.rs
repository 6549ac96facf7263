//! `marl_eval.json` read by marl-eval itself (PyPI `id-marl-eval`): a small sweep's file (on
//! `nominal`, with held-out layouts) goes through `data_process_pipeline` and `create_matrices_for_rliable`, and the per-group mean
//! and IQM (rliable's `aggregate_iqm`) of the final support rate and the means of the final
//! QoS and held-out support rate that come out equal `summary.csv`'s. Skips without a Python that has marl-eval, fails so under
//! `CI=true` (`.ci/run` installs it).

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

use sweep::SweepOptions;

/// What marl-eval makes of `marl_eval.json`, per algorithm: mean and IQM of the absolute
/// support rate, mean of the absolute QoS, and the number of runs and steps it saw.
const READER: &str = r#"
import json, sys
import numpy as np
from marl_eval.utils.data_processing_utils import data_process_pipeline, create_matrices_for_rliable
from rliable import metrics

raw = json.load(open(sys.argv[1]))
processed = data_process_pipeline(raw_data=raw, metrics_to_normalize=[])
# data_process_pipeline returns the raw data unchanged when it cannot read it
assert "extra" in processed, "marl-eval could not process the file"
extra = processed["extra"]
matrices, curves = create_matrices_for_rliable(
    data_dictionary=processed, environment_name="qmdrl", metrics_to_normalize=[]
)
out = {}
for alg, m in matrices["mean_support_rate"].items():
    out[alg] = {
        "support_mean": float(np.mean(m)),
        "support_iqm": float(metrics.aggregate_iqm(m)),
        "qos_mean": float(np.mean(matrices["mean_qos"][alg])),
        "held_out_mean": float(np.mean(matrices["mean_held_out_support_rate"][alg])),
        "runs": int(m.shape[0]),
        "steps": int(curves["mean_support_rate"][alg].shape[-1]),
    }
out["_extra"] = {"runs": extra["number_of_runs"], "steps": extra["number_of_steps"]}
print(json.dumps(out))
"#;

/// `summary.csv`'s rows by policy: column name → value.
fn summary_rows(path: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let text = std::fs::read_to_string(path).expect("summary.csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    lines
        .map(|l| {
            let row: BTreeMap<String, String> = header
                .iter()
                .zip(l.split(','))
                .map(|(h, v)| (h.to_string(), v.to_string()))
                .collect();
            (row["policy"].clone(), row)
        })
        .collect()
}

#[test]
fn marl_evals_own_processing_reads_the_numbers_of_summary_csv() {
    let Some(python) = testkit::python_with(
        "marl_eval.utils.data_processing_utils, rliable.metrics",
        "set up: python3 -m venv .venv && .venv/bin/pip install rliable \"pandas<3\" \
         matplotlib seaborn colorcet colorama tqdm && .venv/bin/pip install --no-deps id-marl-eval",
    ) else {
        return;
    };
    let tmp = tempfile::tempdir().expect("tmp");
    // nominal: held-out layouts, and random and greedy controllers whose support differs by
    // seed, so the numbers compared are not all zero
    let nominal = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/nominal.toml");
    let file = tmp.path().join("me.toml");
    let text = format!(
        "[sweep]\nname = \"me\"\nscenarios = [{:?}]\npolicies = [\"mlp\", \"random\", \"greedy\"]\n\
         seeds = [0, 1, 2, 3]\n\n[set]\n\"train.epochs\" = 6\n\"train.eval_every\" = 3\n\
         \"train.eval_episodes\" = 2\n\"eval.held_out_layouts\" = 2\n",
        nominal.to_string_lossy()
    );
    std::fs::write(&file, text).expect("sweep file");
    let s = sweep::load_sweep(&file, &[]).expect("sweep");
    let out = tmp.path().join("out");
    let mut opts = SweepOptions::new(out.clone());
    opts.jobs = 2;
    sweep::run_sweep(&s, opts).expect("sweep runs");
    let json = out.join("marl_eval.json");
    assert!(json.is_file(), "marl_eval.json beside summary.csv");
    let o = Command::new(&python)
        .arg("-c")
        .arg(READER)
        .arg(&json)
        .output()
        .expect("python runs");
    assert!(
        o.status.success(),
        "marl-eval reader failed:\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let got: serde_json::Value = serde_json::from_slice(&o.stdout).expect("reader's JSON");
    // 4 seeds (so the IQM, the mean of the middle two, is not the mean); 6 epochs evaluated
    // every 3: two steps per run
    assert_eq!(got["_extra"]["runs"], 4);
    assert_eq!(got["_extra"]["steps"], 2);
    let rows = summary_rows(&out.join("summary.csv"));
    assert_eq!(rows.len(), 3);
    let spread = |p: &str| rows[p]["final_support_std"].parse::<f64>().unwrap_or(0.0);
    assert!(spread("mlp") > 0.0, "the MLP's support differs by seed");
    for (policy, row) in &rows {
        let g = &got[policy.as_str()];
        let num = |k: &str| row[k].parse::<f64>().unwrap_or_else(|e| panic!("{k}: {e}"));
        let f = |k: &str| g[k].as_f64().unwrap_or_else(|| panic!("{policy} {k}: {g}"));
        // summary.csv prints 6 decimals (rounded: within half a unit of the 6th, plus the
        // binary representation of a tie such as 0.3946875)
        for (csv, me) in [
            ("final_support_mean", "support_mean"),
            ("support_iqm", "support_iqm"),
            ("final_qos_mean", "qos_mean"),
            ("held_out_support_mean", "held_out_mean"),
        ] {
            assert!(
                (num(csv) - f(me)).abs() <= 5e-7 + 1e-12,
                "{policy}: summary.csv {csv} {} vs marl-eval {me} {}",
                num(csv),
                f(me)
            );
        }
        assert_eq!(g["runs"], 4, "{policy}");
        assert_eq!(g["steps"], 2, "{policy}");
        eprintln!("{policy}: summary.csv {row:?}; marl-eval {g}");
    }
}
