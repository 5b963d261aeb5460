"""`racer sweep`: run a study's trials on Ray, or report on a study (docs/sweeps.md).

    racer sweep CONFIG.toml --out DIR [--address ADDR] [--max-parallel N] [--cpus-per-trial C]
    racer sweep report DIR [--json OUT] [--markdown OUT] [--plots DIR] [--baseline PURSUIT.json]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
from pathlib import Path

from offline.sweep.goals import DEFAULT_BASELINE
from onboard.errors import ConfigError, RacerError


def _positive(kind):
    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = 0
        if value <= 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        return value

    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.usage = ("racer sweep CONFIG.toml --out DIR [--address ADDR] [--max-parallel N]\n"
                    "       racer sweep report DIR [--json OUT] [--markdown OUT] [--plots DIR]")
    parser.add_argument("target", metavar="CONFIG.toml | report",
                        help="a study config to run, or 'report' to report on the study in DIR")
    parser.add_argument("dir", nargs="?", metavar="DIR", help="(report) the study's --out folder")
    run_group = parser.add_argument_group("running a study")
    run_group.add_argument("--out", type=Path, help="the study's folder: one sub-folder per trial")
    run_group.add_argument("--address", help="an existing Ray cluster, e.g. 10.0.0.5:6379 "
                                             "(default: start a local Ray on this machine)")
    run_group.add_argument("--max-parallel", type=_positive(int), metavar="N",
                           help="at most N trials at once (default: as many as the cluster's CPUs allow)")
    run_group.add_argument("--cpus-per-trial", type=_positive(float), default=1.0, metavar="C",
                           help="CPUs Ray reserves for each trial (default 1)")
    report_group = parser.add_argument_group("report")
    report_group.add_argument("--json", type=Path, metavar="OUT", help="write the report as JSON")
    report_group.add_argument("--markdown", type=Path, metavar="OUT", help="write the tables as markdown")
    report_group.add_argument("--plots", type=Path, metavar="DIR", help="write performance-profile plots")
    report_group.add_argument("--baseline", type=Path, default=DEFAULT_BASELINE, metavar="PURSUIT.json",
                              help="the pursuit baseline's evaluation for the stress goals "
                                   "(default docs/results/pursuit.json)")


def _need(*modules: str) -> None:
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        raise RacerError(f"needs the 'sweep' extra ({missing[0]} is missing): "
                         "pip install 'aruco-racer[sweep]'")


def run(args: argparse.Namespace) -> int:
    if args.target == "report":
        return _report(args)
    if args.dir is not None:
        raise ConfigError(f"unexpected argument {args.dir!r} (a study runs from one config: "
                          "racer sweep CONFIG.toml --out DIR)")
    if args.out is None:
        raise ConfigError("--out DIR is required to run a study")
    _need("ray")
    from offline.sweep.runner import run_study
    from offline.sweep.study import load_study

    study = load_study(args.target)
    outcome = run_study(study, args.out, address=args.address, max_parallel=args.max_parallel,
                        cpus_per_trial=args.cpus_per_trial)
    print(f"{outcome.trials} trials: {outcome.done_before} done before, {outcome.done} done now, "
          f"{outcome.failed} failed; report: racer sweep report {args.out}")
    if outcome.failed:
        print(f"the failed trials' errors are in {args.out}/trials/<id>/error.txt; "
              "the same command runs them again")
    return 1 if outcome.failed else 0


def _report(args: argparse.Namespace) -> int:
    if args.dir is None:
        raise ConfigError("racer sweep report DIR: the study's folder is missing")
    _need("scipy")
    from offline.sweep.report import build_report, markdown, write_plots

    report = build_report(Path(args.dir), args.baseline)
    text = markdown(report)
    print(text, end="")
    for path, content in ((args.json, json.dumps(report, indent=1) + "\n"), (args.markdown, text)):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(content)
    if args.plots is not None:
        for path in write_plots(report, args.plots):
            print(f"wrote {path}")
    return 0
