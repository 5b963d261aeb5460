"""`racer sil`: the onboard daemon races the simulated track (software in the loop).

    racer sil POLICY --track SPEC --start L|C|R [--runs N] [--noise] [--realtime] [--out DIR]

POLICY is an ONNX policy file or ``pursuit``. ``--track`` and ``--start`` may be repeated (``--start
LCR`` for all three), and every combination runs ``--runs`` times. Field logs land in DIR (default
runs/sil/), with ``sil-summary.json`` (the world's view of each run) and a path plot per track; the
end prints the paper's real-world table for the runs, as ``racer report DIR`` would.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from offline.cli.track import accept_track_specs
from onboard.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    accept_track_specs(parser)
    parser.add_argument("policy", help="ONNX policy file, or 'pursuit' for the baseline")
    parser.add_argument("--track", action="append", required=True, metavar="SPEC",
                        help="track spec: left, straight, right, oval-acw, oval-cw, '-90,45' (repeatable)")
    parser.add_argument("--start", action="append", required=True, metavar="L|C|R",
                        help="start position(s): L, C, R, or several letters such as LCR (repeatable)")
    parser.add_argument("--runs", type=int, default=1, metavar="N",
                        help="runs per track and start (default 1)")
    parser.add_argument("--noise", action="store_true",
                        help="track noise (markers moved +/-0.05 units, turned +/-15 deg), new per run")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first noisy run (default 0)")
    parser.add_argument("--realtime", action="store_true", help="pace virtual time to the wall clock")
    parser.add_argument("--camera", default="d435", help="sim camera intrinsics (default d435, 640x480)")
    parser.add_argument("--speed-scale", type=float, default=1.0, metavar="S",
                        help="deployment / training speed, as the daemon's drive.speed_scale (default 1)")
    parser.add_argument("--max-cycles", type=int, default=None, metavar="N",
                        help="end a run after N control cycles (default 2000, the simulator's truncation)")
    parser.add_argument("--out", default="runs/sil", metavar="DIR",
                        help="field logs and results (default runs/sil)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--compare-sim", action="store_true",
                        help="also run the same tracks, starts and runs in the simulator (racer evaluate's "
                             "batch, same camera and track noise) and print both side by side")


def parse_starts(values: list[str]) -> list[str]:
    starts: list[str] = []
    for value in values:
        letters = re.sub(r"[\s,]", "", value.upper())
        if not letters or set(letters) - set("LCR"):
            raise ConfigError(f"--start {value!r}: use L, C, R or several of them (e.g. LCR)")
        starts.extend(s for s in letters if s not in starts)
    return starts


def run(args: argparse.Namespace) -> int:
    from offline.sil import session as sil
    from offline.tools import report
    from offline.tools.plots import plot_paths
    from onboard.daemon.fieldlog import read_log

    if args.runs < 1:
        raise ConfigError("--runs must be at least 1")
    starts = parse_starts(args.start)
    # Every mistake fails before anything runs: the policy file, each track spec.
    from offline.world.track import TrackSpecError, parse_spec
    from onboard.control.policy import load_policy

    load_policy(args.policy)
    for spec in args.track:
        try:
            parse_spec(spec)
        except TrackSpecError as exc:
            raise ConfigError(str(exc)) from None
    out = Path(args.out)
    results = []
    for spec in args.track:
        track_results = []
        for start in starts:
            for index in range(args.runs):
                result = sil.run_once(
                    args.policy, spec, start, log_dir=out, noise=args.noise,
                    seed=args.seed + index if args.noise else None, realtime=args.realtime,
                    camera=args.camera, max_cycles=args.max_cycles, speed_scale=args.speed_scale,
                    progress=not args.quiet,
                )
                track_results.append(result)
                print(sil.describe(result), flush=True)
        title = f"{Path(args.policy).stem} on {spec} (software in the loop)"
        plot = plot_paths(track_results[0].track, track_results, out / f"path-{_safe(spec)}.png", title=title)
        print(f"path plot: {plot}")
        results.extend(track_results)
    summary = out / "sil-summary.json"
    summary.write_text(json.dumps([r.summary() for r in results], indent=2) + "\n")
    print(f"field logs and {summary.name} in {out}/")
    runs = [report.summarise(read_log(r.log_path)) for r in results if r.log_path]
    if runs:
        groups = report.group(runs)
        print()
        print(report.text_table(*report.table_rows(groups)))
        print()
        print(report.text_table(*report.detail_rows(groups)))
    if args.compare_sim:
        rows = compare_with_simulator(args, starts, results)
        (out / "sim-comparison.json").write_text(json.dumps(rows, indent=2) + "\n")
        print()
        print(report.text_table(*comparison_table(rows)))
    return 0


def compare_with_simulator(args: argparse.Namespace, starts: list[str], results: list) -> list[dict]:
    """The same episodes in the simulator (offline/learning/evaluate.py's batch): one row per track (and the
    total) with SIL's and the simulator's Finish % and AVG Distance %. SIL's distance is given twice:
    from the field log (racer report: the highest marker pair the daemon steered by) and from the
    true pose (pair midpoints passed, the simulator's own measure)."""
    from offline.learning.evaluate import Condition, Episode, run_batch, summarise
    from offline.tools import report
    from onboard.control.policy import load_policy
    from onboard.daemon.fieldlog import read_log

    episodes = [Episode(spec, start, {"track": spec}) for spec in args.track for start in starts
                for _ in range(args.runs)]
    sim = run_batch(load_policy(args.policy), episodes, noise=args.noise, condition=Condition(args.camera),
                    seed=args.seed, max_steps=args.max_cycles or 2000)
    rows = []
    for track in [*args.track, "all"]:
        theirs = summarise([r for r in sim if track == "all" or r["track"] == track])
        ours = [r for r in results if track == "all" or r.spec == track]
        logged = [report.summarise(read_log(r.log_path)) for r in ours if r.log_path]
        logged_progress = [r.progress for r in logged if r.progress is not None]
        rows.append({
            "track": track, "runs": theirs["episodes"],
            "sil_finish_pct": round(100.0 * sum(r.finished for r in ours) / len(ours), 2),
            "sim_finish_pct": round(theirs["finish_pct"], 2),
            "sil_avg_distance_pct_log": round(100.0 * sum(logged_progress) / len(logged_progress), 2)
            if logged_progress else None,
            "sil_avg_distance_pct_true": round(100.0 * sum(r.progress for r in ours) / len(ours), 2),
            "sim_avg_distance_pct": round(theirs["avg_distance_pct"], 2),
        })
    return rows


def comparison_table(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    header = ["Track", "Runs", "SIL Finish %", "Sim Finish %", "Gap (points)", "SIL AVG Distance % (log)",
              "SIL AVG Distance % (true pose)", "Sim AVG Distance %"]

    def pct(value):
        return "-" if value is None else f"{value:.2f}"

    body = [[r["track"], str(r["runs"]), pct(r["sil_finish_pct"]), pct(r["sim_finish_pct"]),
             f"{r['sil_finish_pct'] - r['sim_finish_pct']:+.2f}", pct(r["sil_avg_distance_pct_log"]),
             pct(r["sil_avg_distance_pct_true"]), pct(r["sim_avg_distance_pct"])] for r in rows]
    return header, body


def _safe(spec: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", spec)
