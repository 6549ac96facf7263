//! The run folder: the one place that knows its layout and writes its files.
//!
//! ```text
//! RUN_DIR/
//!   config.toml        resolved configuration, first line `# qmdrl run: …` names the run
//!   metrics.csv        one row per training epoch (deterministic columns only)
//!   eval.csv           one row per evaluation
//!   timing.csv         wall-clock figures (the only file that holds them)
//!   summary.json       final metrics, parameter counts, wall time, config hash
//!   checkpoint/state.bin   latest full checkpoint, or the final parameters once finished
//!   episodes/*.json    chosen evaluation episodes (EpisodeRecord)
//!   run.lock           the advisory lock file ("pid N" of the last process that held it)
//!   run.pid            only where the file system refuses advisory locks: the fallback pid file
//! ```
//!
//! Whole files are written atomically (temporary file, fsync, rename); CSV files are appended
//! row by row and, on resume, cut back to the byte length the checkpoint recorded.
//!
//! **One writer per folder.** [`RunDir::lock`] takes an OS advisory lock (`flock` on Unix,
//! `LockFileEx` on Windows, through `std::fs::File::try_lock`) on `run.lock`. The kernel
//! releases it when the process exits in any way — `kill -9` included — so a crashed run
//! resumes with no file deleted by hand. The lock file is never unlinked: unlinking would let
//! one process lock the old inode and another a new file of the same name, two holders of
//! "the" lock. Where the file system refuses advisory locks (some network file systems), the
//! lock falls back to the exclusive creation of `run.pid` (removed when the guard drops; one
//! left by a killed process must be deleted by hand), with a warning saying so.
//!
//! **Test-only pause points** ([`test_pause`]): with `QMDRL_TEST_PAUSE=point` (or `point@n`,
//! the n-th time) set, a process reaching `point` creates the file named by
//! `QMDRL_TEST_PAUSE_MARKER` and sleeps, so a test can `kill -9` it exactly there. Points:
//! `checkpoint-temp` and `summary-temp` (the temporary file of the atomic write is written and
//! fsynced, not yet renamed), `checkpoint-done` (the checkpoint is in place; the loop has not
//! yet flushed its recorders) and `after-summary` (between the two final writes). Unset — as in
//! every real run — they cost one environment lookup per checkpoint.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use drone_env::EpisodeRecord;

use crate::TrainError;
use crate::recorder::{Recorder, RecorderError};

/// Header of `timing.csv`: `wall_s` is the whole epoch, `eval_s` its evaluation (0 when none
/// ran), `steps_per_s` the training steps over the training time `wall_s − eval_s`.
pub const TIMING_HEADER: &str = "epoch,wall_s,steps_per_s,eval_s";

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
    /// [`crate::RunConfig::hash_for`] of the run's policy: name, env, train and that policy's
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
    write_atomic_at(path, bytes, None)
}

/// [`write_atomic`] with the test-only pause point `pause` between writing the temporary file
/// and renaming it.
fn write_atomic_at(path: &Path, bytes: &[u8], pause: Option<&str>) -> Result<(), TrainError> {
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
    if let Some(point) = pause {
        test_pause(point);
    }
    tmp.persist(path).map_err(|e| io(path, e.error))?;
    sync_dir(dir)
}

/// Environment variable naming the test-only pause point: `point` or `point@n` (the n-th time
/// the point is reached in this process, 1-based). Never set in real runs.
pub const TEST_PAUSE_ENV: &str = "QMDRL_TEST_PAUSE";
/// Environment variable naming the marker file a paused process creates.
pub const TEST_PAUSE_MARKER_ENV: &str = "QMDRL_TEST_PAUSE_MARKER";
/// How long a paused process sleeps before it goes on (the test kills it long before).
const TEST_PAUSE_SECONDS: u64 = 120;

/// Test-only: when [`TEST_PAUSE_ENV`] selects `point` (and this is its selected occurrence),
/// create the marker file named by [`TEST_PAUSE_MARKER_ENV`] (holding the point's name), then
/// sleep so that a test can `kill -9` the process at exactly this point. Does nothing when the
/// variable is unset or names another point.
pub fn test_pause(point: &str) {
    static HITS: std::sync::Mutex<std::collections::BTreeMap<String, usize>> =
        std::sync::Mutex::new(std::collections::BTreeMap::new());
    let Ok(spec) = std::env::var(TEST_PAUSE_ENV) else {
        return;
    };
    let (name, nth) = match spec.split_once('@') {
        Some((n, k)) => (n, k.trim().parse::<usize>().unwrap_or(1)),
        None => (spec.as_str(), 1),
    };
    if name.trim() != point {
        return;
    }
    let hit = match HITS.lock() {
        Ok(mut hits) => {
            let c = hits.entry(point.to_string()).or_insert(0);
            *c += 1;
            *c
        }
        Err(_) => return,
    };
    if hit != nth {
        return;
    }
    if let Some(marker) = std::env::var_os(TEST_PAUSE_MARKER_ENV) {
        let _ = fs::write(&marker, point);
    }
    eprintln!("test hook: paused at `{point}` (occurrence {hit}) for {TEST_PAUSE_SECONDS} s");
    std::thread::sleep(std::time::Duration::from_secs(TEST_PAUSE_SECONDS));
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
    /// subfolders: left by a writer that was killed between writing and renaming one. Only
    /// called under the lock, when no other writer can be active.
    fn remove_stale_temporaries(&self) -> Result<(), TrainError> {
        let mut dirs = vec![self.root.clone()];
        if let Ok(d) = fs::read_dir(&self.root) {
            dirs.extend(
                d.flatten()
                    .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
                    .map(|e| e.path()),
            );
        }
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
        write_atomic_at(&self.summary_path(), json.as_bytes(), Some("summary-temp"))
    }

    /// Remove `summary.json` (nothing happens when there is none).
    pub fn remove_summary(&self) -> Result<(), TrainError> {
        match fs::remove_file(self.summary_path()) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io(&self.summary_path(), e)),
        }
    }

    /// Write the checkpoint file.
    pub fn write_checkpoint(&self, bytes: &[u8]) -> Result<(), TrainError> {
        write_atomic_at(&self.checkpoint_path(), bytes, Some("checkpoint-temp"))?;
        test_pause("checkpoint-done");
        Ok(())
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

    /// Every episode record in `episodes/`, sorted by file name, as `(name, record)`.
    pub fn read_episodes(&self) -> Result<Vec<(String, EpisodeRecord)>, TrainError> {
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
            let rec: EpisodeRecord =
                serde_json::from_slice(&bytes).map_err(|e| TrainError::Io {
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

    /// Open a CSV file for appending.
    ///
    /// `resume = None` (a run starting at epoch 0) creates it with `header`. `resume =
    /// Some((len, epoch))` continues a checkpointed run: the file is cut back to the `len`
    /// bytes it had when the checkpoint after `epoch` completed epochs was written, provided
    /// those bytes are the header and whole rows (see [`valid_csv_prefix`]). Otherwise (the
    /// file is shorter, or was rewritten) it falls back to keeping the header and every row
    /// with the full field count and strictly increasing epochs below `epoch`, and logs a
    /// warning.
    pub fn open_csv(
        &self,
        path: &Path,
        header: &str,
        resume: Option<(u64, usize)>,
    ) -> Result<CsvFile, TrainError> {
        let mut cut = None;
        if let Some((len, epoch)) = resume {
            let old = self.read_optional(path)?.unwrap_or_default();
            let n = usize::try_from(len).unwrap_or(usize::MAX);
            if old.len() >= n && valid_csv_prefix(&old[..n], header, epoch) {
                cut = Some(len);
            } else {
                tracing::warn!(
                    "{}: not {len} bytes of whole rows as at the checkpoint; keeping the valid rows",
                    path.display()
                );
                let text = valid_csv_rows(&old, header, epoch);
                write_atomic(path, text.as_bytes())?;
            }
        } else {
            write_atomic(path, format!("{header}\n").as_bytes())?;
        }
        let f = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        if let Some(len) = cut {
            f.set_len(len).map_err(|e| io(path, e))?;
            f.sync_data().map_err(|e| io(path, e))?;
        }
        let len = f.metadata().map_err(|e| io(path, e))?.len();
        Ok(CsvFile {
            path: path.to_path_buf(),
            w: BufWriter::new(f),
            len,
        })
    }

    /// Remove the stale pieces of a run that restarts from epoch 0.
    pub fn clear_outputs(&self) -> Result<(), TrainError> {
        for p in [self.summary_path(), self.checkpoint_path()] {
            match fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(io(&p, e)),
            }
        }
        match fs::remove_dir_all(self.episodes_dir()) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(io(&self.episodes_dir(), e)),
        }
    }
}

/// Whether `bytes` is `header` and whole rows: each line ends with a newline, has the
/// header's field count and an epoch (first field) strictly above the previous row's and
/// below `below`.
pub fn valid_csv_prefix(bytes: &[u8], header: &str, below: usize) -> bool {
    let Ok(text) = std::str::from_utf8(bytes) else {
        return false;
    };
    let Some(body) = text.strip_prefix(header).and_then(|t| t.strip_prefix('\n')) else {
        return false;
    };
    if !(body.is_empty() || body.ends_with('\n')) {
        return false;
    }
    let n = header.split(',').count();
    let mut last: Option<usize> = None;
    body.lines().all(|line| match row_epoch(line, n) {
        Some(e) if e < below && last.is_none_or(|l| e > l) => {
            last = Some(e);
            true
        }
        _ => false,
    })
}

/// The epoch of a row with `n` fields (`None`: wrong field count or no epoch).
fn row_epoch(line: &str, n: usize) -> Option<usize> {
    if line.split(',').count() != n {
        return None;
    }
    line.split(',').next()?.parse().ok()
}

/// `header` and the rows of `old` (after its first line) that have the header's field count,
/// a whole line, and epochs strictly increasing and below `below`.
fn valid_csv_rows(old: &[u8], header: &str, below: usize) -> String {
    let old = String::from_utf8_lossy(old);
    let n = header.split(',').count();
    let mut text = format!("{header}\n");
    let mut last: Option<usize> = None;
    let mut rest = old.split_inclusive('\n').skip(1);
    for line in &mut rest {
        let Some(line) = line.strip_suffix('\n') else {
            break; // a torn last line
        };
        if let Some(e) = row_epoch(line, n)
            && e < below
            && last.is_none_or(|l| e > l)
        {
            last = Some(e);
            text.push_str(line);
            text.push('\n');
        }
    }
    text
}

/// An append-only CSV file.
#[derive(Debug)]
pub struct CsvFile {
    path: PathBuf,
    w: BufWriter<File>,
    len: u64,
}

impl CsvFile {
    /// Append one row (fields already formatted).
    pub fn row(&mut self, fields: &[String]) -> Result<(), TrainError> {
        let line = fields.join(",");
        writeln!(self.w, "{line}").map_err(|e| io(&self.path, e))?;
        self.len += line.len() as u64 + 1;
        Ok(())
    }

    /// Bytes in the file once everything appended is flushed (what a checkpoint records).
    pub fn len(&self) -> u64 {
        self.len
    }

    /// Whether the file is empty (never: it holds at least its header).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Flush to the OS and fsync.
    pub fn sync(&mut self) -> Result<(), TrainError> {
        self.w.flush().map_err(|e| io(&self.path, e))?;
        self.w.get_ref().sync_data().map_err(|e| io(&self.path, e))
    }
}

/// Format a float for the CSV files: shortest round-trip form, `NaN` for "none".
pub fn fmt_f64(v: f64) -> String {
    format!("{v}")
}

/// A [`Recorder`] writing scalars as `tag,epoch,value` rows to one CSV file (episodes are
/// counted, not stored: the run folder's `episodes/` holds the chosen ones).
#[derive(Debug)]
pub struct CsvRecorder {
    path: PathBuf,
    w: BufWriter<File>,
    /// Episodes seen.
    pub episodes_seen: usize,
}

impl CsvRecorder {
    /// Create (truncate) `path` and write the header.
    pub fn create(path: &Path) -> Result<Self, RecorderError> {
        let err = |e: std::io::Error| RecorderError {
            recorder: "csv".into(),
            message: format!("{}: {e}", path.display()),
        };
        if let Some(d) = path.parent() {
            fs::create_dir_all(d).map_err(err)?;
        }
        let f = File::create(path).map_err(err)?;
        let mut w = BufWriter::new(f);
        writeln!(w, "tag,epoch,value").map_err(err)?;
        Ok(Self {
            path: path.to_path_buf(),
            w,
            episodes_seen: 0,
        })
    }
}

impl Recorder for CsvRecorder {
    fn scalar(&mut self, tag: &str, epoch: usize, value: f64) -> Result<(), RecorderError> {
        writeln!(self.w, "{tag},{epoch},{value}").map_err(|e| RecorderError {
            recorder: "csv".into(),
            message: format!("{}: {e}", self.path.display()),
        })
    }
    fn episode(
        &mut self,
        _epoch: usize,
        _index: usize,
        _record: &dyn std::any::Any,
    ) -> Result<(), RecorderError> {
        self.episodes_seen += 1;
        Ok(())
    }
    fn flush(&mut self) -> Result<(), RecorderError> {
        self.w.flush().map_err(|e| RecorderError {
            recorder: "csv".into(),
            message: format!("{}: {e}", self.path.display()),
        })
    }
}

/// One row of `metrics.csv` or `eval.csv`: the epoch and named values, in column order. The
/// names are the environment's declared metrics (and, in `metrics.csv`, the algorithm's
/// statistics); a `None` value is an empty field (e.g. a post-failure metric in an episode
/// without failure).
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Epoch (for an evaluation: the epoch after which it ran).
    pub epoch: usize,
    /// Column names after `epoch`.
    pub columns: Arc<[String]>,
    /// One value per column.
    pub values: Vec<Option<f64>>,
}

impl Row {
    /// The value of column `name` (`None`: no such column, or an empty field).
    pub fn get(&self, name: &str) -> Option<f64> {
        let i = self.columns.iter().position(|c| c == name)?;
        self.values.get(i).copied().flatten()
    }

    /// The CSV fields: the epoch, then every value (`NaN` as `NaN`, `None` empty).
    pub fn fields(&self) -> Vec<String> {
        std::iter::once(self.epoch.to_string())
            .chain(
                self.values
                    .iter()
                    .map(|v| v.map(fmt_f64).unwrap_or_default()),
            )
            .collect()
    }
}

/// The header line of a CSV with `epoch` and `columns`.
pub fn csv_header(columns: &[String]) -> String {
    std::iter::once("epoch")
        .chain(columns.iter().map(String::as_str))
        .collect::<Vec<_>>()
        .join(",")
}

/// Read a `metrics.csv` / `eval.csv`-shaped file: its header names the columns.
fn read_rows(path: &Path) -> Result<Vec<Row>, TrainError> {
    let text = fs::read_to_string(path).map_err(|e| io(path, e))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let mut names = header.split(',');
    if names.next() != Some("epoch") {
        return Err(TrainError::Io {
            path: path.to_path_buf(),
            message: format!("line 1: expected a header starting with `epoch`, found `{header}`"),
        });
    }
    let columns: Arc<[String]> = names.map(str::to_string).collect();
    lines
        .enumerate()
        .map(|(i, line)| {
            let fields: Vec<&str> = line.split(',').collect();
            parse_row(&columns, &fields).ok_or_else(|| malformed(path, i + 2, line))
        })
        .collect()
}

fn malformed(path: &Path, line_number: usize, line: &str) -> TrainError {
    TrainError::Io {
        path: path.to_path_buf(),
        message: format!("line {line_number}: malformed row `{line}`"),
    }
}

/// A row from its fields (`epoch`, then one per column; empty = `None`).
fn parse_row(columns: &Arc<[String]>, fields: &[&str]) -> Option<Row> {
    if fields.len() != columns.len() + 1 {
        return None;
    }
    let values = fields[1..]
        .iter()
        .map(|f| {
            if f.is_empty() {
                Ok(None)
            } else {
                f.parse().map(Some)
            }
        })
        .collect::<Result<Vec<Option<f64>>, _>>()
        .ok()?;
    Some(Row {
        epoch: fields[0].parse().ok()?,
        columns: columns.clone(),
        values,
    })
}

/// Write an evaluation under changed settings (`cargo xtask eval RUN --set …`) to its own file
/// in the run folder, `eval-{overrides}.csv` (`key=value` pairs joined by `,`, characters
/// outside `[A-Za-z0-9._=,+-]` as `-`), atomically: the header and the one row in `eval.csv`'s
/// format. Never touches `eval.csv`. Returns the path.
pub fn write_eval_under(
    run_dir: &Path,
    overrides: &[(String, String)],
    row: &Row,
) -> Result<PathBuf, TrainError> {
    let name: String = overrides
        .iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join(",")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=,+-".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect();
    let path = run_dir.join(format!("eval-{name}.csv"));
    let mut text = String::from("epoch");
    for c in row.columns.iter() {
        text.push(',');
        text.push_str(c);
    }
    text.push('\n');
    text.push_str(&row.fields().join(","));
    text.push('\n');
    write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// A run's trained policy evaluated with one configuration key set to other values
/// (`deployed-{label}.csv`, written by [`write_deployed`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Deployed {
    /// The short name of the key (the file is `deployed-{label}.csv`).
    pub label: String,
    /// The dotted configuration key (the file's first column header).
    pub key: String,
    /// Each value as written in the sweep file, and the evaluation's row.
    pub rows: Vec<(String, Row)>,
}

/// Write `deployed-{label}.csv` of a run folder, atomically. Header `{key},epoch,<columns>`;
/// one row per value (values must not contain a comma; `label` is one path component).
pub fn write_deployed(run_dir: &Path, d: &Deployed) -> Result<(), TrainError> {
    let path = RunDir::new(run_dir).deployed_path(&d.label);
    let bad = |message: String| TrainError::Io {
        path: path.clone(),
        message,
    };
    let Some((_, first)) = d.rows.first() else {
        return Err(bad("no evaluation to write".into()));
    };
    if d.key.contains(',') || d.label.contains(['/', '\\', ',']) || d.label.is_empty() {
        return Err(bad(format!(
            "key `{}` or label `{}` cannot name the file",
            d.key, d.label
        )));
    }
    let mut text = format!("{},epoch", d.key);
    for c in first.columns.iter() {
        text.push(',');
        text.push_str(c);
    }
    text.push('\n');
    for (value, row) in &d.rows {
        if value.contains(',') || row.columns != first.columns {
            return Err(bad(format!(
                "value `{value}`: a comma, or columns unlike the first row's"
            )));
        }
        text.push_str(value);
        for f in row.fields() {
            text.push(',');
            text.push_str(&f);
        }
        text.push('\n');
    }
    write_atomic(&path, text.as_bytes())
}

/// Every `deployed-{label}.csv` of a run folder, by label.
pub fn read_deployed(run_dir: &Path) -> Result<Vec<Deployed>, TrainError> {
    let mut labels: Vec<String> = fs::read_dir(run_dir)
        .map_err(|e| io(run_dir, e))?
        .flatten()
        .filter_map(|e| {
            let name = e.file_name().to_string_lossy().into_owned();
            let label = name.strip_prefix("deployed-")?.strip_suffix(".csv")?;
            Some(label.to_string())
        })
        .collect();
    labels.sort();
    labels
        .into_iter()
        .map(|label| read_one_deployed(run_dir, label))
        .collect()
}

fn read_one_deployed(run_dir: &Path, label: String) -> Result<Deployed, TrainError> {
    let path = RunDir::new(run_dir).deployed_path(&label);
    let text = fs::read_to_string(&path).map_err(|e| io(&path, e))?;
    let mut lines = text.lines();
    let header = lines.next().unwrap_or_default();
    let mut names = header.split(',');
    let key = names.next().unwrap_or_default().to_string();
    if key.is_empty() || names.next() != Some("epoch") {
        return Err(TrainError::Io {
            path: path.clone(),
            message: format!("line 1: expected a header `<key>,epoch,…`, found `{header}`"),
        });
    }
    let columns: Arc<[String]> = names.map(str::to_string).collect();
    let rows = lines
        .enumerate()
        .map(|(i, line)| {
            let fields: Vec<&str> = line.split(',').collect();
            let row = fields.split_first().and_then(|(value, rest)| {
                parse_row(&columns, rest).map(|row| (value.to_string(), row))
            });
            row.ok_or_else(|| malformed(&path, i + 2, line))
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Deployed { label, key, rows })
}

fn parse_csv<T>(
    path: &Path,
    n: usize,
    f: impl Fn(&[&str]) -> Option<T>,
) -> Result<Vec<T>, TrainError> {
    let text = fs::read_to_string(path).map_err(|e| io(path, e))?;
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        let row = if fields.len() == n { f(&fields) } else { None };
        rows.push(row.ok_or_else(|| TrainError::Io {
            path: path.to_path_buf(),
            message: format!("line {}: malformed row `{line}`", i + 1),
        })?);
    }
    Ok(rows)
}

/// Read `metrics.csv` of a run folder.
pub fn read_metrics(run_dir: &Path) -> Result<Vec<Row>, TrainError> {
    read_rows(&RunDir::new(run_dir).metrics_path())
}

/// Read `eval.csv` of a run folder.
pub fn read_eval(run_dir: &Path) -> Result<Vec<Row>, TrainError> {
    read_rows(&RunDir::new(run_dir).eval_path())
}

/// Totals of a run folder's `timing.csv`: `(wall seconds, training seconds, training steps)`,
/// where training seconds are `wall_s − eval_s` and steps `steps_per_s ×` training seconds.
pub fn read_timing_totals(run_dir: &Path) -> Result<(f64, f64, f64), TrainError> {
    let rows = parse_csv(&RunDir::new(run_dir).timing_path(), 4, |f| {
        let wall: f64 = f[1].parse().ok()?;
        let sps: f64 = f[2].parse().ok()?;
        let eval: f64 = f[3].parse().ok()?;
        Some((wall, (wall - eval).max(0.0), sps))
    })?;
    Ok(rows
        .iter()
        .fold((0.0, 0.0, 0.0), |(w, t, n), &(wall, train, sps)| {
            (w + wall, t + train, n + sps * train)
        }))
}

/// The episode records of a run folder's `episodes/`, as `(name, record)` sorted by name.
pub fn load_episodes(run_dir: &Path) -> Result<Vec<(String, EpisodeRecord)>, TrainError> {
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
        ];
        write_atomic(&dir.checkpoint_path(), b"state").expect("w");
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

    #[test]
    fn csv_prefix_must_be_header_and_whole_increasing_rows() {
        let h = "epoch,a,b";
        let check = |text: &str, below: usize, want: bool| {
            assert_eq!(
                valid_csv_prefix(text.as_bytes(), h, below),
                want,
                "{text:?}"
            );
        };
        check("epoch,a,b\n", 0, true);
        check("epoch,a,b\n0,1,2\n1,1,2\n", 2, true);
        check("epoch,a,b\n0,1,2\n1,1,2\n", 1, false); // epoch 1 not below 1
        check("epoch,a,b\n0,1,2\n1,1", 5, false); // torn line
        check("epoch,a,b\n0,1,2\n1,1\n", 5, false); // short row
        check("epoch,a,b\n1,1,2\n1,1,2\n", 5, false); // not increasing
        check("epoch,a\n0,1\n", 5, false); // other header
        check("epoch,a,b\nx,1,2\n", 5, false); // no epoch
    }

    #[test]
    fn resume_cuts_to_the_length_or_falls_back_to_valid_rows() {
        let tmp = tempfile::tempdir().expect("tmp");
        let dir = RunDir::new(tmp.path());
        let p = tmp.path().join("m.csv");
        let good = "epoch,a,b\n0,1,2\n1,3,4\n";
        let junk = "2,9,9\n1,5\n0,7,";
        fs::write(&p, format!("{good}{junk}")).expect("w");
        let mut f = dir
            .open_csv(&p, "epoch,a,b", Some((good.len() as u64, 2)))
            .expect("open");
        assert_eq!(fs::read_to_string(&p).expect("r"), good);
        assert_eq!(f.len(), good.len() as u64);
        f.row(&["2".into(), "5".into(), "6".into()]).expect("row");
        f.sync().expect("sync");
        assert_eq!(f.len(), fs::metadata(&p).expect("m").len());
        // the file is shorter than recorded: keep the valid rows below the epoch
        fs::write(&p, "epoch,a,b\n0,1,2\n0,1,2\n1,5\n1,3,4\n3,1,1\n2,2").expect("w");
        dir.open_csv(&p, "epoch,a,b", Some((1000, 3)))
            .expect("open");
        assert_eq!(
            fs::read_to_string(&p).expect("r"),
            "epoch,a,b\n0,1,2\n1,3,4\n"
        );
        // a fresh run writes the header only
        dir.open_csv(&p, "epoch,a,b", None).expect("open");
        assert_eq!(fs::read_to_string(&p).expect("r"), "epoch,a,b\n");
    }
}
