"""offline/sil/compare.py: SIL runs beside the same episodes in the simulator, per track and in total."""

from __future__ import annotations

import numpy as np
import pytest

from offline.sil.compare import COMPARISON_HEADER, compare_with_simulator, comparison_table
from offline.sil.session import SilResult


def sil_result(spec: str, start: str, *, finished: bool, progress: float, lap_time_s=None) -> SilResult:
    return SilResult(label=spec, spec=spec, start=start, log_path=None,
                     stop_reason="finish" if finished else "bumper", crash=None, progress=progress, cycles=10,
                     virtual_s=2.0, wall_s=0.1, path=np.zeros((0, 4)), lap_time_s=lap_time_s)


def test_the_same_episodes_in_the_simulator_a_row_per_track_and_the_total():
    results = [sil_result("0x8", "L", finished=True, progress=1.0),
               sil_result("0x8", "R", finished=False, progress=0.5),
               sil_result("0x6", "C", finished=True, progress=1.0)]
    rows = compare_with_simulator("pursuit", results, noise=False, camera="d435", seed=0, max_cycles=None)
    assert [(r["track"], r["runs"]) for r in rows] == [("0x8", 2), ("0x6", 1), ("all", 3)]
    assert [r["sil_finish_pct"] for r in rows] == [50.0, 100.0, 66.67]
    assert [r["sil_avg_distance_pct_true"] for r in rows] == [75.0, 100.0, 83.33]
    assert all(r["sil_avg_distance_pct_log"] is None for r in rows)  # no field logs
    assert all(r["sim_finish_pct"] == 100.0 for r in rows)  # pursuit finishes short straights
    assert rows[0]["gap_ci95_points"][0] == -100.0 and rows[0]["gap_ci95_points"][1] == 0.0
    assert rows[1]["gap_ci95_points"] == [0.0, 0.0]  # both sides finished the one run


def test_the_gaps_interval_is_a_bootstrap_of_the_paired_runs():
    from offline.sil.compare import _gap_interval

    five_lost = [0.0] * 85 + [-100.0] * 5  # 90 paired runs, SIL lost 5 the simulator finished
    low, high = _gap_interval(five_lost)
    assert low < -5.56 < high and high < 0.0  # the gap is real: the interval excludes 0
    assert -12.5 < low < -9.0  # and about +/-5 points wide, as the binomial standard error says
    mixed = [0.0] * 84 + [-100.0] * 4 + [100.0] * 2
    assert _gap_interval(mixed)[0] < 0.0 < _gap_interval(mixed)[1]  # -2.2 points: not told from 0


def test_the_comparison_table_shows_the_gap_in_points():
    row = {"track": "left", "runs": 30, "sil_finish_pct": 96.67, "sim_finish_pct": 100.0,
           "sil_avg_distance_pct_log": None, "sil_avg_distance_pct_true": 98.5, "sim_avg_distance_pct": 99.25}
    header, body = comparison_table([row])
    assert header == COMPARISON_HEADER and len(header) == len(body[0])
    assert body == [["left", "30", "96.67", "100.00", "-3.33", "-", "-", "98.50", "99.25", "-", "-"]]
    row["gap_ci95_points"] = [-10.0, 0.0]
    assert comparison_table([row])[1][0][5] == "[-10.00, +0.00]"


def test_to_the_finish_line_both_sides_give_their_mean_lap_time():
    results = [sil_result("0x6", "C", finished=True, progress=1.0, lap_time_s=20.0),
               sil_result("0x6", "L", finished=True, progress=1.0, lap_time_s=22.0)]
    seen = compare_with_simulator("pursuit", results, noise=False, camera="d435", seed=0, max_cycles=None)
    assert seen[0]["sil_lap_time_s"] is None and seen[0]["sim_lap_time_s"] is None
    (row, total) = compare_with_simulator("pursuit-race", results, noise=False, camera="d435", seed=0,
                                          max_cycles=None, finish="line")
    assert row["sil_lap_time_s"] == 21.0 and total["sil_lap_time_s"] == 21.0
    (slow, _) = compare_with_simulator("pursuit", results, noise=False, camera="d435", seed=0,
                                       max_cycles=None, finish="line")
    # the simulator's laps to the same line: pursuit-race at the 0.7 m/s cap, pursuit at 0.425 m/s
    assert row["sim_finish_pct"] == slow["sim_finish_pct"] == 100.0
    assert row["sim_lap_time_s"] / slow["sim_lap_time_s"] == pytest.approx(0.425 / 0.7, rel=0.05)
