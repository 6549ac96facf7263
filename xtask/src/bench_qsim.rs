//! `cargo xtask bench qsim`: timing loops printed as JSON (owned by the qsim crate's author).

/// Runs the qsim benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    anyhow::bail!("the qsim benchmark is not built yet")
}
