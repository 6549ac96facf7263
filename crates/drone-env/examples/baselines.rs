//! Scripted baselines on the default scenario, as one JSON line.
//!
//! `cargo run --release -p drone-env --example baselines -- --episodes 20 --seed 0 [--malfunction]`
//!
//! Episode k is reset with seed `seed + k`; the random controller is seeded with `seed`.

use drone_env::{ControllerKind, DroneEnv, EpisodeStats, Scenario, run_episode};
use serde_json::json;

struct Args {
    episodes: usize,
    seed: u64,
    malfunction: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        episodes: 20,
        seed: 0,
        malfunction: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(a) = it.next() {
        match a.as_str() {
            "--episodes" => {
                let v = it.next().ok_or("--episodes needs a value")?;
                args.episodes = v
                    .parse()
                    .map_err(|_| format!("--episodes: not a count: {v}"))?;
            }
            "--seed" => {
                let v = it.next().ok_or("--seed needs a value")?;
                args.seed = v.parse().map_err(|_| format!("--seed: not a u64: {v}"))?;
            }
            "--malfunction" => args.malfunction = true,
            other => return Err(format!("unknown argument {other}")),
        }
    }
    Ok(args)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse_args()?;
    let scenario = if args.malfunction {
        Scenario::malfunction()
    } else {
        Scenario::nominal()
    };
    let mut env = DroneEnv::new(scenario, args.seed)?;
    let mut out = serde_json::Map::new();
    out.insert(
        "scenario".into(),
        json!(if args.malfunction {
            "malfunction"
        } else {
            "nominal"
        }),
    );
    out.insert("episodes".into(), json!(args.episodes));
    out.insert("seed".into(), json!(args.seed));
    for kind in ControllerKind::ALL {
        let mut ctrl = kind.build(args.seed);
        let mut all = Vec::with_capacity(args.episodes);
        for k in 0..args.episodes {
            all.push(run_episode(
                &mut env,
                ctrl.as_mut(),
                Some(args.seed + k as u64),
            )?);
        }
        let n = all.len().max(1) as f64;
        let mean = |f: &dyn Fn(&EpisodeStats) -> f64| all.iter().map(f).sum::<f64>() / n;
        let mut entry = json!({
            "support_rate": mean(&|s| s.mean_support_rate()),
            "qos": mean(&|s| s.mean_qos()),
            "cumulative_reward": mean(&|s| s.cumulative_reward),
        });
        let post: Vec<f64> = all
            .iter()
            .filter_map(EpisodeStats::post_failure_support)
            .collect();
        if args.malfunction && !post.is_empty() {
            entry["post_failure_support"] = json!(post.iter().sum::<f64>() / post.len() as f64);
        }
        out.insert(kind.name().into(), entry);
    }
    println!("{}", serde_json::Value::Object(out));
    Ok(())
}
