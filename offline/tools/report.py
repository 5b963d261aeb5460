"""`racer report`: the paper's real-world table from the robot's field-evaluation logs.

For every run (one field log, onboard/daemon/fieldlog.py) the report takes the policy, the track label and
the start position from the header, and measures from the cycle lines:

- finished: the run stopped on the finish marker;
- progress (the paper's completion): marker pairs passed / marker pairs of the track, 100 % for a
  finished run. A pair is passed when it came up in view and went behind the robot: the odometry
  driven since its last sight reached its distance then (onboard/daemon/laps.py, the daemon's own
  estimator; pair k is ids 2k-1, 2k). The number of pairs comes from the header's ``track.pairs``, else
  from its ``track.spec`` (offline/world/track.py), else from the track label read as a spec (``left``,
  ``straight``, ``right``, ``oval-cw``...). Without any, the run counts for Finish % only;
- lap time (finished runs): from the run's first cycle to the estimated crossing of the finish line,
  and the average speed, the odometry's path length to the crossing over that time (the same
  estimator, from the cycles' times, detections and odometry; None where a log lacks them).

Groups: per policy x track x start, per policy x track (start "all") and per policy (track "all"), each
with runs, Finish % (share of finished runs), AVG Distance % (mean progress), and the mean lap time (s)
and average speed (m/s) over the finished runs that have one. Printed as the
paper's table (a column pair per track plus the total) and, with --json, --markdown and --plots, as a
JSON list of groups, a Markdown file, and per-run plots of the odometry path and of w over time.
Stop reasons are counted per policy.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

from onboard import contract as C
from onboard.daemon.fieldlog import FieldLog
from onboard.daemon.laps import LapTracker
from onboard.errors import RacerError

ALL = "all"
PAPER_TRACK_ORDER = ("left", "straight", "right")  # the paper's columns; other labels follow by name


@dataclass(frozen=True)
class RunSummary:
    path: Path
    policy: str
    track: str
    start: str
    finished: bool
    highest_pair: int
    pairs: int | None
    stop_reason: str
    cycles: int
    pairs_passed: int = 0
    lap_time_s: float | None = None  # finished runs: start to the estimated finish-line crossing
    avg_speed_m_s: float | None = None  # odometry path to the crossing / lap time
    distance_m: float = 0.0  # odometry path length of the whole run

    @property
    def progress(self) -> float | None:
        if self.finished:
            return 1.0
        return None if not self.pairs else min(1.0, self.pairs_passed / self.pairs)


def track_pairs(track: dict) -> int | None:
    """Marker pairs of the logged track: recorded, or built from its spec (or its label as a spec)."""
    if track.get("pairs"):
        return int(track["pairs"])
    from offline.world.track import build_track

    for spec in (track.get("spec"), track.get("label")):
        if spec:
            try:
                return build_track(str(spec)).num_pairs
            except RacerError:
                continue
    return None


def policy_label(header: dict) -> str:
    source = str((header.get("policy") or {}).get("source") or "unknown")
    return Path(source).stem if source.endswith(".onnx") else source


def summarise(log: FieldLog) -> RunSummary:
    track = log.track
    highest = max((c.pair.index for c in log.cycles if c.pair), default=0)
    stops = [c.safety.stop for c in log.cycles if c.safety and c.safety.stop]
    if log.footer is not None:
        reason = log.footer.get("stop_reason") or "unknown"
    else:
        reason = stops[-1] if stops else "no footer"
    pairs = track_pairs(track)
    unit_m = (log.header.get("deployment") or {}).get("unit_length_m") or C.UNIT_LENGTH_M
    laps = LapTracker(float(unit_m), pairs)
    for cycle in log.cycles:
        laps.update(cycle.t, cycle.detections or [], cycle.odom, cycle.frame.t if cycle.frame else None)
    finished = reason == "finish"
    lap = laps.lap() if finished else None
    return RunSummary(
        path=log.path,
        policy=policy_label(log.header),
        track=str(track.get("label") or "track"),
        start=str(track.get("start") or "?"),
        finished=finished,
        highest_pair=int(highest),
        pairs=pairs,
        stop_reason=reason,
        cycles=len(log.cycles),
        pairs_passed=laps.pairs_passed,
        lap_time_s=lap.time_s if lap else None,
        avg_speed_m_s=lap.avg_speed_m_s if lap else None,
        distance_m=laps.distance_m,
    )


def _mean(values: list[float | None], digits: int) -> float | None:
    known = [v for v in values if v is not None]
    return round(sum(known) / len(known), digits) if known else None


def group(runs: list[RunSummary]) -> list[dict]:
    """Groups per policy x track x start, policy x track, and policy, in first-seen order."""
    buckets: dict[tuple[str, str, str], list[RunSummary]] = defaultdict(list)
    for run in runs:
        for key in ((run.policy, run.track, run.start), (run.policy, run.track, ALL), (run.policy, ALL, ALL)):
            buckets[key].append(run)
    groups = []
    for (policy, track, start), members in buckets.items():
        progress = [r.progress for r in members if r.progress is not None]
        groups.append(
            {
                "policy": policy,
                "track": track,
                "start": start,
                "runs": len(members),
                "finish_pct": round(100.0 * sum(r.finished for r in members) / len(members), 2),
                "avg_distance_pct": round(100.0 * sum(progress) / len(progress), 2) if progress else None,
                "lap_time_s": _mean([r.lap_time_s for r in members], 3),
                "avg_speed_m_s": _mean([r.avg_speed_m_s for r in members], 4),
            }
        )

    def rank(track: str) -> tuple[int, str]:
        if track == ALL:
            return len(PAPER_TRACK_ORDER) + 1, ""
        known = track in PAPER_TRACK_ORDER
        return (PAPER_TRACK_ORDER.index(track) if known else len(PAPER_TRACK_ORDER)), track

    groups.sort(key=lambda g: (g["policy"], rank(g["track"]), g["start"] == ALL, g["start"]))
    return groups


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def table_rows(groups: list[dict]) -> tuple[list[str], list[list[str]]]:
    """The paper's layout: a row per policy; Finish % and AVG Distance % per track, then the total."""
    tracks = list(dict.fromkeys(g["track"] for g in groups if g["track"] != ALL))
    header = ["Model"]
    for name in [*tracks, "Total"]:
        header += [f"{name} Finish %", f"{name} AVG Distance %"]
    rows = []
    for policy in dict.fromkeys(g["policy"] for g in groups):
        index = {(g["track"], g["start"]): g for g in groups if g["policy"] == policy}
        row = [policy]
        for track in [*tracks, ALL]:
            g = index.get((track, ALL))
            row += [_pct(g["finish_pct"]), _pct(g["avg_distance_pct"])] if g else ["", ""]
        rows.append(row)
    return header, rows


def _number(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def detail_rows(groups: list[dict]) -> tuple[list[str], list[list[str]]]:
    header = ["Model", "Track", "Start", "Runs", "Finish %", "AVG Distance %", "Lap time s", "Avg speed m/s"]
    rows = [
        [
            g["policy"],
            g["track"],
            g["start"],
            str(g["runs"]),
            _pct(g["finish_pct"]),
            _pct(g["avg_distance_pct"]),
            _number(g["lap_time_s"], 2),
            _number(g["avg_speed_m_s"], 3),
        ]
        for g in groups
    ]
    return header, rows


def run_rows(runs: list[RunSummary]) -> tuple[list[str], list[list[str]]]:
    """One row per run: its log, what it drove, how it ended, its lap time and average speed."""
    header = ["Log", "Model", "Track", "Start", "Stop", "Progress %", "Lap time s", "Avg speed m/s"]
    rows = [
        [
            r.path.name,
            r.policy,
            r.track,
            r.start,
            r.stop_reason,
            _pct(None if r.progress is None else 100.0 * r.progress),
            _number(r.lap_time_s, 2),
            _number(r.avg_speed_m_s, 3),
        ]
        for r in runs
    ]
    return header, rows


def text_table(header: list[str], rows: list[list[str]]) -> str:
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in [header, *rows]]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def markdown_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def stop_reasons(runs: list[RunSummary]) -> dict[str, dict[str, int]]:
    counts: dict[str, Counter] = defaultdict(Counter)
    for run in runs:
        counts[run.policy][run.stop_reason] += 1
    return {policy: dict(c.most_common()) for policy, c in counts.items()}


def write_run_plot(log: FieldLog, run: RunSummary, out_dir: Path) -> Path:
    """DIR/<log name>.png: the run's odometry path (m) and its w over time (rad/s), drawn by plots.py."""
    from offline.tools.plots import plot_run

    cycles = log.cycles
    t0 = cycles[0].t if cycles else 0.0
    progress = "-" if run.progress is None else f"{100 * run.progress:.0f} %"
    return plot_run(
        out_dir / f"{log.path.stem}.png",
        odometry_m=[c.odom[:2] for c in cycles if c.odom],
        t_s=[c.t - t0 for c in cycles],
        w_sent=[c.w or 0.0 for c in cycles],
        w_policy=[c.w_policy or 0.0 for c in cycles],
        stop_reason=run.stop_reason,
        title=f"{run.policy} on {run.track} from {run.start}: {progress} ({log.path.name})",
    )
