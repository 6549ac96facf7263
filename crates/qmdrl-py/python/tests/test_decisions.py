"""qmdrl.load_decisions: a run's decision records as the run wrote them (the JSON file read by
Python's own parser, bit for bit), None for a scripted run, an error naming a broken file."""

from __future__ import annotations

import json
import struct

import pytest

import qmdrl


def bits(xs):
    return [struct.pack("<d", x) for x in xs]


def test_decisions_read_as_the_run_wrote_them(tmp_path):
    run = tmp_path / "quantum"
    qmdrl.train("smoke", "quantum", 3, run, {"train.epochs": 3, "train.eval_every": 3})
    record = qmdrl.load_decisions(run)
    assert record is not None and record["values"] == "q_values"
    on_disk = json.loads((run / "episodes" / "decisions" / "final_eval_0.json").read_text())
    assert len(record["steps"]) == 20  # smoke: T = 20
    assert record == on_disk
    for step, disk_step in zip(record["steps"], on_disk["steps"]):
        for d, e in zip(step, disk_step):
            assert bits(d["values"]) == bits(e["values"])
            assert bits(d["readout"]) == bits(e["readout"])
            assert len(d["values"]) == 5 and len(d["readout"]) == 5
            assert d["action"] == max(range(5), key=lambda a: (d["values"][a], -a))


def test_a_scripted_run_has_none_and_a_broken_file_is_an_error(tmp_path):
    run = tmp_path / "greedy"
    qmdrl.train("smoke", "greedy", 3, run, {"train.epochs": 1, "train.eval_every": 1})
    assert qmdrl.load_decisions(run) is None
    broken = run / "episodes" / "decisions" / "final_eval_0.json"
    broken.parent.mkdir(parents=True)
    broken.write_text('{"values": 3}')
    with pytest.raises(RuntimeError, match="final_eval_0.json: not a decision record"):
        qmdrl.load_decisions(run)
