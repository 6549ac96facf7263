//! One writer per run folder: the advisory lock on `run.lock` (see the module docs of
//! [`super`]), its pid-file fallback, and the removal of temporaries a killed writer left.

use std::fs::{self, File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::{PID_FILE, RunDir, TEMP_PREFIX, io};
use crate::TrainError;

/// The held lock of a run folder ([`RunDir::lock`]). Dropping it releases the advisory lock
/// (the kernel does the same when the process dies) or, in the pid-file fallback, removes
/// `run.pid`.
#[derive(Debug)]
pub struct RunLock {
    held: HeldLock,
}

#[derive(Debug)]
enum HeldLock {
    /// The open, advisory-locked `run.lock`: closing it releases the lock.
    Advisory(#[allow(dead_code)] File),
    /// The pid file created with `create_new`.
    PidFile(PathBuf),
}

impl RunLock {
    /// Whether this is an OS advisory lock (`false`: the pid-file fallback).
    pub fn is_advisory(&self) -> bool {
        matches!(self.held, HeldLock::Advisory(_))
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        if let HeldLock::PidFile(path) = &self.held {
            let _ = fs::remove_file(path);
        }
    }
}

/// Try the advisory lock on `f`: `Ok(true)` taken, `Ok(false)` held by another process,
/// `Err` when the file system refuses advisory locks.
fn try_advisory_lock(f: &File) -> std::io::Result<bool> {
    match f.try_lock() {
        Ok(()) => Ok(true),
        Err(std::fs::TryLockError::WouldBlock) => Ok(false),
        Err(std::fs::TryLockError::Error(e)) => Err(e),
    }
}

/// The holder named by a lock or pid file's `pid N` line.
fn holder_of(path: &Path) -> String {
    let text = fs::read_to_string(path).unwrap_or_default();
    match text.trim() {
        "" => "pid unknown".into(),
        t => t.to_string(),
    }
}

impl RunDir {
    /// Take the folder's lock (see the module docs): an OS advisory lock on `run.lock`, which
    /// then holds this process's `pid N`; the kernel releases it when the process dies, so a
    /// lock is never stale. A folder locked by another live process is
    /// [`TrainError::Locked`]. Where the file system refuses advisory locks, falls back to
    /// creating `run.pid` (which must not exist: [`TrainError::PidFileExists`]) and warns.
    ///
    /// Holding the lock, it removes the temporary files of atomic writes ([`TEMP_PREFIX`]) that
    /// a killed writer left in the folder and its immediate subfolders.
    pub fn lock(&self) -> Result<RunLock, TrainError> {
        self.lock_with(try_advisory_lock)
    }

    /// [`RunDir::lock`] with the advisory-lock call given (tests simulate a refusing file
    /// system with it).
    fn lock_with(
        &self,
        try_lock: impl Fn(&File) -> std::io::Result<bool>,
    ) -> Result<RunLock, TrainError> {
        fs::create_dir_all(&self.root).map_err(|e| io(&self.root, e))?;
        let path = self.lock_path();
        // no truncation before the lock is ours: the file names the current holder
        let mut f = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| io(&path, e))?;
        let lock = match try_lock(&f) {
            Ok(true) => {
                if self.pid_path().exists() {
                    // a writer on a client that refuses advisory locks holds the folder
                    return Err(TrainError::PidFileExists {
                        holder: holder_of(&self.pid_path()),
                        lock: self.pid_path(),
                    });
                }
                f.set_len(0).map_err(|e| io(&path, e))?;
                writeln!(f, "pid {}", std::process::id()).map_err(|e| io(&path, e))?;
                f.sync_all().map_err(|e| io(&path, e))?;
                RunLock {
                    held: HeldLock::Advisory(f),
                }
            }
            Ok(false) => {
                return Err(TrainError::Locked {
                    holder: holder_of(&path),
                    lock: path,
                });
            }
            Err(e) => {
                drop(f);
                tracing::warn!(
                    "{}: the file system refuses advisory locks ({e}); falling back to the pid \
                     file {PID_FILE}, which a killed process leaves behind (delete it by hand \
                     once no process uses the folder)",
                    self.root.display()
                );
                self.lock_pid_file()?
            }
        };
        self.remove_stale_temporaries()?;
        Ok(lock)
    }

    /// The fallback lock: create `run.pid` (which must not exist) holding this process's id.
    fn lock_pid_file(&self) -> Result<RunLock, TrainError> {
        let path = self.pid_path();
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                let guard = RunLock {
                    held: HeldLock::PidFile(path.clone()),
                };
                writeln!(f, "pid {}", std::process::id()).map_err(|e| io(&path, e))?;
                f.sync_all().map_err(|e| io(&path, e))?;
                Ok(guard)
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                Err(TrainError::PidFileExists {
                    holder: holder_of(&path),
                    lock: path,
                })
            }
            Err(e) => Err(io(&path, e)),
        }
    }

    /// Remove the temporary files of [`write_atomic`] in the folder and its immediate
    /// subfolders (and `episodes/decisions/`): left by a writer that was killed between writing
    /// and renaming one. Only called under the lock, when no other writer can be active.
    fn remove_stale_temporaries(&self) -> Result<(), TrainError> {
        let mut dirs = vec![self.root.clone()];
        if let Ok(d) = fs::read_dir(&self.root) {
            dirs.extend(
                d.flatten()
                    .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
                    .map(|e| e.path()),
            );
        }
        dirs.push(self.episodes_dir().join(super::DECISIONS_DIR));
        for dir in dirs {
            let Ok(entries) = fs::read_dir(&dir) else {
                continue;
            };
            for e in entries.flatten() {
                if e.file_name().to_string_lossy().starts_with(TEMP_PREFIX) {
                    let p = e.path();
                    tracing::info!("removing {} left by a killed writer", p.display());
                    fs::remove_file(&p).map_err(|err| io(&p, err))?;
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::write_atomic;

    fn locked(dir: &RunDir) -> Option<String> {
        match dir.lock() {
            Err(TrainError::Locked { holder, .. }) => Some(holder),
            Err(e) => panic!("unexpected error {e}"),
            Ok(_) => None,
        }
    }

    /// `dir.lock()`, retried for up to a second while it reports the lock held: a process forked
    /// by another test of this binary (the provenance test runs `git`) shares an open file
    /// description of ours — and so its lock — from its fork until its exec closes it, so a
    /// release can show a moment late (seen once in CI).
    fn lock_soon(dir: &RunDir) -> Result<RunLock, TrainError> {
        let mut last = dir.lock();
        for _ in 0..100 {
            if !matches!(last, Err(TrainError::Locked { .. })) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
            last = dir.lock();
        }
        last
    }

    #[test]
    fn the_advisory_lock_is_exclusive_released_on_drop_and_its_file_kept() {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = RunDir::new(&tmp.path().join("run"));
        let me = format!("pid {}", std::process::id());
        let held = dir.lock().expect("lock");
        assert!(held.is_advisory());
        // a second open file description is refused, naming the holder
        assert_eq!(locked(&dir).as_deref(), Some(me.as_str()));
        drop(held);
        assert!(dir.lock_path().exists(), "the lock file is never unlinked");
        drop(lock_soon(&dir).expect("released on drop"));
        // a lock file left by a dead process holds no lock; the new holder writes its pid
        fs::write(dir.lock_path(), "pid 999999\n").expect("w");
        let held = lock_soon(&dir).expect("lock");
        assert_eq!(
            fs::read_to_string(dir.lock_path()).expect("r"),
            format!("{me}\n")
        );
        drop(held);
        assert!(!dir.is_nonempty(), "run.lock alone is an empty run folder");
    }

    #[test]
    fn a_file_system_refusing_advisory_locks_falls_back_to_the_pid_file() {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = RunDir::new(&tmp.path().join("run"));
        let refuse = |_: &File| -> std::io::Result<bool> {
            Err(std::io::Error::new(
                std::io::ErrorKind::Unsupported,
                "no locks here",
            ))
        };
        let held = dir.lock_with(refuse).expect("fallback lock");
        assert!(!held.is_advisory());
        let me = format!("pid {}", std::process::id());
        assert_eq!(
            fs::read_to_string(dir.pid_path()).expect("pid file"),
            format!("{me}\n")
        );
        match dir.lock_with(refuse) {
            Err(e @ TrainError::PidFileExists { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains("run.pid") && msg.contains("delete") && msg.contains(&me),
                    "{msg}"
                );
            }
            other => panic!("expected PidFileExists, got {other:?}"),
        }
        // a client that does take advisory locks respects the pid file too
        assert!(matches!(dir.lock(), Err(TrainError::PidFileExists { .. })));
        drop(held);
        assert!(
            !dir.pid_path().exists(),
            "the pid file is removed on release"
        );
        drop(dir.lock_with(refuse).expect("free again"));
    }

    #[test]
    fn taking_the_lock_removes_temporaries_a_killed_writer_left() {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = RunDir::new(tmp.path());
        let stale = [
            tmp.path().join(format!("{TEMP_PREFIX}a1")),
            tmp.path()
                .join("checkpoint")
                .join(format!("{TEMP_PREFIX}b2")),
            dir.decisions_path("e")
                .with_file_name(format!("{TEMP_PREFIX}c3")),
        ];
        write_atomic(&dir.checkpoint_path(), b"state").expect("w");
        write_atomic(&dir.decisions_path("e"), b"{}").expect("w");
        for p in &stale {
            fs::write(p, b"torn").expect("w");
        }
        fs::write(tmp.path().join("keep.tmp"), b"x").expect("w");
        let _lock = dir.lock().expect("lock");
        for p in &stale {
            assert!(!p.exists(), "{} kept", p.display());
        }
        assert!(tmp.path().join("keep.tmp").exists());
        assert_eq!(fs::read(dir.checkpoint_path()).expect("r"), b"state");
    }
}
