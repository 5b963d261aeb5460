"""`racer evaluate`: JSON and markdown out, --suite lists, and a bad option or policy file in one line."""

from __future__ import annotations

import json
import re

import pytest

from offline.learning.evaluate import markdown
from onboard.cli import main as racer


def test_racer_evaluate_writes_json_and_markdown(tmp_path, capsys):
    out_json, out_md = tmp_path / "r.json", tmp_path / "r.md"
    code = racer(["evaluate", "pursuit", "--track", "0", "--track", "-30", "--noise", "both", "--runs", "1",
                  "--json", str(out_json), "--markdown", str(out_md)])
    assert code == 0
    data = json.loads(out_json.read_text())
    groups = data["suites"]["track"]["groups"]
    assert set(groups) == {f"{n}, {s}" for n in ("no-noise track", "noise track") for s in ("0", "-30")}
    for g in groups.values():
        assert {"finish_pct", "avg_distance_pct", "jitter", "deviation", "episodes"} <= set(g)
    assert out_md.read_text().strip() == markdown(data).strip()
    assert "| no-noise track, 0 | 3 |" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--track", "0,spiral"], "bad segment 'spiral'"),
    (["--track", "0", "--camera", "pinhole"], "unknown camera preset 'pinhole'"),
    (["--track", "0", "--dropout", "1.5"], r"--dropout must lie in \[0, 1\)"),
    (["--suite", "oval,ovals"], "unknown suite 'ovals'"),
])
def test_racer_evaluate_refuses_bad_options_in_one_line(argv, message, capsys):
    assert racer(["evaluate", "pursuit", *argv]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("racer evaluate: error:")
    assert re.search(message, err)


def test_suite_is_repeatable_and_takes_comma_lists(tmp_path):
    out = tmp_path / "r.json"
    base = ["evaluate", "pursuit", "--noise", "off", "--runs", "1", "--json", str(out)]
    assert racer([*base, "--suite", "oval", "--suite", "segments,oval", "--track", "0"]) == 0
    assert list(json.loads(out.read_text())["suites"]) == ["oval", "segments", "track"]
    assert racer([*base, "--suite", "stress,all"]) == 0
    assert list(json.loads(out.read_text())["suites"]) == ["stress", "segments", "oval"]


def test_refusal_is_one_line_from_the_command(tmp_path, capsys):
    bad = tmp_path / "bad.onnx"
    bad.write_bytes(b"\x00\x01garbage")
    assert racer(["evaluate", str(bad), "--track", "0", "--runs", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("racer evaluate: error:") and "not a loadable ONNX policy" in err
    assert len(err.splitlines()) == 1
