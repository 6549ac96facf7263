//! Where the running code comes from: the git commit of the build, recorded at build time by
//! `build.rs` (`git rev-parse HEAD`, and whether `git status --porcelain` listed anything).
//!
//! A run's `summary.json` should name the code that produced it. Reading `git rev-parse HEAD`
//! in the working directory at run time names whatever repository the process happens to be
//! started in (or none), and cannot tell a build with uncommitted changes; the build-time
//! record names the binary's own source.

/// The commit this binary was built from and whether the working tree had uncommitted changes
/// (modified, staged or untracked files) at build time; `None` when it was built without git
/// or outside a repository.
pub fn build_commit() -> Option<(String, bool)> {
    let commit = option_env!("QMDRL_BUILD_COMMIT")?;
    let dirty = option_env!("QMDRL_BUILD_DIRTY") != Some("0");
    Some((commit.to_string(), dirty))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::process::Command;

    fn git(args: &[&str]) -> Option<String> {
        let out = Command::new("git")
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .ok()?;
        out.status
            .success()
            .then(|| String::from_utf8_lossy(&out.stdout).trim_end().to_string())
    }

    /// The record equals what git says about this crate's checkout, from which the test
    /// binary was just built (it is compiled in, so the process's working directory plays no
    /// part).
    #[test]
    fn the_build_commit_is_the_checkouts_head_with_its_dirty_flag() {
        match git(&["rev-parse", "HEAD"]) {
            Some(head) => {
                let dirty = git(&["status", "--porcelain"]).is_none_or(|s| !s.is_empty());
                assert_eq!(build_commit(), Some((head, dirty)));
            }
            None => assert_eq!(build_commit(), None, "built without git"),
        }
    }
}
