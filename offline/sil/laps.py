"""Lap times in software in the loop: the true crossing of the finish line beside the field log's estimate.

The world times the true pose's crossing with the simulator's own finish-line function
(offline/world/rules.py finish_crossing, in offline/sil/world.py); the daemon's field log estimates it
from the last sight of the finish marker plus the odometry driven since (onboard/daemon/laps.py), as on
the robot. Their difference is the estimate's error, which the SIL tests hold within
LAP_ESTIMATE_BOUND_S (docs/sil.md, "Lap times").
"""

from __future__ import annotations

from offline.world.rules import check_finish_rule

# The field log's lap time may differ from the true one by at most this much (s): measured well below
# (docs/sil.md), from the camera's forward distance standing in for the distance along the path and
# the camera's path on a curve differing from the wheel centre's.
LAP_ESTIMATE_BOUND_S = 0.1


def finish_rule_for(policy, finish: str | None = None) -> str:
    """The finish rule a run uses: ``finish`` when given, else "line" for a racing policy (it sets its
    own speed: the lap time is what it is for) and the paper's "seen" for the others."""
    if finish is not None:
        return check_finish_rule(finish)
    return "line" if policy.contract.learned_speed else "seen"


def _number(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def lap_rows(results) -> tuple[list[str], list[list[str]]]:
    """One row per SIL run (offline/sil/session.py SilResult): the true lap and the field log's."""
    header = ["Track", "Start", "Stop", "Lap time s", "Avg speed m/s", "Log lap time s", "Log avg speed m/s",
              "Log - true s"]
    rows = [
        [
            r.label,
            r.start,
            str(r.stop_reason),
            _number(r.lap_time_s, 2),
            _number(r.avg_speed_m_s, 3),
            _number(r.lap_time_estimate_s, 2),
            _number(r.avg_speed_estimate_m_s, 3),
            _number(r.lap_time_error_s, 3),
        ]
        for r in results
    ]
    return header, rows
