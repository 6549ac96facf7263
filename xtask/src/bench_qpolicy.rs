//! `cargo xtask bench qpolicy`: timing loops printed as JSON (owned by the qpolicy crate's author).

/// Runs the qpolicy benchmarks and returns their figures as JSON.
pub fn run() -> anyhow::Result<serde_json::Value> {
    anyhow::bail!("the qpolicy benchmark is not built yet")
}
