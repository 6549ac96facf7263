//! `cargo xtask`: the QMDRL command line (train, sweep, eval, replay, merge, config, bench).

mod bench_env;
mod bench_qpolicy;
mod bench_qsim;

use clap::{Parser, Subcommand};

/// The QMDRL command line.
#[derive(Parser)]
#[command(name = "cargo xtask", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run benchmarks and print one JSON object (`qsim`, `qpolicy`, `env`, or all when omitted).
    Bench {
        /// Which benchmark group to run.
        #[arg(value_parser = ["qsim", "qpolicy", "env"])]
        group: Option<String>,
    },
}

fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Command::Bench { group } => {
            let mut out = serde_json::Map::new();
            let groups: Vec<&str> = match group.as_deref() {
                Some(g) => vec![g],
                None => vec!["qsim", "qpolicy", "env"],
            };
            for g in groups {
                let v = match g {
                    "qsim" => bench_qsim::run()?,
                    "qpolicy" => bench_qpolicy::run()?,
                    _ => bench_env::run()?,
                };
                out.insert(g.to_string(), v);
            }
            println!("{}", serde_json::Value::Object(out));
        }
    }
    Ok(())
}
