//! `viz`: everything a person looks at — TensorBoard event files, PNG figures and
//! self-contained HTML replay pages — drawn from [`drone_env::EpisodeRecord`]s and plain
//! per-epoch numbers.
//!
//! What it is **not**: it runs no simulation and no training, and it knows nothing about
//! quantum circuits or policies. Its inputs are the episode-record contract
//! (`drone_env::record`), the decision records beside them ([`trainer::DecisionRecord`]: plain
//! numbers a run wrote, never a network to run) and plain data ([`PolicyCurves`], [`ReferenceLevel`],
//! [`IntervalPanel`], [`ProfilePanel`], [`LevelPanel`]); its one
//! hook into training is the [`trainer::Recorder`] trait, implemented by
//! [`TensorBoardRecorder`]. Only `viz` knows the TensorBoard, PNG and HTML formats.
//!
//! Invariants it owns:
//! - **Deterministic pictures**: the same record and arguments give bit-identical pixels
//!   (the font is embedded — `assets/DejaVuSans.ttf` — so no system font is consulted).
//! - **No panic reaches the caller** from `tensorboard-rs`: its panicking stubs are never
//!   called, its encoders run under `catch_unwind`, and file I/O is done here with typed
//!   errors (see [`tensorboard`]).
//! - **Atomic files**: every PNG, HTML and config file is written to a temporary file in the
//!   target folder and renamed into place, so an interrupted run leaves nothing half-written.
//! - TensorBoard images are **square** (tensorboard-rs swaps width and height in the image
//!   header).
//!
//! Entry points (what `xtask` calls):
//! - [`TensorBoardRecorder::new`] + the [`trainer::Recorder`] methods; [`write_config`];
//!   the HParams plugin's records ([`hparams`]: [`TensorBoardRecorder::add_session_start`],
//!   [`write_hparams_experiment`]);
//! - [`render_snapshot`] (one scene as an [`RgbImage`]), [`trajectories_png`] (figure 6);
//! - [`curves_png`] (figure 5, one scenario, many policies × seeds);
//! - [`intervals_png`] (interval estimates: point estimate and confidence interval per row)
//!   and [`profiles_png`] (performance profiles), the study summaries ([`studies`]);
//! - [`levels_png`] (a metric against a swept level, e.g. final support rate against the
//!   depolarizing probability: one line per series, mean ± sd bars; [`levels`]);
//! - [`replay_page`] / [`write_replay_page`] (one episode, or the same episode of two runs in
//!   lockstep, as an HTML page with the decision panels), [`replay_html`] / [`write_replay`]
//!   (one episode without decisions);
//! - [`decisions_png`] (each drone's action over an episode and its margin; [`decisions`]).

#![warn(missing_docs)]

pub mod curves;
pub mod decisions;
mod error;
mod font;
pub mod hparams;
pub mod image;
pub mod levels;
pub mod replay;
pub mod snapshot;
pub mod studies;
pub mod synthetic;
pub mod tensorboard;

pub use curves::{
    CurveOptions, EpochPoint, PolicyCurves, ReferenceLevel, RunCurve, curves_png, mean_std,
    moving_average,
};
pub use decisions::{decisions_image, decisions_layout, decisions_png};
pub use error::VizError;
pub use hparams::{
    HParamValue, HParams, HParamsExperiment, HParamsMetric, SessionStatus, write_hparams_experiment,
};
pub use image::RgbImage;
pub use levels::{
    LevelPanel, LevelPoint, LevelSeries, SEEDS_CAPTION, YScale, levels_image,
    levels_image_captioned, levels_layout, levels_png, levels_png_captioned,
};
pub use replay::{ReplayPane, replay_html, replay_page, write_replay, write_replay_page};
pub use snapshot::{render_snapshot, snapshot_steps, trajectories_png};
pub use studies::{
    IntervalPanel, IntervalRow, ProfileCurve, ProfilePanel, intervals_image, intervals_png,
    profiles_image, profiles_png,
};
pub use tensorboard::{KEPT_ASIDE_PREFIX, TensorBoardRecorder, write_config};
