//! `marl_eval.json`: a sweep's greedy evaluations in the raw-data format of InstaDeep's
//! `marl-eval` (PyPI `id-marl-eval`; Gorsane et al., NeurIPS 2022), so its data processing
//! and `rliable` plots read them as they are:
//!
//! ```text
//! { "qmdrl": { <scenario>: { <policy[ cell]>: { <seed>: {
//!     "step_0": { "step_count": <epochs trained>, "support_rate": [x], "qos": [x], … },
//!     …
//!     "absolute_metrics": { "support_rate": [x], … } } } } } }
//! ```
//!
//! The environment is `qmdrl` (lower case: marl-eval lower-cases names it is given), a task is
//! a scenario, an algorithm a summary group's name (the policy, then its grid cell, with `;`
//! for the cell's commas, which marl-eval refuses in names), a run its seed. Steps are the evaluation rows of `eval.csv` in epoch order; `step_count` counts the
//! training episodes (epochs) done at that evaluation, one episode each. Each metric's list
//! holds one value, the mean over the evaluation's episodes (marl-eval's form for a metric
//! computed over several episodes): `support_rate`, `qos`, `reward` and, where the run has
//! held-out layouts, `held_out_support_rate` and `held_out_qos`. `absolute_metrics` (the last
//! key of a run, where marl-eval reads it) is the final evaluation — the value `summary.csv`
//! aggregates — not the protocol's ten-fold re-evaluation of the best checkpoint.
//!
//! Objects are written in this order (marl-eval reads steps in file order and the absolute
//! metrics from the last key), so the text is built here rather than through a sorted map.

use std::fmt::Write as _;

use crate::summary::{EvalPoint, RunData, group};

/// The environment name of every run.
pub const ENVIRONMENT: &str = "qmdrl";

/// The metrics of one evaluation point, in file order (non-finite values and absent held-out
/// metrics left out).
fn metrics(e: &EvalPoint) -> Vec<(&'static str, f64)> {
    let mut m = vec![
        ("support_rate", e.support_rate),
        ("qos", e.qos),
        ("reward", e.reward),
    ];
    if let Some(x) = e.held_out_support_rate {
        m.push(("held_out_support_rate", x));
    }
    if let Some(x) = e.held_out_qos {
        m.push(("held_out_qos", x));
    }
    m.retain(|(_, x)| x.is_finite());
    m
}

/// A group's name as marl-eval takes it: no commas (it refuses them), so a grid cell's
/// `lr=0.003,n=2` becomes `lr=0.003;n=2`.
fn algorithm_name(group: &str) -> String {
    group.replace(',', ";")
}

/// A JSON string literal.
fn quoted(s: &str) -> String {
    serde_json::Value::String(s.to_string()).to_string()
}

/// `{"step_count": …, "metric": [x], …}` (without `step_count` when `None`).
fn metrics_object(step_count: Option<usize>, e: &EvalPoint) -> String {
    let mut fields = Vec::new();
    if let Some(n) = step_count {
        fields.push(format!("\"step_count\": {n}"));
    }
    for (name, x) in metrics(e) {
        fields.push(format!(
            "{}: [{}]",
            quoted(name),
            serde_json::Value::from(x)
        ));
    }
    format!("{{{}}}", fields.join(", "))
}

/// One run: its steps, then `absolute_metrics` (none for a run without evaluations).
fn run_object(r: &RunData) -> String {
    let mut fields: Vec<String> = r
        .eval
        .iter()
        .enumerate()
        .map(|(k, e)| format!("\"step_{k}\": {}", metrics_object(Some(e.epoch + 1), e)))
        .collect();
    if let Some(last) = r.eval.last() {
        fields.push(format!(
            "\"absolute_metrics\": {}",
            metrics_object(None, last)
        ));
    }
    format!("{{\n          {}\n        }}", fields.join(",\n          "))
}

/// `marl_eval.json` of `runs`: scenarios and groups in the summary's order, seeds ascending.
pub fn marl_eval_json(runs: &[RunData]) -> String {
    let groups = group(runs);
    let mut out = format!("{{\n  {}: {{", quoted(ENVIRONMENT));
    let mut scenario: Option<&str> = None;
    for g in &groups {
        if scenario != Some(g.scenario) {
            if scenario.is_some() {
                out.push_str("\n    },");
            }
            let _ = write!(out, "\n    {}: {{", quoted(g.scenario));
        } else {
            out.push(',');
        }
        let mut seeds: Vec<&RunData> = g.runs.clone();
        seeds.sort_by_key(|r| r.seed);
        let runs: Vec<String> = seeds
            .iter()
            .map(|r| {
                format!(
                    "\n        {}: {}",
                    quoted(&r.seed.to_string()),
                    run_object(r)
                )
            })
            .collect();
        let _ = write!(
            out,
            "\n      {}: {{{}\n      }}",
            quoted(&algorithm_name(&g.name())),
            runs.join(",")
        );
        scenario = Some(g.scenario);
    }
    if scenario.is_some() {
        out.push_str("\n    }");
    }
    out.push_str("\n  }\n}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(epoch: usize, support: f64, held_out: Option<f64>) -> EvalPoint {
        EvalPoint {
            epoch,
            support_rate: support,
            qos: support / 2.0,
            reward: 10.0 * support,
            post_failure_support: None,
            held_out_support_rate: held_out,
            held_out_qos: held_out.map(|x| x / 2.0),
        }
    }

    fn run(scenario: &str, policy: &str, seed: u64, eval: Vec<EvalPoint>) -> RunData {
        RunData {
            scenario: scenario.into(),
            policy: policy.into(),
            cell: String::new(),
            seed,
            params_quantum: 0,
            params_classical: 0,
            params_critic: 0,
            eval,
            wall_seconds: 0.0,
            config_hash: format!("{scenario}{policy}"),
            deployed: Vec::new(),
        }
    }

    #[test]
    fn the_layout_is_marl_evals_with_steps_in_order_and_absolute_metrics_last() {
        let runs = vec![
            run(
                "smoke",
                "mlp",
                1,
                vec![point(9, 0.25, None), point(19, 0.5, None)],
            ),
            run(
                "smoke",
                "mlp",
                0,
                vec![point(9, 0.125, None), point(19, 0.75, None)],
            ),
            run(
                "smoke",
                "greedy",
                0,
                vec![point(9, 1.0, Some(0.5)), point(19, 1.0, Some(0.5))],
            ),
        ];
        let text = marl_eval_json(&runs);
        let v: serde_json::Value = serde_json::from_str(&text).expect("valid JSON");
        let mlp0 = &v["qmdrl"]["smoke"]["mlp"]["0"];
        assert_eq!(mlp0["step_0"]["step_count"], 10);
        assert_eq!(mlp0["step_1"]["step_count"], 20);
        assert_eq!(mlp0["step_1"]["support_rate"], serde_json::json!([0.75]));
        assert_eq!(mlp0["step_1"]["reward"], serde_json::json!([7.5]));
        assert_eq!(
            mlp0["absolute_metrics"]["support_rate"],
            serde_json::json!([0.75])
        );
        assert!(mlp0["absolute_metrics"].get("step_count").is_none());
        let g = &v["qmdrl"]["smoke"]["greedy"]["0"]["absolute_metrics"];
        assert_eq!(g["held_out_support_rate"], serde_json::json!([0.5]));
        // file order: seeds ascending, steps in epoch order, absolute_metrics last
        let at = |s: &str| text.find(s).unwrap_or(usize::MAX);
        assert!(at("\"0\": {") < at("\"1\": {"), "{text}");
        let run1 = &text[at("\"1\": {")..];
        let (s0, s1, abs) = (
            run1.find("step_0").expect("step_0"),
            run1.find("step_1").expect("step_1"),
            run1.find("absolute_metrics").expect("absolute"),
        );
        assert!(s0 < s1 && s1 < abs, "{run1}");
    }
}
