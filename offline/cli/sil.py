"""`racer sil`: the onboard daemon races the simulated track (software in the loop).

    racer sil POLICY --track SPEC --start L|C|R [--runs N] [--noise] [--realtime] [--world fast|mujoco]
              [--out DIR]

POLICY is an ONNX policy file or ``pursuit``. ``--track`` and ``--start`` may be repeated (``--start
LCR`` for all three), and every combination runs ``--runs`` times. Field logs land in DIR (default
runs/sil/), with ``sil-summary.json`` (the world's view of each run) and a path plot per track; the
end prints the paper's real-world table for the runs, as ``racer report DIR`` would, and each run's lap
time and average speed: the true ones (the world's finish-line crossing) beside the field log's
estimate. ``--finish line`` (the default for a racing policy) drives on to the finish line. ``--world
mujoco`` races in the MuJoCo world (offline/mujoco/, the ``mujoco`` extra) instead of the fast one.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from offline.sil.laps import finish_rule_for, lap_rows
from offline.tools.arguments import accept_track_specs, check_track_specs
from offline.world.conditions import conditions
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
    parser.add_argument("--conditions", default="ideal", metavar="NAME",
                        help="world conditions: ideal (default), lab, dim, bright or random, drawn per run "
                             "from --seed (docs/conditions.md)")
    parser.add_argument("--realtime", action="store_true", help="pace virtual time to the wall clock")
    parser.add_argument("--camera", default="d435", help="sim camera intrinsics (default d435, 640x480)")
    parser.add_argument("--world", choices=("fast", "mujoco"), default="fast",
                        help="fast: the project's renderer and exact arcs (default); mujoco: MuJoCo's "
                             "physics and offscreen camera (needs the mujoco extra)")
    parser.add_argument("--speed-scale", type=float, default=1.0, metavar="S",
                        help="deployment / training speed, as the daemon's drive.speed_scale (default 1)")
    parser.add_argument("--finish", choices=("seen", "line"), default=None,
                        help="seen: the run ends at the finish marker's sight (the paper); line: at the "
                             "finish line, lap timed (default: line for a racing policy, else seen)")
    parser.add_argument("--max-cycles", type=int, default=None, metavar="N",
                        help="end a run after N control cycles (default 2000 / speed scale, the simulator's "
                             "truncation)")
    parser.add_argument("--out", default="runs/sil", metavar="DIR",
                        help="field logs and results (default runs/sil)")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--compare-sim", action="store_true",
                        help="also run the same tracks, starts and runs in the simulator (racer evaluate's "
                             "batch, same camera, track noise, conditions and speed scale) and print both "
                             "side by side")


def _parse_starts(values: list[str]) -> list[str]:
    """--start values ("L", "LCR", "L,R") -> the start letters, each once, in the order given."""
    starts: list[str] = []
    for value in values:
        letters = re.sub(r"[\s,]", "", value.upper())
        if not letters or set(letters) - set("LCR"):
            raise ConfigError(f"--start {value!r}: use L, C, R or several of them (e.g. LCR)")
        starts.extend(s for s in letters if s not in starts)
    return starts


def run(args: argparse.Namespace) -> int:
    from offline.tools import report
    from onboard.control.policy import load_policy
    from onboard.daemon.fieldlog import read_log

    if args.runs < 1:
        raise ConfigError("--runs must be at least 1")
    if not 0.0 < args.speed_scale <= 2.0:
        raise ConfigError(f"--speed-scale must lie in (0, 2], as drive.speed_scale, got {args.speed_scale}")
    starts = _parse_starts(args.start)
    # Every mistake fails before anything runs: the policy file, each track spec.
    args.finish = finish_rule_for(load_policy(args.policy), args.finish)
    check_track_specs(args.track)
    conditions(args.conditions)
    if args.world == "mujoco":
        from offline.mujoco.scene import import_mujoco

        import_mujoco()
    out = Path(args.out)
    results = [result for spec in args.track for result in _race_track(args, spec, starts, out)]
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
    print()
    print(report.text_table(*lap_rows(results)))
    if args.compare_sim:
        from offline.sil.compare import compare_with_simulator, comparison_table

        rows = compare_with_simulator(args.policy, results, noise=args.noise, camera=args.camera,
                                      seed=args.seed, max_cycles=args.max_cycles, conditions=args.conditions,
                                      speed_scale=args.speed_scale, finish=args.finish)
        (out / "sim-comparison.json").write_text(json.dumps(rows, indent=2) + "\n")
        print()
        print(report.text_table(*comparison_table(rows)))
    return 0


def _race_track(args: argparse.Namespace, spec: str, starts: list[str], out: Path) -> list:
    """Every start and run on one track spec, each printed as it ends, and the track's path plot."""
    from offline.sil.session import describe, run_once
    from offline.tools.plots import plot_paths

    results = []
    for start in starts:
        for index in range(args.runs):
            result = run_once(
                args.policy, spec, start, log_dir=out, noise=args.noise,
                seed=args.seed + index if args.noise else None, realtime=args.realtime,
                camera=args.camera, max_cycles=args.max_cycles, speed_scale=args.speed_scale,
                world_kind=args.world, progress=not args.quiet, conditions=args.conditions,
                conditions_seed=args.seed + index, finish=args.finish,
            )
            results.append(result)
            print(describe(result), flush=True)
    world = "" if args.world == "fast" else f", {args.world} world"
    title = f"{Path(args.policy).stem} on {spec} (software in the loop{world})"
    plot = plot_paths(results[0].track, results, out / f"path-{_file_name(spec)}.png", title=title)
    print(f"path plot: {plot}")
    return results


def _file_name(spec: str) -> str:
    """A track spec as part of a file name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", spec)
