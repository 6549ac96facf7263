//! One sweep per output folder. [`lock_out`] takes an OS advisory lock (`flock` on Unix,
//! through `std::fs::File::try_lock`) on `OUT/sweep.lock` before a sweep runs anything, and
//! holds it until the sweep returns; the kernel releases it when the process dies in any way
//! (`kill -9` included), so a lock is never stale. A second sweep on the same folder — the same
//! command started twice, or two workers on a shared file system — is refused at once with
//! [`SweepError::SweepLocked`], naming the holder's pid; the running sweep is not disturbed.
//!
//! The lock file is never unlinked (unlinking would let two processes lock two inodes of one
//! name). Where the file system refuses advisory locks, the sweep says so and runs without a
//! sweep lock: every run is still guarded by its own `run.lock` (`trainer::output`).

use crate::{Progress, SweepError, io};
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;

/// Name of the sweep lock file in a sweep's output folder (never unlinked).
pub const SWEEP_LOCK_FILE: &str = "sweep.lock";

/// The held sweep lock: dropping it (or the process dying) releases it.
#[derive(Debug)]
pub(crate) struct SweepLock {
    /// The open, locked file; `None` where the file system refuses advisory locks.
    _file: Option<File>,
}

/// Take the sweep lock of the output folder `out` (created when missing), writing this
/// process's `pid N` into it. Another live sweep holding it is [`SweepError::SweepLocked`].
pub(crate) fn lock_out(out: &Path, progress: &dyn Progress) -> Result<SweepLock, SweepError> {
    std::fs::create_dir_all(out).map_err(|e| io(out, e))?;
    let path = out.join(SWEEP_LOCK_FILE);
    // no truncation before the lock is ours: the file names the current holder
    let mut file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .map_err(|e| io(&path, e))?;
    match file.try_lock() {
        Ok(()) => {
            file.set_len(0).map_err(|e| io(&path, e))?;
            writeln!(file, "pid {}", std::process::id()).map_err(|e| io(&path, e))?;
            file.sync_all().map_err(|e| io(&path, e))?;
            Ok(SweepLock { _file: Some(file) })
        }
        Err(std::fs::TryLockError::WouldBlock) => Err(SweepError::SweepLocked {
            holder: holder_of(&path),
            lock: path,
        }),
        Err(std::fs::TryLockError::Error(e)) => {
            progress.note(&format!(
                "warning: {}: the file system refuses advisory locks ({e}), so a second sweep \
                 on this folder is not refused; each run is still locked by its own run.lock",
                path.display()
            ));
            Ok(SweepLock { _file: None })
        }
    }
}

/// The holder named by the lock file's `pid N` line.
fn holder_of(path: &Path) -> String {
    match std::fs::read_to_string(path) {
        Ok(text) if !text.trim().is_empty() => text.trim().to_string(),
        _ => "pid unknown".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Quiet;

    #[test]
    fn a_second_lock_on_one_folder_is_refused_and_names_the_holder() {
        let tmp = tempfile::tempdir().expect("tmp");
        let held = lock_out(tmp.path(), &Quiet).expect("first lock");
        // a second open file description of the same file: refused like another process
        match lock_out(tmp.path(), &Quiet) {
            Err(SweepError::SweepLocked { lock, holder }) => {
                assert_eq!(lock, tmp.path().join(SWEEP_LOCK_FILE));
                assert_eq!(holder, format!("pid {}", std::process::id()));
            }
            other => panic!("expected SweepLocked, got {other:?}"),
        }
        drop(held);
        lock_out(tmp.path(), &Quiet).expect("free again once the holder is gone");
    }
}
