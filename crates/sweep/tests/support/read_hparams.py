"""Read a sweep folder's TensorBoard HParams data back with TensorBoard's own code; print JSON.

Two ways, both TensorBoard's:
- "runs": every folder with an event file, read by the plugin event accumulator; its
  `hparams` plugin records parsed by `tensorboard.plugins.hparams.metadata`'s
  `parse_*_plugin_data`, and the latest value of each scalar tag;
- "experiment" and "groups": what the HParams dashboard's `/experiment` and `/session_groups`
  routes answer (the plugin's `get_experiment` and `list_session_groups` handlers over the
  multiplexer data provider that `tensorboard --logdir` uses).

Usage: python read_hparams.py SWEEP_FOLDER
"""

import json
import os
import sys

from tensorboard import context
from tensorboard.backend.event_processing import data_provider
from tensorboard.backend.event_processing import plugin_event_accumulator
from tensorboard.backend.event_processing import plugin_event_multiplexer
from tensorboard.plugins import base_plugin
from tensorboard.plugins.hparams import api_pb2
from tensorboard.plugins.hparams import backend_context
from tensorboard.plugins.hparams import get_experiment
from tensorboard.plugins.hparams import list_session_groups
from tensorboard.plugins.hparams import metadata
from tensorboard.util import tensor_util

ALL = {"tensors": 0, "scalars": 0}


def value(v):
    """A google.protobuf.Value as {"number": x} / {"bool": b} / {"text": s}."""
    kind = v.WhichOneof("kind")
    return {
        "number_value": lambda: {"number": v.number_value},
        "bool_value": lambda: {"bool": v.bool_value},
        "string_value": lambda: {"text": v.string_value},
    }[kind]()


def read_run(path):
    ea = plugin_event_accumulator.EventAccumulator(path, size_guidance=ALL, tensor_size_guidance=ALL)
    ea.Reload()
    content = ea.PluginTagToContent(metadata.PLUGIN_NAME)
    out = {}
    if metadata.EXPERIMENT_TAG in content:
        exp = metadata.parse_experiment_plugin_data(content[metadata.EXPERIMENT_TAG])
        out["experiment_name"] = exp.name
    if metadata.SESSION_START_INFO_TAG in content:
        start = metadata.parse_session_start_info_plugin_data(content[metadata.SESSION_START_INFO_TAG])
        out["hparams"] = {k: value(v) for k, v in start.hparams.items()}
        out["start_time_secs"] = start.start_time_secs
    if metadata.SESSION_END_INFO_TAG in content:
        end = metadata.parse_session_end_info_plugin_data(content[metadata.SESSION_END_INFO_TAG])
        out["status"] = api_pb2.Status.Name(end.status)
    out["start_records"] = len(ea.Tensors(metadata.SESSION_START_INFO_TAG)) if "hparams" in out else 0
    scalars = ea.PluginTagToContent("scalars") if "scalars" in ea.ActivePlugins() else {}
    out["metrics"] = {}
    for tag in scalars:
        events = ea.Tensors(tag)
        last = max(events, key=lambda e: e.step)
        out["metrics"][tag] = float(tensor_util.make_ndarray(last.tensor_proto).item())
    return out


def dashboard(logdir):
    mux = plugin_event_multiplexer.EventMultiplexer(tensor_size_guidance=ALL)
    mux.AddRunsFromDirectory(logdir)
    mux.Reload()
    provider = data_provider.MultiplexerDataProvider(mux, logdir)
    tb = base_plugin.TBContext(logdir=logdir, multiplexer=mux, data_provider=provider)
    backend = backend_context.Context(tb)
    ctx = context.RequestContext()
    exp = get_experiment.Handler(ctx, backend, "", api_pb2.GetExperimentRequest()).run()
    experiment = {
        "name": exp.name,
        "hparams": {
            h.name: {
                "type": api_pb2.DataType.Name(h.type),
                "domain": [value(v) for v in h.domain_discrete.values],
            }
            for h in exp.hparam_infos
        },
        "metrics": [m.name.tag for m in exp.metric_infos],
    }
    # as the dashboard asks: every status, the first page of rows
    request = api_pb2.ListSessionGroupsRequest(
        start_index=0, slice_size=10000, allowed_statuses=api_pb2.Status.values()
    )
    response = list_session_groups.Handler(ctx, backend, "", request).run()
    groups = [
        {
            "name": g.name,
            "hparams": {k: value(v) for k, v in g.hparams.items()},
            "metrics": {m.name.tag: m.value for m in g.metric_values},
            "sessions": [
                {"name": s.name, "status": api_pb2.Status.Name(s.status)} for s in g.sessions
            ],
        }
        for g in response.session_groups
    ]
    return experiment, groups


def main():
    logdir = sys.argv[1]
    runs = {}
    for root, _dirs, files in os.walk(logdir):
        if any(".tfevents." in f for f in files):
            runs[os.path.relpath(root, logdir)] = read_run(root)
    experiment, groups = dashboard(logdir)
    print(json.dumps({"runs": runs, "experiment": experiment, "groups": groups}, allow_nan=False))


main()
