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
//!   run.lock           "pid N" of the process writing the folder, while it runs
//! ```
//!
//! Whole files are written atomically (temporary file, fsync, rename); CSV files are appended
//! row by row and, on resume, cut back to the byte length the checkpoint recorded.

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

/// Name of the lock file a writing process holds in its run folder.
pub const LOCK_FILE: &str = "run.lock";

/// The held lock of a run folder ([`RunDir::lock`]); dropping it removes `run.lock`.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

impl Drop for RunLock {
    fn drop(&mut self) {
        let _ = fs::remove_file(&self.path);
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
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let mut tmp = tempfile::NamedTempFile::new_in(dir).map_err(|e| io(dir, e))?;
    tmp.write_all(bytes).map_err(|e| io(tmp.path(), e))?;
    tmp.as_file().sync_all().map_err(|e| io(tmp.path(), e))?;
    tmp.persist(path).map_err(|e| io(path, e.error))?;
    sync_dir(dir)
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

    /// Whether the folder exists and holds anything besides `run.lock`.
    pub fn is_nonempty(&self) -> bool {
        fs::read_dir(&self.root)
            .map(|d| d.flatten().any(|e| e.file_name() != LOCK_FILE))
            .unwrap_or(false)
    }

    /// Take the folder's lock: create `run.lock` (which must not exist) holding this
    /// process's id. The lock is released (the file removed) when the returned guard drops.
    /// A lock held by another writer, or left by a process that died, is
    /// [`TrainError::Locked`].
    pub fn lock(&self) -> Result<RunLock, TrainError> {
        fs::create_dir_all(&self.root).map_err(|e| io(&self.root, e))?;
        let path = self.lock_path();
        match OpenOptions::new().write(true).create_new(true).open(&path) {
            Ok(mut f) => {
                let guard = RunLock { path: path.clone() };
                writeln!(f, "pid {}", std::process::id()).map_err(|e| io(&path, e))?;
                f.sync_all().map_err(|e| io(&path, e))?;
                Ok(guard)
            }
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                let holder = fs::read_to_string(&path)
                    .map(|t| t.trim().to_string())
                    .unwrap_or_default();
                Err(TrainError::Locked {
                    lock: path,
                    holder: if holder.is_empty() {
                        "unknown process".into()
                    } else {
                        holder
                    },
                })
            }
            Err(e) => Err(io(&path, e)),
        }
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
        write_atomic(&self.summary_path(), json.as_bytes())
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
        write_atomic(&self.checkpoint_path(), bytes)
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
    let parse = |line: &str| -> Option<Row> {
        let fields: Vec<&str> = line.split(',').collect();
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
    };
    lines
        .enumerate()
        .map(|(i, line)| {
            parse(line).ok_or_else(|| TrainError::Io {
                path: path.to_path_buf(),
                message: format!("line {}: malformed row `{line}`", i + 2),
            })
        })
        .collect()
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
