"""benches/results_by_condition.py's second step: the simulator on a SIL file's episodes, under the SIL
runs' own finish rule."""

from __future__ import annotations

import importlib.util
import json
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[3] / "benches" / "results_by_condition.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("results_by_condition", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_simulator_side_races_a_racing_policy_to_the_line(tmp_path, capsys):
    bench = load_bench()
    runs = [{"spec": "0x6", "start": start, "finished": True, "progress": 1.0, "log": None,
             "lap_time_s": lap} for start, lap in (("C", 20.0), ("L", 22.0))]
    (tmp_path / "sil-summary.json").write_text(json.dumps(runs))
    for policy, racing in (("pursuit-race", True), ("pursuit", False)):
        argv = ["sil", policy, "--track", "0x6", "--start", "CL", "--compare-sim", "--out", str(tmp_path)]
        bench.compare_in(tmp_path, argv)
        total = json.loads((tmp_path / "sim-comparison.json").read_text())[-1]
        assert total["runs"] == 2 and total["sim_finish_pct"] == 100.0
        if racing:  # to the finish line, timed on both sides
            assert total["sil_lap_time_s"] == 21.0 and total["sim_lap_time_s"] > 0
        else:  # the paper's rule: the finish marker in view, no lap time
            assert total["sim_lap_time_s"] is None
    assert "Gap 95 % CI" in capsys.readouterr().out
