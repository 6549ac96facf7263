//! Draw every kind of viz output from synthetic data:
//! `cargo run --release -p viz --example figures -- <out_dir>` writes `curves-example.png`,
//! `trajectories-example.png`, `snapshot-example.png` and `replay-example.html` there.

use std::path::PathBuf;
use viz::synthetic::{SyntheticSpec, episode, policy_curves};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "target/viz-example".into()),
    );
    let ep = episode(&SyntheticSpec::default());
    let series = [
        policy_curves("quantum", 5, 300, 10, 0.85, 1),
        policy_curves("mlp", 5, 300, 10, 0.75, 2),
        policy_curves("mlp-small", 5, 300, 10, 0.6, 3),
    ];
    let refs = [
        viz::ReferenceLevel {
            label: "random".into(),
            reward: 8.0,
            support_rate: 0.25,
            qos: 0.2,
        },
        viz::ReferenceLevel {
            label: "greedy".into(),
            reward: 22.0,
            support_rate: 0.65,
            qos: 0.55,
        },
    ];
    viz::curves_png(
        &out.join("curves-example.png"),
        "Synthetic example: nominal scenario",
        &series,
        &refs,
        &viz::CurveOptions::default(),
    )?;
    let t_max = ep.frames.len() - 1;
    viz::trajectories_png(
        &ep,
        &out.join("trajectories-example.png"),
        &viz::snapshot_steps(t_max, 5),
    )?;
    viz::render_snapshot(&ep, t_max, 256)?.save_png(&out.join("snapshot-example.png"))?;
    viz::write_replay(
        &ep,
        "Synthetic example episode",
        &out.join("replay-example.html"),
    )?;
    println!("wrote figures to {}", out.display());
    Ok(())
}
