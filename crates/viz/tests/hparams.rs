//! The HParams plugin's records as TensorBoard's `metadata.py` expects them (decoded here with
//! `tensorboard-proto`'s types; `crates/sweep/tests/hparams.rs` reads a whole sweep back with
//! TensorBoard's own Python plugin), one session start across resumes, and the experiment's
//! domains.

mod support;

use protobuf::Message;
use std::path::Path;
use support::read_events;
use tensorboard_proto::api::{DataType, Status};
use tensorboard_proto::plugin_hparams::{HParamsPluginData, HParamsPluginData_oneof_data};
use tensorboard_proto::summary::Summary_Value;
use viz::hparams::{EXPERIMENT_TAG, SESSION_END_INFO_TAG, SESSION_START_INFO_TAG};
use viz::{
    HParamValue, HParams, HParamsExperiment, HParamsMetric, SessionStatus, TensorBoardRecorder,
    VizError,
};

/// Every (step, summary value) of `dir`'s single event file with tag `tag`.
fn values_tagged(dir: &Path, tag: &str) -> Vec<(i64, Summary_Value)> {
    let files: Vec<_> = std::fs::read_dir(dir)
        .expect("ls")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.to_string_lossy().contains(".tfevents."))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    read_events(&files[0])
        .into_iter()
        .flat_map(|ev| {
            let step = ev.get_step();
            ev.get_summary()
                .get_value()
                .iter()
                .filter(|v| v.get_tag() == tag)
                .map(|v| (step, v.clone()))
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The plugin data of a value, checked as TensorBoard's `metadata.py` parses it: plugin name
/// `hparams`, version 0, and (as `hparams.summary` writes) an empty `DT_FLOAT` tensor.
fn plugin_data(v: &Summary_Value) -> HParamsPluginData {
    let plugin = v.get_metadata().get_plugin_data();
    assert_eq!(plugin.get_plugin_name(), "hparams");
    let t = v.get_tensor();
    assert_eq!(t.get_dtype(), tensorboard_proto::types::DataType::DT_FLOAT);
    let dims: Vec<i64> = t
        .get_tensor_shape()
        .get_dim()
        .iter()
        .map(|d| d.get_size())
        .collect();
    assert_eq!(dims, [0]);
    let data = HParamsPluginData::parse_from_bytes(plugin.get_content()).expect("decodes");
    assert_eq!(data.get_version(), 0);
    data
}

fn session(lr: f64, seed: &str) -> HParams {
    vec![
        ("policy".into(), HParamValue::Text("quantum".into())),
        ("seed".into(), HParamValue::Text(seed.into())),
        ("lr".into(), HParamValue::Number(lr)),
        ("noisy".into(), HParamValue::Bool(lr > 0.01)),
    ]
}

/// The `hparams` map of the session-start records in `dir`.
fn start_hparams(dir: &Path) -> Vec<(i64, Vec<(String, String)>)> {
    values_tagged(dir, SESSION_START_INFO_TAG)
        .iter()
        .map(|(step, v)| {
            let Some(HParamsPluginData_oneof_data::session_start_info(info)) = plugin_data(v).data
            else {
                panic!("not a session start");
            };
            let mut kv: Vec<(String, String)> = info
                .get_hparams()
                .iter()
                .map(|(k, v)| (k.clone(), format!("{:?}", v.kind)))
                .collect();
            kv.sort();
            (*step, kv)
        })
        .collect()
}

#[test]
fn a_session_start_is_written_once_across_resumes_and_anew_on_a_restart() {
    let dir = tempfile::tempdir().expect("tmp");
    let tb = dir.path().join("tb");
    let mut a = TensorBoardRecorder::new(&tb).expect("a");
    a.add_session_start(&session(0.003, "0")).expect("start");
    for s in 0..6 {
        a.add_scalar("eval/x", s, s as f64).expect("scalar");
    }
    drop(a);
    let first = start_hparams(&tb);
    assert_eq!(first.len(), 1);
    assert_eq!(first[0].0, 0);
    let keys: Vec<&str> = first[0].1.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(keys, ["lr", "noisy", "policy", "seed"]);
    assert!(first[0].1[0].1.contains("number_value(0.003)"), "{first:?}");
    assert!(first[0].1[1].1.contains("bool_value(false)"), "{first:?}");
    assert!(first[0].1[3].1.contains("string_value(\"0\")"), "{first:?}");

    // resumed at 4: the copied start is kept, a second one is not written (TensorBoard would
    // read only the first)
    let mut b = TensorBoardRecorder::open_run(&tb, 4).expect("resume");
    b.add_session_start(&session(0.1, "9"))
        .expect("start again");
    b.add_session_end(SessionStatus::Success, 6).expect("end");
    drop(b);
    assert_eq!(start_hparams(&tb), first);
    let ends = values_tagged(&tb, SESSION_END_INFO_TAG);
    assert_eq!(ends.len(), 1);
    assert_eq!(ends[0].0, 6);
    let Some(HParamsPluginData_oneof_data::session_end_info(end)) = plugin_data(&ends[0].1).data
    else {
        panic!("not a session end");
    };
    assert_eq!(end.get_status(), Status::STATUS_SUCCESS);
    assert!(end.get_end_time_secs() > 0.0);

    // restarted from 0: the earlier session is gone, the new one is written
    let mut c = TensorBoardRecorder::open_run(&tb, 0).expect("restart");
    c.add_session_start(&session(0.1, "9")).expect("start anew");
    drop(c);
    let anew = start_hparams(&tb);
    assert_eq!(anew.len(), 1);
    assert!(anew[0].1[0].1.contains("number_value(0.1)"), "{anew:?}");
    assert!(values_tagged(&tb, SESSION_END_INFO_TAG).is_empty());
}

#[test]
fn the_experiment_lists_each_hyperparameters_values_in_first_appearance_order() {
    let sessions = [
        session(0.1, "1"),
        session(0.003, "0"),
        session(0.1, "0"),
        vec![("policy".into(), HParamValue::Text("greedy".into()))],
    ];
    let metrics = vec![HParamsMetric {
        tag: "eval/support_rate".into(),
        display_name: "final support rate".into(),
    }];
    let exp = HParamsExperiment::from_sessions("study", "a test", &sessions, metrics.clone())
        .expect("experiment");
    let text = |s: &str| HParamValue::Text(s.into());
    assert_eq!(
        exp.hparams,
        vec![
            ("policy".to_string(), vec![text("quantum"), text("greedy")]),
            ("seed".to_string(), vec![text("1"), text("0")]),
            (
                "lr".to_string(),
                vec![HParamValue::Number(0.1), HParamValue::Number(0.003)]
            ),
            (
                "noisy".to_string(),
                vec![HParamValue::Bool(true), HParamValue::Bool(false)]
            ),
        ]
    );

    let dir = tempfile::tempdir().expect("tmp");
    let path = viz::write_hparams_experiment(dir.path(), &exp).expect("write");
    // written again (a sweep invoked twice): still one event file, the new one
    let path2 = viz::write_hparams_experiment(dir.path(), &exp).expect("rewrite");
    assert!(!path.exists() && path2.exists());
    let records = values_tagged(dir.path(), EXPERIMENT_TAG);
    assert_eq!(records.len(), 1);
    let Some(HParamsPluginData_oneof_data::experiment(e)) = plugin_data(&records[0].1).data else {
        panic!("not an experiment");
    };
    assert_eq!(e.get_name(), "study");
    let infos: Vec<(String, DataType, usize)> = e
        .get_hparam_infos()
        .iter()
        .map(|h| {
            let n = h.get_domain_discrete().get_values().len();
            (h.get_name().to_string(), h.get_field_type(), n)
        })
        .collect();
    assert_eq!(
        infos,
        [
            ("policy".to_string(), DataType::DATA_TYPE_STRING, 2),
            ("seed".to_string(), DataType::DATA_TYPE_STRING, 2),
            ("lr".to_string(), DataType::DATA_TYPE_FLOAT64, 2),
            ("noisy".to_string(), DataType::DATA_TYPE_BOOL, 2),
        ]
    );
    let m = &e.get_metric_infos()[0];
    assert_eq!(
        (
            m.get_name().get_group(),
            m.get_name().get_tag(),
            m.get_display_name()
        ),
        ("", "eval/support_rate", "final support rate")
    );
}

#[test]
fn a_hyperparameter_with_values_of_two_types_is_refused() {
    let sessions = [
        vec![("lr".to_string(), HParamValue::Number(0.1))],
        vec![("lr".to_string(), HParamValue::Text("high".into()))],
    ];
    let err =
        HParamsExperiment::from_sessions("s", "", &sessions, Vec::new()).expect_err("mixed types");
    assert!(
        matches!(&err, VizError::InvalidInput(m) if m.contains("`lr` has values of two types")),
        "{err}"
    );
}
