"""Field logs (onboard/daemon/fieldlog.py): header, cycles, footer, flushing, and reading damaged files."""

import dataclasses
import json
import math

import numpy as np
import pytest
from daemon_rig import cycle_record

from onboard.daemon.fieldlog import FieldLogWriter, find_logs, read_log
from onboard.errors import RacerError

CYCLE_KEYS = (
    "type i n t late_s frame frame_error detections state pair theta reward nearest w_policy v w command "
    "kobuki odom timing_ms safety"
).split()


def test_round_trip_with_numpy_values_and_non_finite_numbers(tmp_path):
    writer = FieldLogWriter.create(
        tmp_path / "logs", {"track": {"label": "left", "start": "C"}}, label="left-C"
    )
    record = cycle_record()
    writer.cycle(record)
    writer.cycle(cycle_record(2, state=np.arange(12, dtype=np.float32) / 3, nearest=math.inf, pair=None))
    writer.close({"stop_reason": "finish"})
    (path,) = find_logs([tmp_path / "logs"])
    assert path.name.startswith("run-") and path.name.endswith("-left-C.jsonl")
    log = read_log(path)
    assert log.track == {"label": "left", "start": "C"}
    assert log.cycles[0] == record
    assert log.cycles[1].nearest is None and log.cycles[1].pair is None
    assert log.cycles[1].state[1] == pytest.approx(1 / 3, abs=1e-6)
    assert log.footer == {"type": "footer", "stop_reason": "finish"}
    assert not log.truncated and log.warnings == []
    lines = [json.loads(line) for line in path.read_text().splitlines()]  # strict JSON: no NaN/Infinity
    assert list(lines[1]) == CYCLE_KEYS  # the line's keys, in this order
    assert lines[1]["pair"] == {"left": 5, "right": 6, "index": 3} and lines[1]["command"] == [425, 4250]
    assert list(lines[1]["timing_ms"]) == ["capture", "detect", "state", "policy", "command", "total", "cpu"]


def test_a_line_from_an_older_daemon_reads_with_its_missing_fields_none(tmp_path):
    writer = FieldLogWriter.create(tmp_path, {"track": {}})
    writer.close({"stop_reason": "x"})
    line = json.loads(json.dumps(dataclasses.asdict(cycle_record())))
    del line["frame_error"], line["safety"]["pressed"], line["timing_ms"]["cpu"]
    line["retired"] = 1  # a key this reader does not know
    header, footer = writer.path.read_text().splitlines()
    writer.path.write_text("\n".join([header, json.dumps({"type": "cycle", **line}), footer]) + "\n")
    (cycle,) = read_log(writer.path).cycles
    assert cycle.frame_error is None and cycle.safety.pressed is None and cycle.timing_ms.cpu is None
    assert cycle.safety.highest_seen == 9 and cycle.pair.index == 3 and cycle.detections[0] == (5, -0.4, 1.5)


def test_every_line_is_on_disk_before_close(tmp_path):
    writer = FieldLogWriter.create(tmp_path, {"track": {}})
    writer.cycle(cycle_record(1))
    log = read_log(writer.path)  # another reader, while the writer is still open
    assert len(log.cycles) == 1 and log.footer is None
    assert any("no footer" in w for w in log.warnings)


def test_truncated_last_line_is_dropped_and_reported(tmp_path):
    writer = FieldLogWriter.create(tmp_path, {"track": {}})
    writer.cycle(cycle_record(1))
    writer.cycle(cycle_record(2))
    text = writer.path.read_text()
    writer.path.write_text(text[:-9])  # cut inside the last line
    log = read_log(writer.path)
    assert [c.i for c in log.cycles] == [1]
    assert log.truncated and any("truncated" in w for w in log.warnings)


def test_damage_before_the_last_line_is_an_error(tmp_path):
    writer = FieldLogWriter.create(tmp_path, {"track": {}})
    writer.cycle(cycle_record(1))
    writer.close({"stop_reason": "x"})
    lines = writer.path.read_text().splitlines()
    lines[1] = lines[1][:5]
    writer.path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RacerError, match=":2:"):
        read_log(writer.path)


def test_not_a_field_log(tmp_path):
    path = tmp_path / "other.jsonl"
    path.write_text('{"a": 1}\n')
    with pytest.raises(RacerError, match="not a racer field log"):
        read_log(path)


def test_two_runs_in_the_same_second_get_two_files(tmp_path):
    a = FieldLogWriter.create(tmp_path, {}, label="x")
    b = FieldLogWriter.create(tmp_path, {}, label="x")
    assert a.path != b.path and len(find_logs([tmp_path])) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([a.path.name, b.path.name])  # no temporaries
    assert all(read_log(p).header["format"] == "racer-fieldlog" for p in (a.path, b.path))
