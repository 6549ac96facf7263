//! One episode of the Rust environment as f64 bit patterns, for the Python package's
//! trajectory test (`python/tests/test_trajectory.py` compares `qmdrl.DroneEnv` with it).
//!
//! ```text
//! cargo run --release -p qmdrl-py --example episode_bits -- SCENARIO.toml SEED ACTIONS.json
//! ```
//!
//! `ACTIONS.json` is a list of steps, each a list of one action id per drone. Prints JSON:
//! `{"reset": STATE, "steps": [STATE…]}`, each STATE holding `obs` (row-major), `state`,
//! `rewards` and the metrics, every `f64` as the 16 hex digits of its bits, integers as
//! numbers, plus `terminated` / `truncated` flags.

use std::path::Path;
use std::process::ExitCode;

use drone_env::{DroneEnv, StepInfo};
use serde_json::{Map, Value, json};

fn main() -> ExitCode {
    match run() {
        Ok(out) => {
            println!("{out}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> Result<Value, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [scenario, seed, actions] = args.as_slice() else {
        return Err("usage: episode_bits SCENARIO.toml SEED ACTIONS.json".into());
    };
    let cfg = drone_run::RunConfig::load(Path::new(scenario), &[]).map_err(|e| e.to_string())?;
    let seed: u64 = seed.parse().map_err(|e| format!("seed `{seed}`: {e}"))?;
    let text = std::fs::read_to_string(actions).map_err(|e| format!("{actions}: {e}"))?;
    let actions: Vec<Vec<usize>> =
        serde_json::from_str(&text).map_err(|e| format!("{actions}: {e}"))?;

    let mut env = DroneEnv::new(cfg.env, seed).map_err(|e| e.to_string())?;
    let (obs, info) = env.reset(Some(seed));
    let reset = state_json(&obs, &env.state(), None, &info)?;
    let mut steps = Vec::with_capacity(actions.len());
    for a in &actions {
        let s = env.step(a).map_err(|e| e.to_string())?;
        let mut j = state_json(&s.observations, &env.state(), Some(&s.rewards), &s.info)?;
        j["terminated"] = json!(s.terminated);
        j["truncated"] = json!(s.truncated);
        steps.push(j);
    }
    Ok(json!({ "reset": reset, "steps": steps }))
}

fn state_json(
    obs: &[f64],
    state: &[f64],
    rewards: Option<&[f64]>,
    info: &StepInfo,
) -> Result<Value, String> {
    let mut j = json!({ "obs": bits(obs), "state": bits(state), "t": info.t });
    if let Some(r) = rewards {
        j["rewards"] = bits(r);
    }
    j["metrics"] = metric_bits(serde_json::to_value(info.metrics).map_err(|e| e.to_string())?);
    Ok(j)
}

fn bits(values: &[f64]) -> Value {
    values
        .iter()
        .map(|v| Value::String(format!("{:016x}", v.to_bits())))
        .collect()
}

/// Every metric by name (whatever the environment declares): floats as bit patterns.
fn metric_bits(metrics: Value) -> Value {
    let Value::Object(map) = metrics else {
        return metrics;
    };
    let out: Map<String, Value> = map
        .into_iter()
        .map(|(k, v)| {
            let v = match &v {
                Value::Number(n) if n.is_f64() => n.as_f64().map_or(v.clone(), |f| {
                    Value::String(format!("{:016x}", f.to_bits()))
                }),
                _ => v,
            };
            (k, v)
        })
        .collect();
    Value::Object(out)
}
