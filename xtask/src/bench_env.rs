//! `cargo xtask bench env`: timing loops printed as JSON (owned by the env crate's author).

/// Runs the env benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    anyhow::bail!("the env benchmark is not built yet")
}
