//! Records the commit the crate is built from (see `src/provenance.rs`): `git rev-parse HEAD`
//! and whether `git status --porcelain` lists anything, at build time. Without git, or outside
//! a repository (a source archive), nothing is recorded.

use std::path::{Path, PathBuf};
use std::process::Command;

fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(dir)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim_end().to_string())
}

fn main() {
    let manifest = PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let workspace = manifest.join("../..");
    // rebuild the record when the checkout moves or a source changes: every crate's `src/` and
    // manifest (directories are scanned recursively by cargo; not whole crate folders, whose
    // build outputs and Python caches would rerun it on every build), and only existing paths
    // are named (a missing one would rerun the script on every build)
    let mut watch = vec![
        workspace.join("xtask/src"),
        workspace.join("xtask/Cargo.toml"),
        workspace.join("Cargo.toml"),
        workspace.join("Cargo.lock"),
    ];
    if let Ok(crates) = std::fs::read_dir(workspace.join("crates")) {
        let mut dirs: Vec<PathBuf> = crates.filter_map(|e| e.ok().map(|e| e.path())).collect();
        dirs.sort();
        for d in dirs {
            watch.push(d.join("src"));
            watch.push(d.join("Cargo.toml"));
        }
    }
    if let Some(git_dir) = git(&manifest, &["rev-parse", "--absolute-git-dir"]) {
        let git_dir = PathBuf::from(git_dir);
        watch.push(git_dir.join("HEAD"));
        watch.push(git_dir.join("index"));
        if let Some(common) = git(&manifest, &["rev-parse", "--git-common-dir"]) {
            let common = manifest.join(common);
            watch.push(common.join("packed-refs"));
            if let Some(r) = git(&manifest, &["symbolic-ref", "-q", "HEAD"]) {
                watch.push(common.join(r));
            }
        }
    }
    for p in watch.iter().filter(|p| p.exists()) {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    let Some(commit) = git(&manifest, &["rev-parse", "HEAD"]) else {
        return;
    };
    let dirty = git(&manifest, &["status", "--porcelain"]).is_none_or(|s| !s.is_empty());
    println!("cargo:rustc-env=QMDRL_BUILD_COMMIT={commit}");
    println!(
        "cargo:rustc-env=QMDRL_BUILD_DIRTY={}",
        if dirty { "1" } else { "0" }
    );
}
