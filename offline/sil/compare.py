"""Software in the loop against the simulator (`racer sil --compare-sim`): the same episodes run in the
simulator's batch (offline/learning/evaluate.py: same tracks, starts, runs, camera preset and track
noise, finish rule), one row per track and the total, with both sides' Finish % and AVG Distance %, and
under the finish rule "line" both sides' mean lap time over their finished runs.

SIL's distance is given twice: from the field log (as `racer report` measures it: the marker pairs the
robot estimates it passed) and from the true pose (pair midpoints passed, the simulator's own measure).

The gap in Finish % (SIL minus simulator, points) comes with its 95 % confidence interval: both sides
drive the same episodes, so the interval is a percentile bootstrap of the per-run differences (each run
+100, 0 or -100 points; scipy.stats.bootstrap, 10 000 resamples, seeded). 90 runs resolve a gap of a
few runs to about +/-5 points.
"""

from __future__ import annotations

import math

import numpy as np

from offline.sil.session import SilResult
from offline.tools.report import ALL
from onboard.daemon.speeds import episode_cycles

COMPARISON_HEADER = ["Track", "Runs", "SIL Finish %", "Sim Finish %", "Gap (points)", "Gap 95 % CI",
                     "SIL AVG Distance % (log)", "SIL AVG Distance % (true pose)", "Sim AVG Distance %",
                     "SIL lap s (true)", "Sim lap s"]


def compare_with_simulator(policy: str, results: list[SilResult], *, noise: bool, camera: str, seed: int,
                           max_cycles: int | None, conditions: str = "ideal",
                           speed_scale: float = 1.0, finish: str = "seen") -> list[dict]:
    """The episodes of ``results`` (SIL runs, in their order) again in the simulator, with ``policy``
    (an ONNX file or ``pursuit``), under the same named conditions, speed scale and finish rule, the
    batch seeded with ``seed``: a row per track spec, then the total."""
    from offline.learning import evaluate
    from onboard.control.policy import load_policy

    episodes = [evaluate.Episode(r.spec, r.start, {"track": r.spec}) for r in results]
    sim = evaluate.run_batch(load_policy(policy), episodes, noise=noise,
                             condition=evaluate.EvaluationSetting(camera), seed=seed,
                             max_steps=max_cycles or episode_cycles(speed_scale), conditions=conditions,
                             speed_scale=speed_scale, finish=finish)
    rows = []
    for track in [*dict.fromkeys(r.spec for r in results), ALL]:
        pairs = [(ours, theirs) for ours, theirs in zip(results, sim, strict=True)
                 if track == ALL or ours.spec == track]
        ours = [r for r, _ in pairs]
        theirs = evaluate.summarise([r for _, r in pairs])
        rows.append({
            "track": track, "runs": theirs["episodes"],
            "sil_finish_pct": _pct_of(sum(r.finished for r in ours), len(ours)),
            "sim_finish_pct": round(theirs["finish_pct"], 2),
            "gap_ci95_points": _gap_interval([100.0 * (a.finished - b["finished"]) for a, b in pairs]),
            "sil_avg_distance_pct_log": _logged_distance_pct(ours),
            "sil_avg_distance_pct_true": _pct_of(sum(r.progress for r in ours), len(ours)),
            "sim_avg_distance_pct": round(theirs["avg_distance_pct"], 2),
            **(_lap_times(ours, [r for r in sim if track in (ALL, r["track"])]) if finish == "line" else
               {"sil_lap_time_s": None, "sim_lap_time_s": None}),
        })
    return rows


def _lap_times(ours: list[SilResult], theirs: list[dict]) -> dict:
    """Mean lap time (s) of the finished runs on each side: the SIL's from the true pose crossing."""
    def mean(times) -> float | None:
        known = [t for t in times if t is not None and not math.isnan(t)]
        return round(sum(known) / len(known), 2) if known else None

    return {"sil_lap_time_s": mean(r.lap_time_s for r in ours if r.finished),
            "sim_lap_time_s": mean(r["lap_time_s"] for r in theirs if r["finished"])}


def _gap_interval(differences: list[float]) -> list[float]:
    """The 95 % percentile-bootstrap interval [low, high] of the mean per-run difference, points."""
    from scipy.stats import bootstrap

    d = np.asarray(differences, dtype=float)
    if len(d) < 2 or np.all(d == d[0]):  # nothing to resample: the interval is the value itself
        return [round(float(d.mean()), 2)] * 2
    found = bootstrap((d,), np.mean, method="percentile", n_resamples=10_000,
                      random_state=np.random.default_rng(0), vectorized=True).confidence_interval
    return [round(float(found.low), 2), round(float(found.high), 2)]


def _pct_of(total: float, count: int) -> float:
    return round(100.0 * total / count, 2)


def _logged_distance_pct(results: list[SilResult]) -> float | None:
    """Mean progress of the runs as `racer report` reads it from their field logs, %."""
    from offline.tools.report import summarise
    from onboard.daemon.fieldlog import read_log

    logged = [summarise(read_log(r.log_path)) for r in results if r.log_path]
    progress = [r.progress for r in logged if r.progress is not None]
    return _pct_of(sum(progress), len(progress)) if progress else None


def comparison_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    """The rows of :func:`compare_with_simulator` as text cells under COMPARISON_HEADER."""

    def pct(value: float | None) -> str:
        return "-" if value is None else f"{value:.2f}"

    def interval(value: list[float] | None) -> str:
        return "-" if value is None else f"[{value[0]:+.2f}, {value[1]:+.2f}]"

    body = [[r["track"], str(r["runs"]), pct(r["sil_finish_pct"]), pct(r["sim_finish_pct"]),
             f"{r['sil_finish_pct'] - r['sim_finish_pct']:+.2f}", interval(r.get("gap_ci95_points")),
             pct(r["sil_avg_distance_pct_log"]),
             pct(r["sil_avg_distance_pct_true"]), pct(r["sim_avg_distance_pct"]),
             pct(r.get("sil_lap_time_s")), pct(r.get("sim_lap_time_s"))] for r in rows]
    return COMPARISON_HEADER, body
