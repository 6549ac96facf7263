//! The run folder: the one place that knows its layout and writes its files.
//!
//! ```text
//! RUN_DIR/
//!   config.toml        resolved configuration, first line `# qmdrl run: …` names the run
//!   metrics.csv        one row per training epoch (deterministic columns only)
//!   eval.csv           one row per evaluation
//!   timing.csv         wall-clock figures (the only file that holds them)
//!   summary.json       final metrics, parameter counts, wall time, config hash
//!   checkpoint/state.bin     latest full checkpoint, or the final parameters once finished
//!   checkpoint/previous.bin  the full checkpoint before it (the fallback; removed at the end)
//!   episodes/*.json    chosen evaluation episodes (the environment's records)
//!   episodes/decisions/*.json  the algorithm's decisions in each of them (networks only)
//!   run.lock           the advisory lock file ("pid N" of the last process that held it)
//!   run.pid            only where the file system refuses advisory locks: the fallback pid file
//! ```
//!
//! **What is atomic, what is appended.** Whole files — `config.toml`, `summary.json`,
//! checkpoints, episode records, `deployed-*.csv`, `eval-*.csv` and a log's first header — are
//! written by [`write_atomic`] (temporary file in the same folder, fsync, rename, fsync of the
//! folder): a reader sees the old file or the new one. The logs `metrics.csv`, `eval.csv` and
//! `timing.csv` are appended row by row ([`csv_files`]), by nature not atomic: they are fsynced
//! before every checkpoint, which records their byte lengths, and a resume cuts them back to
//! those lengths (a torn tail is dropped) or refuses a log that lost rows the checkpoint counted.
//!
//! **Two checkpoints.** A new full checkpoint renames the current one to `previous.bin` just
//! before its own rename; a resume that finds `state.bin` corrupted, missing, or ahead of logs
//! that lost rows falls back to `previous.bin` — cutting the logs to *its* lengths — and warns,
//! naming both ([`RunDir::resumable`]).
//!
//! **One writer per folder** ([`RunDir::lock`], module `lock`): an OS advisory lock on
//! `run.lock`, released by the kernel when the process exits in any way — `kill -9` included —
//! so a crashed run resumes with no file deleted by hand. The lock file is never unlinked:
//! unlinking would let one process lock the old inode and another a new file of the same name,
//! two holders of "the" lock. Where the file system refuses advisory locks (some network file
//! systems), the lock falls back to the exclusive creation of `run.pid` (removed when the guard
//! drops; one left by a killed process must be deleted by hand), with a warning saying so.
//!
//! Test-only pause points (module `failpoint`) exist only in builds with the `failpoints`
//! cargo feature.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::TrainError;
use crate::algorithm::DecisionRecord;

/// The folder of `episodes/` that holds the decision records.
pub(crate) const DECISIONS_DIR: &str = "decisions";

pub mod csv_files;
pub(crate) mod failpoint;
mod lock;
mod resume;

pub use csv_files::{
    CsvError, CsvFile, CsvRecorder, Deployed, LogHeaders, Logs, Row, TIMING_HEADER, csv_header,
    fmt_f64, read_deployed, read_eval, read_metrics, read_timing_totals, valid_csv_prefix,
    write_deployed, write_eval_under,
};
pub use lock::RunLock;
pub use resume::Resumable;

const IDENTITY_PREFIX: &str = "# qmdrl run: ";

/// What a run is: the identity stored in `config.toml`'s first line and in checkpoints.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct RunIdentity {
    /// Scenario name.
    pub scenario: String,
    /// Policy name (`quantum`, `mlp`, …).
    pub policy: String,
    /// Run seed.
    pub seed: u64,
    /// the application's hash of the run's configuration (the drone runs: `drone_run::RunConfig::hash_for`) for its policy: name, env, train and that policy's
    /// sections of the resolved configuration.
    pub config_hash: String,
}

impl RunIdentity {
    /// The first field that differs from `other`, as `(field, self, other)`.
    pub fn difference(&self, other: &RunIdentity) -> Option<(&'static str, String, String)> {
        if self.scenario != other.scenario {
            return Some(("scenario", self.scenario.clone(), other.scenario.clone()));
        }
        if self.policy != other.policy {
            return Some(("policy", self.policy.clone(), other.policy.clone()));
        }
        if self.seed != other.seed {
            return Some(("seed", self.seed.to_string(), other.seed.to_string()));
        }
        if self.config_hash != other.config_hash {
            return Some((
                "config hash",
                self.config_hash.clone(),
                other.config_hash.clone(),
            ));
        }
        None
    }
}

/// Name of the advisory lock file of a run folder (never unlinked).
pub const LOCK_FILE: &str = "run.lock";

/// Name of the pid file standing in for the lock where the file system refuses advisory locks.
pub const PID_FILE: &str = "run.pid";

/// Prefix of the temporary files of [`write_atomic`]; [`RunDir::lock`] removes the ones a
/// killed writer left in the run folder.
pub const TEMP_PREFIX: &str = ".qmdrl-tmp-";

/// A run folder.
#[derive(Debug, Clone)]
pub struct RunDir {
    root: PathBuf,
}

fn io(path: &Path, e: std::io::Error) -> TrainError {
    TrainError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Write `bytes` to `path` atomically — the one implementation in the workspace (`viz` and
/// `xtask` call it): a uniquely named temporary file in the same folder
/// (`tempfile::NamedTempFile::new_in`, so concurrent writers never share one), write, fsync
/// the file, rename over `path`, fsync the folder. A reader sees the old file or the new one,
/// never a mixture; the folder is created when missing.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    write_atomic_then(path, bytes, || Ok(()))
}

/// [`write_atomic`] calling `before_rename` once the temporary file is written and fsynced,
/// just before it is renamed over `path` (a test-only pause point; keeping the previous
/// checkpoint).
fn write_atomic_then(
    path: &Path,
    bytes: &[u8],
    before_rename: impl FnOnce() -> Result<(), TrainError>,
) -> Result<(), TrainError> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut tmp = tempfile::Builder::new()
        .prefix(TEMP_PREFIX)
        .tempfile_in(dir)
        .map_err(|e| io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| io(tmp.path(), e))?;
    tmp.as_file().sync_all().map_err(|e| io(tmp.path(), e))?;
    before_rename()?;
    tmp.persist(path).map_err(|e| io(path, e.error))?;
    sync_dir(dir)
}

/// Remove `path`; a missing file is no error.
fn remove_if_present(path: &Path) -> Result<(), TrainError> {
    match fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(io(path, e)),
    }
}

/// fsync a folder so a rename in it is durable (folders that cannot be synced on this
/// platform or file system are accepted as they are).
fn sync_dir(dir: &Path) -> Result<(), TrainError> {
    let d = File::open(dir).map_err(|e| io(dir, e))?;
    match d.sync_all() {
        Ok(()) => Ok(()),
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::InvalidInput
                    | std::io::ErrorKind::Unsupported
                    | std::io::ErrorKind::PermissionDenied
            ) =>
        {
            Ok(())
        }
        Err(e) => Err(io(dir, e)),
    }
}

impl RunDir {
    /// The run folder at `root` (nothing is created yet).
    pub fn new(root: &Path) -> Self {
        Self {
            root: root.to_path_buf(),
        }
    }

    /// The folder.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// `config.toml`.
    pub fn config_path(&self) -> PathBuf {
        self.root.join("config.toml")
    }
    /// `metrics.csv`.
    pub fn metrics_path(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }
    /// `eval.csv`.
    pub fn eval_path(&self) -> PathBuf {
        self.root.join("eval.csv")
    }
    /// `deployed-{label}.csv`: evaluations with one key set to other values ([`Deployed`]).
    pub fn deployed_path(&self, label: &str) -> PathBuf {
        self.root.join(format!("deployed-{label}.csv"))
    }
    /// `timing.csv`.
    pub fn timing_path(&self) -> PathBuf {
        self.root.join("timing.csv")
    }
    /// `summary.json`.
    pub fn summary_path(&self) -> PathBuf {
        self.root.join("summary.json")
    }
    /// `checkpoint/state.bin`.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.root.join("checkpoint").join("state.bin")
    }
    /// `checkpoint/previous.bin`: the full checkpoint before the latest one.
    pub fn previous_checkpoint_path(&self) -> PathBuf {
        self.root.join("checkpoint").join("previous.bin")
    }
    /// `episodes/`.
    pub fn episodes_dir(&self) -> PathBuf {
        self.root.join("episodes")
    }

    /// `run.lock`.
    pub fn lock_path(&self) -> PathBuf {
        self.root.join(LOCK_FILE)
    }

    /// `run.pid` (the lock's fallback where advisory locks are refused).
    pub fn pid_path(&self) -> PathBuf {
        self.root.join(PID_FILE)
    }

    /// Whether the folder exists and holds anything besides `run.lock` and `run.pid`.
    pub fn is_nonempty(&self) -> bool {
        fs::read_dir(&self.root)
            .map(|d| {
                d.flatten()
                    .any(|e| e.file_name() != LOCK_FILE && e.file_name() != PID_FILE)
            })
            .unwrap_or(false)
    }

    /// Write `config.toml`: the identity line, then the resolved configuration.
    pub fn write_config(&self, id: &RunIdentity, resolved_toml: &str) -> Result<(), TrainError> {
        let line = serde_json::to_string(id).map_err(|e| TrainError::Io {
            path: self.config_path(),
            message: e.to_string(),
        })?;
        let text = format!("{IDENTITY_PREFIX}{line}\n{resolved_toml}");
        write_atomic(&self.config_path(), text.as_bytes())
    }

    /// The identity recorded in `config.toml` (`None` when there is no config.toml).
    pub fn read_identity(&self) -> Result<Option<RunIdentity>, TrainError> {
        let p = self.config_path();
        let text = match fs::read_to_string(&p) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(io(&p, e)),
        };
        let first = text.lines().next().unwrap_or("");
        let json = first
            .strip_prefix(IDENTITY_PREFIX)
            .ok_or_else(|| TrainError::NotARun {
                dir: self.root.clone(),
                reason: "config.toml does not start with the `# qmdrl run:` identity line".into(),
            })?;
        serde_json::from_str(json)
            .map(Some)
            .map_err(|e| TrainError::NotARun {
                dir: self.root.clone(),
                reason: format!("bad identity line in config.toml: {e}"),
            })
    }

    /// Read a whole file (`None` when it does not exist).
    pub fn read_optional(&self, path: &Path) -> Result<Option<Vec<u8>>, TrainError> {
        match fs::read(path) {
            Ok(b) => Ok(Some(b)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io(path, e)),
        }
    }

    /// Write `summary.json`.
    pub fn write_summary(&self, json: &str) -> Result<(), TrainError> {
        write_atomic_then(&self.summary_path(), json.as_bytes(), || {
            failpoint::test_pause("summary-temp");
            Ok(())
        })
    }

    /// Remove `summary.json` (nothing happens when there is none).
    pub fn remove_summary(&self) -> Result<(), TrainError> {
        remove_if_present(&self.summary_path())
    }

    /// Write a full checkpoint as `state.bin`, keeping the one it replaces as `previous.bin`
    /// (renamed just before the new file's own rename, so at every moment one of the two is a
    /// whole checkpoint; [`RunDir::resumable`] falls back to it).
    pub fn write_checkpoint(&self, bytes: &[u8]) -> Result<(), TrainError> {
        let (current, previous) = (self.checkpoint_path(), self.previous_checkpoint_path());
        write_atomic_then(&current, bytes, || {
            failpoint::test_pause("checkpoint-temp");
            match fs::rename(&current, &previous) {
                Ok(()) => Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
                Err(e) => Err(io(&current, e)),
            }
        })?;
        failpoint::test_pause("checkpoint-done");
        Ok(())
    }

    /// Write the final checkpoint (a finished run's parameters) over the full one, then remove
    /// `previous.bin`, which a finished run no longer needs.
    pub fn write_final_checkpoint(&self, bytes: &[u8]) -> Result<(), TrainError> {
        write_atomic_then(&self.checkpoint_path(), bytes, || {
            failpoint::test_pause("checkpoint-temp");
            Ok(())
        })?;
        failpoint::test_pause("checkpoint-done");
        self.remove_previous_checkpoint()
    }

    /// Remove `checkpoint/previous.bin` (nothing happens when there is none).
    pub fn remove_previous_checkpoint(&self) -> Result<(), TrainError> {
        remove_if_present(&self.previous_checkpoint_path())
    }

    /// Write an episode record as `episodes/{name}.json`.
    pub fn write_episode<R: serde::Serialize>(
        &self,
        name: &str,
        record: &R,
    ) -> Result<(), TrainError> {
        let path = self.episodes_dir().join(format!("{name}.json"));
        let json = serde_json::to_vec(record).map_err(|e| TrainError::Io {
            path: path.clone(),
            message: e.to_string(),
        })?;
        write_atomic(&path, &json)
    }

    /// Write an episode's decisions as `episodes/decisions/{name}.json`.
    pub fn write_decisions(&self, name: &str, record: &DecisionRecord) -> Result<(), TrainError> {
        let path = self.decisions_path(name);
        let json = serde_json::to_vec(record).map_err(|e| TrainError::Io {
            path: path.clone(),
            message: e.to_string(),
        })?;
        write_atomic(&path, &json)
    }

    /// `episodes/decisions/{name}.json`: the decisions of episode `name`.
    pub fn decisions_path(&self, name: &str) -> PathBuf {
        self.episodes_dir()
            .join(DECISIONS_DIR)
            .join(format!("{name}.json"))
    }

    /// The decisions of episode `name`, `None` when the run recorded none (a scripted
    /// controller, or a run folder from before decisions were recorded).
    pub fn read_decisions(&self, name: &str) -> Result<Option<DecisionRecord>, TrainError> {
        let path = self.decisions_path(name);
        let Some(bytes) = self.read_optional(&path)? else {
            return Ok(None);
        };
        serde_json::from_slice(&bytes)
            .map(Some)
            .map_err(|e| TrainError::Io {
                path,
                message: format!("not a decision record: {e}"),
            })
    }

    /// Every episode record in `episodes/`, sorted by file name, as `(name, record)`.
    pub fn read_episodes<R: serde::de::DeserializeOwned>(
        &self,
    ) -> Result<Vec<(String, R)>, TrainError> {
        let dir = self.episodes_dir();
        let mut names: Vec<PathBuf> = match fs::read_dir(&dir) {
            Ok(d) => d
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "json"))
                .collect(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(io(&dir, e)),
        };
        names.sort();
        let mut out = Vec::with_capacity(names.len());
        for p in names {
            let bytes = fs::read(&p).map_err(|e| io(&p, e))?;
            let rec: R = serde_json::from_slice(&bytes).map_err(|e| TrainError::Io {
                path: p.clone(),
                message: format!("not an episode record: {e}"),
            })?;
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            out.push((name, rec));
        }
        Ok(out)
    }

    /// Remove the stale pieces of a run that restarts from epoch 0.
    pub fn clear_outputs(&self) -> Result<(), TrainError> {
        for p in [
            self.summary_path(),
            self.checkpoint_path(),
            self.previous_checkpoint_path(),
        ] {
            remove_if_present(&p)?;
        }
        match fs::remove_dir_all(self.episodes_dir()) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io(&self.episodes_dir(), e)),
        }
    }
}

/// The decisions recorded beside episode `name` of a run folder (`episodes/decisions/`);
/// `None` when there are none (see [`RunDir::read_decisions`]).
pub fn load_decisions(run_dir: &Path, name: &str) -> Result<Option<DecisionRecord>, TrainError> {
    RunDir::new(run_dir).read_decisions(name)
}

/// The episode records of a run folder's `episodes/` (the environment's record type `R`), as
/// `(name, record)` sorted by name.
pub fn load_episodes<R: serde::de::DeserializeOwned>(
    run_dir: &Path,
) -> Result<Vec<(String, R)>, TrainError> {
    RunDir::new(run_dir).read_episodes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn concurrent_atomic_writers_never_mix_or_leave_temporary_files() {
        let tmp = tempfile::tempdir().expect("tmp");
        let path = tmp.path().join("sub").join("f.txt");
        let contents: Vec<Vec<u8>> = (0..6u8).map(|i| vec![b'a' + i; 10_000]).collect();
        std::thread::scope(|s| {
            for c in &contents {
                let path = &path;
                s.spawn(move || {
                    for _ in 0..40 {
                        write_atomic(path, c).expect("write");
                    }
                });
            }
        });
        let got = fs::read(&path).expect("read");
        assert!(contents.contains(&got), "a mixture of writes");
        let names: Vec<_> = fs::read_dir(path.parent().expect("dir"))
            .expect("ls")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names, ["f.txt"]);
        // missing folders are created
        write_atomic(&tmp.path().join("a/b/x"), b"1").expect("write");
        assert_eq!(fs::read(tmp.path().join("a/b/x")).expect("read"), b"1");
    }
}
