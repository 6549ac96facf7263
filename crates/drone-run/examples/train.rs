//! Train one run: `cargo run --release -p drone-run --example train -- SCENARIO POLICY SEED OUT [key=value…]`.
//! Prints the summary as JSON.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 4 {
        return Err("usage: train SCENARIO POLICY SEED OUT [key=value…]".into());
    }
    let overrides = args[4..]
        .iter()
        .map(|s| drone_run::Override::parse_cli(s))
        .collect::<Result<Vec<_>, _>>()?;
    let cfg = drone_run::RunConfig::load(&PathBuf::from(&args[0]), &overrides)?;
    let kind: drone_run::PolicyKind = args[1].parse()?;
    let seed: u64 = args[2].parse()?;
    let out = PathBuf::from(&args[3]);
    let opts = trainer::RunOptions {
        threads: Some(1),
        ..Default::default()
    };
    match drone_run::run_training(&cfg, kind, seed, &out, opts, &mut [])? {
        trainer::RunOutcome::Finished(s) => println!("{}", serde_json::to_string(&s)?),
        trainer::RunOutcome::Interrupted { epoch, checkpoint } => match checkpoint {
            Some(p) => println!(
                "interrupted after epoch {epoch}; checkpoint {}",
                p.display()
            ),
            None => println!("interrupted after epoch {epoch}; a resume restarts from epoch 0"),
        },
    }
    Ok(())
}
