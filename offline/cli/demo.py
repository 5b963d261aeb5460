"""`racer demo`: one lap of the oval in software in the loop with the shipped TD3 policy.

    racer demo [--out DIR] [--track SPEC] [--start L|C|R] [--policy P] [--race]

``--race`` drives the shipped racing policy (models/td3_race.onnx, or ``--policy``) to the finish line
and reports the lap time and average speed, true and as the field log estimates them.

The whole onboard stack drives: the daemon with its safety machine and field log, the ArUco detector
on rendered camera frames, the ONNX policy, and the Kobuki driver on a pseudo-terminal to the Kobuki
emulator, on a virtual clock (offline/sil/session.py). No hardware, no network. It ends with the paper's
real-world table for the lap (from the field log, as ``racer report`` computes it), a path plot and
the field log, all in DIR (default runs/demo/).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from offline.sil.laps import finish_rule_for, lap_rows
from offline.tools.arguments import accept_track_specs, check_track_specs
from onboard.errors import ConfigError

DEFAULT_TRACK = "oval-acw"  # the paper's oval (six segments, 90 marker pairs), anticlockwise


def add_arguments(parser: argparse.ArgumentParser) -> None:
    accept_track_specs(parser)
    parser.add_argument("--out", default="runs/demo", metavar="DIR",
                        help="where the field log, path plot and summary go (default runs/demo)")
    parser.add_argument("--track", default=DEFAULT_TRACK, metavar="SPEC",
                        help=f"track spec (default {DEFAULT_TRACK}; oval-cw is the other direction)")
    parser.add_argument("--start", default="C", choices=("L", "C", "R"), help="start position (default C)")
    parser.add_argument("--policy", default=None,
                        help="ONNX policy file or 'pursuit' (default: the shipped models/td3.onnx, with "
                             "--race models/td3_race.onnx)")
    parser.add_argument("--race", action="store_true",
                        help="race: the racing policy to the finish line, with its lap time and speed")


def run(args: argparse.Namespace) -> int:
    from offline.sil import session as sil
    from offline.tools import report
    from offline.tools.plots import plot_paths
    from onboard.control.policy import load_policy
    from onboard.daemon.fieldlog import read_log

    shipped = sil.SHIPPED_RACE_POLICY if args.race else sil.SHIPPED_POLICY
    policy = args.policy or sil.shipped_policy(shipped)
    if policy is None:
        raise ConfigError(f"no shipped policy {shipped} found: give one with --policy "
                          f"(or '{'pursuit-race' if args.race else 'pursuit'}')")
    check_track_specs([args.track])
    finish = finish_rule_for(load_policy(str(policy)), "line" if args.race else None)
    out = Path(args.out)
    print(f"racer demo: {policy} drives {args.track} from {args.start} in software in the loop")
    print("  (onboard daemon + ArUco detector on rendered frames + Kobuki driver on a pty to the emulator)")
    result = sil.run_once(str(policy), args.track, args.start, log_dir=out, label=args.track, progress=True,
                          finish=finish)
    print(sil.describe(result))

    if result.log_path is None:
        raise ConfigError("the daemon never armed: no field log was written")
    run_summary = report.summarise(read_log(result.log_path))
    groups = report.group([run_summary])
    print()
    print(report.text_table(*report.table_rows(groups)))
    print()
    if finish == "line":
        print(report.text_table(*lap_rows([result])))
        print()
    title = f"{Path(str(policy)).stem} on {args.track} from {args.start} (software in the loop)"
    plot = plot_paths(result.track, [result], out / "path.png", title=title)
    summary = {"run": result.summary(), "report": groups}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"field log:  {result.log_path}")
    print(f"path plot:  {plot}")
    print(f"summary:    {out / 'summary.json'}")
    print(f"racer report {result.log_path} reads the log again.")
    return 0
