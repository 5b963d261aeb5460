"""The race suite's tables of docs/results.md "Racing": every policy under every condition, then a summary.

    python benches/race_results.py [--policies NAME ...] [--conditions lab ideal] [--summary-only]

Each policy runs `racer evaluate POLICY --suite race --noise on --conditions C` (seed 0, the noise
track, 1 run per track and start, the ovals 10) and writes docs/results/race/<name>_<conditions>.json
and .md; then docs/results/race/summary.md gathers Finish % / lap time / average speed per group from
every JSON there.
A policy file that does not exist is skipped with a note (models/td3_race.onnx before it ships).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "results" / "race"
POLICIES = ("pursuit", "pursuit-race", "models/td3.onnx", "models/td3_noise.onnx", "models/dqn.onnx",
            "models/dqn_noise.onnx", "models/td3_race.onnx")
LABELS = {"pursuit": "pursuit (0.425 m/s)", "pursuit-race": "pursuit-race (tuned)"}


def stem(policy: str) -> str:
    return Path(policy).stem.replace("-", "_")


def run(policy: str, conditions: str) -> float:
    from offline.learning.evaluate import evaluate, markdown

    t0 = time.perf_counter()
    result = evaluate(policy, suites=["race"], tracks=[], noise="on", conditions=conditions)
    seconds = time.perf_counter() - t0
    base = OUT / f"{stem(policy)}_{conditions}"
    base.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    base.with_suffix(".md").write_text(markdown(result) + "\n")
    return seconds


def cell(group: dict) -> str:
    lap = "-" if group["lap_time_s"] is None else f"{group['lap_time_s']:.1f}"
    speed = "-" if group["avg_speed_m_s"] is None else f"{group['avg_speed_m_s']:.3f}"
    return f"{group['finish_pct']:.1f} / {lap} / {speed}"


def summary(policies, conditions_list) -> str:
    """One table per condition and track-noise setting: a row per group, a column per policy."""
    lines = []
    for conditions in conditions_list:
        found = [(p, json.loads(f.read_text())) for p in policies
                 if (f := OUT / f"{stem(p)}_{conditions}.json").is_file()]
        if not found:
            continue
        groups = list(found[0][1]["suites"]["race"]["groups"])
        head = "| group (episodes) | " + " | ".join(LABELS.get(p, Path(p).stem) for p, _ in found) + " |"
        lines += [f"Conditions {conditions}: Finish % / lap time s / average speed m/s", "", head,
                  "|" + "---|" * (head.count("|") - 1)]
        for name in groups:
            episodes = found[0][1]["suites"]["race"]["groups"][name]["episodes"]
            cells = [cell(data["suites"]["race"]["groups"][name]) for _, data in found]
            lines.append(f"| {name} ({episodes}) | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policies", nargs="+", default=list(POLICIES))
    parser.add_argument("--conditions", nargs="+", default=["lab", "ideal"])
    parser.add_argument("--summary-only", action="store_true", help="only rebuild summary.md")
    args = parser.parse_args()
    os.chdir(ROOT)  # the JSON names policy files relative to the repository, as docs/results/*.json do
    OUT.mkdir(parents=True, exist_ok=True)
    if not args.summary_only:
        for conditions in args.conditions:
            for policy in args.policies:
                if policy.endswith(".onnx") and not (ROOT / policy).is_file():
                    print(f"{policy}: not there, skipped", file=sys.stderr)
                    continue
                print(f"{policy} under {conditions}: {run(policy, conditions):.0f} s", file=sys.stderr)
    text = summary(POLICIES, ("lab", "ideal"))
    (OUT / "summary.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
