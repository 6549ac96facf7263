//! Helpers shared by the integration tests: sweep files over the smoke scenario.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// `scenarios/smoke.toml` of the workspace.
pub fn smoke() -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/smoke.toml")
        .to_string_lossy()
        .into_owned()
}

/// `dir/{name}.toml`: a sweep on the smoke scenario with the given policies and seeds (TOML
/// array contents), 6 epochs evaluated every 3, and the `[grid]` lines — `[set]` on line 8,
/// the first axis on line 12.
pub fn sweep_file(dir: &Path, name: &str, policies: &str, seeds: &str, grid: &str) -> PathBuf {
    let text = format!(
        "[sweep]\nname = \"{name}\"\nscenarios = [{:?}]\npolicies = [{policies}]\nseeds = [{seeds}]\n\n\
         [set]\n\"train.epochs\" = 6\n\"train.eval_every\" = 3\n\n[grid]\n{grid}",
        smoke()
    );
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).expect("write the sweep file");
    path
}
