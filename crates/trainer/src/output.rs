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
//! ```
//!
//! Whole files are written atomically (temporary file, fsync, rename); CSV files are appended
//! row by row and, on resume, cut back to the rows before the checkpoint's epoch.

use std::fs::{self, File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use drone_env::EpisodeRecord;

use crate::TrainError;
use crate::recorder::{Recorder, RecorderError};

/// Header of `metrics.csv`.
pub const METRICS_HEADER: &str =
    "epoch,reward,support_rate,qos,mean_rate_gbps,td_loss,epsilon,grad_norm";
/// Header of `eval.csv`.
pub const EVAL_HEADER: &str = "epoch,support_rate,qos,reward,post_failure_support";
/// Header of `timing.csv`.
pub const TIMING_HEADER: &str = "epoch,wall_s,steps_per_s";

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
    /// Hash of the resolved configuration.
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

/// Write `bytes` to `path` atomically: temporary file in the same folder, fsync, rename,
/// fsync of the folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), TrainError> {
    let dir = path.parent().unwrap_or(Path::new("."));
    fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp"));
    {
        let mut f = File::create(&tmp).map_err(|e| io(&tmp, e))?;
        f.write_all(bytes).map_err(|e| io(&tmp, e))?;
        f.sync_all().map_err(|e| io(&tmp, e))?;
    }
    fs::rename(&tmp, path).map_err(|e| io(path, e))?;
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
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

    /// Whether the folder exists and holds anything.
    pub fn is_nonempty(&self) -> bool {
        fs::read_dir(&self.root)
            .map(|mut d| d.next().is_some())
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
        write_atomic(&self.summary_path(), json.as_bytes())
    }

    /// Write the checkpoint file.
    pub fn write_checkpoint(&self, bytes: &[u8]) -> Result<(), TrainError> {
        write_atomic(&self.checkpoint_path(), bytes)
    }

    /// Write an episode record as `episodes/{name}.json`.
    pub fn write_episode(&self, name: &str, record: &EpisodeRecord) -> Result<(), TrainError> {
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

    /// Open a CSV file for appending: create it with `header`, or keep the rows of an
    /// existing file whose first field (the epoch) is below `keep_below` and append after them.
    pub fn open_csv(
        &self,
        path: &Path,
        header: &str,
        keep_below: usize,
    ) -> Result<CsvFile, TrainError> {
        let mut text = format!("{header}\n");
        if let Some(old) = self.read_optional(path)? {
            let old = String::from_utf8_lossy(&old);
            for line in old.lines().skip(1) {
                let epoch = line.split(',').next().and_then(|f| f.parse::<usize>().ok());
                if epoch.is_some_and(|e| e < keep_below) {
                    text.push_str(line);
                    text.push('\n');
                }
            }
        }
        write_atomic(path, text.as_bytes())?;
        let f = OpenOptions::new()
            .append(true)
            .open(path)
            .map_err(|e| io(path, e))?;
        Ok(CsvFile {
            path: path.to_path_buf(),
            w: BufWriter::new(f),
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

/// An append-only CSV file.
#[derive(Debug)]
pub struct CsvFile {
    path: PathBuf,
    w: BufWriter<File>,
}

impl CsvFile {
    /// Append one row (fields already formatted).
    pub fn row(&mut self, fields: &[String]) -> Result<(), TrainError> {
        let line = fields.join(",");
        writeln!(self.w, "{line}").map_err(|e| io(&self.path, e))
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
        _record: &EpisodeRecord,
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

/// Rows of `metrics.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct MetricsRow {
    /// Epoch.
    pub epoch: usize,
    /// Cumulative reward of the episode.
    pub reward: f64,
    /// Mean support rate.
    pub support_rate: f64,
    /// Mean QoS.
    pub qos: f64,
    /// Mean rate of served users, Gbit/s.
    pub mean_rate_gbps: f64,
    /// Mean TD loss over the epoch's gradient steps (NaN when none).
    pub td_loss: f64,
    /// ε of the epoch.
    pub epsilon: f64,
    /// Mean gradient norm before clipping (NaN when none).
    pub grad_norm: f64,
}

/// Rows of `eval.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalRow {
    /// Epoch after which the evaluation ran.
    pub epoch: usize,
    /// Mean support rate.
    pub support_rate: f64,
    /// Mean QoS.
    pub qos: f64,
    /// Mean cumulative reward.
    pub reward: f64,
    /// Mean post-failure support over the episodes in which a drone failed (`None`: none did).
    pub post_failure_support: Option<f64>,
}

impl MetricsRow {
    /// The CSV fields.
    pub fn fields(&self) -> Vec<String> {
        vec![
            self.epoch.to_string(),
            fmt_f64(self.reward),
            fmt_f64(self.support_rate),
            fmt_f64(self.qos),
            fmt_f64(self.mean_rate_gbps),
            fmt_f64(self.td_loss),
            fmt_f64(self.epsilon),
            fmt_f64(self.grad_norm),
        ]
    }
}

impl EvalRow {
    /// The CSV fields (an empty post-failure field when no drone failed).
    pub fn fields(&self) -> Vec<String> {
        vec![
            self.epoch.to_string(),
            fmt_f64(self.support_rate),
            fmt_f64(self.qos),
            fmt_f64(self.reward),
            self.post_failure_support.map(fmt_f64).unwrap_or_default(),
        ]
    }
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
pub fn read_metrics(run_dir: &Path) -> Result<Vec<MetricsRow>, TrainError> {
    parse_csv(&RunDir::new(run_dir).metrics_path(), 8, |f| {
        Some(MetricsRow {
            epoch: f[0].parse().ok()?,
            reward: f[1].parse().ok()?,
            support_rate: f[2].parse().ok()?,
            qos: f[3].parse().ok()?,
            mean_rate_gbps: f[4].parse().ok()?,
            td_loss: f[5].parse().ok()?,
            epsilon: f[6].parse().ok()?,
            grad_norm: f[7].parse().ok()?,
        })
    })
}

/// Read `eval.csv` of a run folder.
pub fn read_eval(run_dir: &Path) -> Result<Vec<EvalRow>, TrainError> {
    parse_csv(&RunDir::new(run_dir).eval_path(), 5, |f| {
        Some(EvalRow {
            epoch: f[0].parse().ok()?,
            support_rate: f[1].parse().ok()?,
            qos: f[2].parse().ok()?,
            reward: f[3].parse().ok()?,
            post_failure_support: if f[4].is_empty() {
                None
            } else {
                Some(f[4].parse().ok()?)
            },
        })
    })
}

/// The episode records of a run folder's `episodes/`, as `(name, record)` sorted by name.
pub fn load_episodes(run_dir: &Path) -> Result<Vec<(String, EpisodeRecord)>, TrainError> {
    RunDir::new(run_dir).read_episodes()
}
