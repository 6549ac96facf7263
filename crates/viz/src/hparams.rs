//! TensorBoard's HParams plugin records: the sessions of a study and the experiment that
//! declares their hyperparameters and metrics, so TensorBoard's HParams table and
//! parallel-coordinates view list the runs of a sweep.
//!
//! `tensorboard-rs`'s `add_hparams` is `unimplemented!()`; its `tensorboard-proto` crate does
//! carry the plugin's messages (`plugin_hparams.proto`, `api.proto`, field numbers equal to
//! TensorBoard's `tensorboard/plugins/hparams/{plugin_data,api}.proto`), so the records are
//! built from those types here and written like every other event. The layout the plugin
//! expects (its `metadata.py` and `backend_context.py`):
//!
//! - each record is a `Summary.Value` with tag [`SESSION_START_INFO_TAG`],
//!   [`SESSION_END_INFO_TAG`] or [`EXPERIMENT_TAG`], `metadata.plugin_data.plugin_name =
//!   "hparams"`, `content` = a serialized `HParamsPluginData` (version 0), and an empty
//!   `DT_FLOAT` tensor as value (as TensorBoard's own `hparams.summary` writes);
//! - a **session** is a TensorBoard run (a folder of event files) holding a session-start
//!   record; its metrics are ordinary scalar tags of that run (the plugin shows the value at
//!   the latest step);
//! - the **experiment** (hyperparameters with their discrete domains, the metric tags) is one
//!   record anywhere in the folder TensorBoard opens; without one, TensorBoard derives it from
//!   the sessions (every scalar tag then becomes a metric column).
//!
//! TensorBoard keeps the plugin content of the **first** event of a (run, tag): a session's
//! start and end records are therefore written once ([`TensorBoardRecorder::add_session_start`]
//! does nothing when a resumed run's copied events already hold it).

use crate::{TensorBoardRecorder, VizError};
use protobuf::well_known_types::{ListValue, Value};
use protobuf::{Message, RepeatedField};
use std::path::{Path, PathBuf};
use tensorboard_proto::api::{DataType, Experiment, HParamInfo, MetricInfo, MetricName, Status};
use tensorboard_proto::plugin_hparams::{HParamsPluginData, SessionEndInfo, SessionStartInfo};
use tensorboard_proto::summary::{
    Summary, Summary_Value, SummaryMetadata, SummaryMetadata_PluginData,
};
use tensorboard_proto::tensor::TensorProto;
use tensorboard_proto::tensor_shape::{TensorShapeProto, TensorShapeProto_Dim};

/// Tag of the experiment record (TensorBoard's `metadata.EXPERIMENT_TAG`).
pub const EXPERIMENT_TAG: &str = "_hparams_/experiment";
/// Tag of a session's start record (`metadata.SESSION_START_INFO_TAG`).
pub const SESSION_START_INFO_TAG: &str = "_hparams_/session_start_info";
/// Tag of a session's end record (`metadata.SESSION_END_INFO_TAG`).
pub const SESSION_END_INFO_TAG: &str = "_hparams_/session_end_info";
/// The plugin's name in `SummaryMetadata.plugin_data`.
const PLUGIN_NAME: &str = "hparams";
/// The plugin-data schema version TensorBoard reads (`metadata.PLUGIN_DATA_VERSION`).
const PLUGIN_DATA_VERSION: i32 = 0;

/// A hyperparameter's value (the plugin's `google.protobuf.Value`: a number, a boolean or a
/// string).
#[derive(Debug, Clone, PartialEq)]
pub enum HParamValue {
    /// A number (an `f64`; TensorBoard's type `DATA_TYPE_FLOAT64`).
    Number(f64),
    /// A boolean (`DATA_TYPE_BOOL`).
    Bool(bool),
    /// A string (`DATA_TYPE_STRING`).
    Text(String),
}

impl HParamValue {
    fn to_proto(&self) -> Value {
        let mut v = Value::new();
        match self {
            HParamValue::Number(x) => v.set_number_value(*x),
            HParamValue::Bool(b) => v.set_bool_value(*b),
            HParamValue::Text(s) => v.set_string_value(s.clone()),
        }
        v
    }

    fn data_type(&self) -> DataType {
        match self {
            HParamValue::Number(_) => DataType::DATA_TYPE_FLOAT64,
            HParamValue::Bool(_) => DataType::DATA_TYPE_BOOL,
            HParamValue::Text(_) => DataType::DATA_TYPE_STRING,
        }
    }
}

/// A session's hyperparameters, by name, in the order they are listed.
pub type HParams = Vec<(String, HParamValue)>;

/// A metric of the experiment: a scalar tag every session logs.
#[derive(Debug, Clone, PartialEq)]
pub struct HParamsMetric {
    /// The scalar tag (e.g. `eval/support_rate`), in the session's own run.
    pub tag: String,
    /// The column title TensorBoard shows.
    pub display_name: String,
}

/// How a session ended (the plugin's `Status`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SessionStatus {
    /// Finished.
    Success,
    /// Failed.
    Failure,
}

/// The experiment of a study: every hyperparameter with its values (a discrete domain), and
/// the metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct HParamsExperiment {
    /// The experiment's name (e.g. the sweep's).
    pub name: String,
    /// A description shown by TensorBoard.
    pub description: String,
    /// Each hyperparameter with its distinct values, in order of first appearance.
    pub hparams: Vec<(String, Vec<HParamValue>)>,
    /// The metrics.
    pub metrics: Vec<HParamsMetric>,
}

impl HParamsExperiment {
    /// The experiment whose domains are exactly the values the `sessions` take: names and
    /// values in order of first appearance. A hyperparameter with values of two types (a
    /// number and a string) is refused: its domain has one type.
    pub fn from_sessions<'a>(
        name: &str,
        description: &str,
        sessions: impl IntoIterator<Item = &'a HParams>,
        metrics: Vec<HParamsMetric>,
    ) -> Result<Self, VizError> {
        let mut hparams: Vec<(String, Vec<HParamValue>)> = Vec::new();
        for session in sessions {
            for (key, value) in session {
                let i = match hparams.iter().position(|(k, _)| k == key) {
                    Some(i) => i,
                    None => {
                        hparams.push((key.clone(), Vec::new()));
                        hparams.len() - 1
                    }
                };
                let values = &mut hparams[i].1;
                if let Some(first) = values.first()
                    && first.data_type() != value.data_type()
                {
                    return Err(VizError::InvalidInput(format!(
                        "hyperparameter `{key}` has values of two types: {first:?} and {value:?}"
                    )));
                }
                if !values.contains(value) {
                    values.push(value.clone());
                }
            }
        }
        Ok(HParamsExperiment {
            name: name.to_string(),
            description: description.to_string(),
            hparams,
            metrics,
        })
    }

    fn to_proto(&self) -> Experiment {
        let mut e = Experiment::new();
        e.set_name(self.name.clone());
        e.set_description(self.description.clone());
        e.set_time_created_secs(crate::tensorboard::wall_time());
        for (name, values) in &self.hparams {
            let mut info = HParamInfo::new();
            info.set_name(name.clone());
            if let Some(first) = values.first() {
                info.set_field_type(first.data_type());
            }
            let mut domain = ListValue::new();
            domain.set_values(values.iter().map(HParamValue::to_proto).collect());
            info.set_domain_discrete(domain);
            e.mut_hparam_infos().push(info);
        }
        for m in &self.metrics {
            let mut metric_name = MetricName::new();
            metric_name.set_tag(m.tag.clone());
            let mut info = MetricInfo::new();
            info.set_name(metric_name);
            info.set_display_name(m.display_name.clone());
            e.mut_metric_infos().push(info);
        }
        e
    }
}

impl TensorBoardRecorder {
    /// Write the session-start record at step 0: this event file's run becomes a session with
    /// `hparams` in TensorBoard's HParams table. Nothing is written when the run's events
    /// already hold one (a resumed run's events copied by [`TensorBoardRecorder::open_run`]),
    /// since TensorBoard reads only the first.
    pub fn add_session_start(&mut self, hparams: &HParams) -> Result<(), VizError> {
        if self.holds(SESSION_START_INFO_TAG, 0) {
            return Ok(());
        }
        let mut info = SessionStartInfo::new();
        for (k, v) in hparams {
            info.mut_hparams().insert(k.clone(), v.to_proto());
        }
        info.set_start_time_secs(crate::tensorboard::wall_time());
        let mut data = HParamsPluginData::new();
        data.set_session_start_info(info);
        self.add_hparams_record(SESSION_START_INFO_TAG, 0, &data)
    }

    /// Write the session-end record (`status`, the wall time) at `step`.
    pub fn add_session_end(&mut self, status: SessionStatus, step: usize) -> Result<(), VizError> {
        let mut info = SessionEndInfo::new();
        info.set_status(match status {
            SessionStatus::Success => Status::STATUS_SUCCESS,
            SessionStatus::Failure => Status::STATUS_FAILURE,
        });
        info.set_end_time_secs(crate::tensorboard::wall_time());
        let mut data = HParamsPluginData::new();
        data.set_session_end_info(info);
        self.add_hparams_record(SESSION_END_INFO_TAG, step, &data)
    }

    /// One `Summary.Value` of the hparams plugin (see the module docs) at `step`.
    fn add_hparams_record(
        &mut self,
        tag: &str,
        step: usize,
        data: &HParamsPluginData,
    ) -> Result<(), VizError> {
        let mut data = data.clone();
        data.set_version(PLUGIN_DATA_VERSION);
        let content = data
            .write_to_bytes()
            .map_err(|e| VizError::TensorBoard(format!("encode {tag}: {e}")))?;
        let mut plugin = SummaryMetadata_PluginData::new();
        plugin.set_plugin_name(PLUGIN_NAME.to_string());
        plugin.set_content(content);
        let mut meta = SummaryMetadata::new();
        meta.set_plugin_data(plugin);
        let mut value = Summary_Value::new();
        value.set_tag(tag.to_string());
        value.set_metadata(meta);
        value.set_tensor(empty_float_tensor());
        let mut summary = Summary::new();
        summary.set_value(RepeatedField::from_vec(vec![value]));
        self.write_summary(summary, step)
    }
}

/// TensorBoard's `metadata.NULL_TENSOR`: a `DT_FLOAT` tensor of shape `[0]`.
fn empty_float_tensor() -> TensorProto {
    let mut dim = TensorShapeProto_Dim::new();
    dim.set_size(0);
    let mut shape = TensorShapeProto::new();
    shape.mut_dim().push(dim);
    let mut t = TensorProto::new();
    t.set_dtype(tensorboard_proto::types::DataType::DT_FLOAT);
    t.set_tensor_shape(shape);
    t
}

/// Write `experiment` as the one event file in `dir` (created if needed), replacing the
/// event files already there (an earlier invocation's experiment), and `fsync` it. Returns
/// the event file. Open TensorBoard on `dir` (or a folder inside which the sessions lie):
/// the sessions found below it are the experiment's rows.
pub fn write_hparams_experiment(
    dir: &Path,
    experiment: &HParamsExperiment,
) -> Result<PathBuf, VizError> {
    let mut rec = TensorBoardRecorder::open_run(dir, 0)?;
    let mut data = HParamsPluginData::new();
    data.set_experiment(experiment.to_proto());
    rec.add_hparams_record(EXPERIMENT_TAG, 0, &data)?;
    rec.sync()?;
    Ok(rec.event_file().to_path_buf())
}
