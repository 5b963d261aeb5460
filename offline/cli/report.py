"""`racer report`: the paper's real-world table, and plots, from field-evaluation logs."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from offline.tools.report import (
    detail_rows,
    group,
    markdown_table,
    run_rows,
    stop_reasons,
    summarise,
    table_rows,
    text_table,
    write_run_plot,
)
from onboard.daemon.fieldlog import find_logs, read_log
from onboard.errors import RacerError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("logs", nargs="+", metavar="LOGS_OR_DIRS", help="field logs, or directories of them")
    parser.add_argument("--json", metavar="OUT", help="write the groups as a JSON list")
    parser.add_argument("--markdown", metavar="OUT", help="write the tables as Markdown")
    parser.add_argument("--plots", metavar="DIR", help="write a path and w plot per run")


def run(args: argparse.Namespace) -> int:
    paths = find_logs(args.logs)
    if not paths:
        raise RacerError(f"no field logs (*.jsonl) in {' '.join(args.logs)}")
    logs = [read_log(p) for p in paths]
    for log in logs:
        for warning in log.warnings:
            sys.stderr.write(f"racer report: warning: {warning}\n")
    runs = [summarise(log) for log in logs]
    for track in sorted({r.track for r in runs if r.pairs is None and not r.finished}):
        sys.stderr.write(
            f"racer report: warning: track {track!r}: number of pairs unknown (set run.pairs or "
            "run.track_spec); its unfinished runs are left out of AVG Distance %\n"
        )
    groups = group(runs)
    reasons = stop_reasons(runs)

    paper, detail, per_run = table_rows(groups), detail_rows(groups), run_rows(runs)
    print(f"{len(runs)} run(s) from {len(paths)} log(s)\n")
    print(text_table(*paper) + "\n")
    print(text_table(*detail) + "\n")
    print(text_table(*per_run) + "\n")
    for policy, counts in reasons.items():
        print(f"stop reasons, {policy}: " + ", ".join(f"{k} {v}" for k, v in counts.items()))

    if args.json:
        Path(args.json).write_text(json.dumps(groups, indent=2) + "\n")
    if args.markdown:
        lines = ["# Real-world runs", "", markdown_table(*paper), "", "## Per start position", ""]
        lines += [markdown_table(*detail), "", "## Runs", "", markdown_table(*per_run)]
        lines += ["", "## Stop reasons", ""]
        lines += [
            markdown_table(
                ["Model", "Reason", "Runs"],
                [[p, k, str(v)] for p, c in reasons.items() for k, v in c.items()],
            )
        ]
        Path(args.markdown).write_text("\n".join(lines) + "\n")
    if args.plots:
        for log, summary in zip(logs, runs, strict=True):
            write_run_plot(log, summary, Path(args.plots))
    return 0
