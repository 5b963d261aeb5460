"""Wall time of a study of N seeds run two trials at a time against one after another, on a local Ray.

    python benches/bench_sweep_parallel.py [--seeds 10] [--episodes 250] [--suites segments]

Both runs train, export and evaluate the same trials (fast TD3, one seed each) into fresh folders; the
ratio is parallel / sequential wall time (the goal of issue 15: at most about 60 % on a 2-core
machine). The load average before and after says how busy the machine was. docs/sweeps.md cites it.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
import tomllib
from pathlib import Path

from offline.sweep.runner import run_study
from offline.sweep.study import parse_study


def study_text(seeds: int, episodes: int, suites: list[str]) -> str:
    return (f'[train]\nalgo = "td3"\npreset = "fast"\nepisodes = {episodes}\n\n'
            f"[grid]\nseed = {list(range(seeds))}\n\n[evaluate]\nsuites = {suites!r}\n").replace("'", '"')


def timed_run(text: str, out: Path, max_parallel: int) -> float:
    study = parse_study(tomllib.loads(text), out / "study.toml", text)
    started = time.monotonic()
    outcome = run_study(study, out, max_parallel=max_parallel, progress=False)
    if outcome.failed or outcome.done != outcome.trials:
        raise SystemExit(f"{outcome.failed} trials failed: see {out}/trials/*/error.txt")
    return time.monotonic() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10, help="trials of the study (default 10)")
    parser.add_argument("--episodes", type=int, default=250, help="training episodes per trial (default 250)")
    parser.add_argument("--suites", default="segments", help="evaluation suites, comma list")
    args = parser.parse_args()
    text = study_text(args.seeds, args.episodes, args.suites.split(","))
    print(f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}; "
          f"{args.seeds} trials of {args.episodes} episodes, evaluated on {args.suites}; "
          f"load average before {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        sequential = timed_run(text, Path(tmp) / "one", max_parallel=1)
        print(f"one at a time: {sequential:.1f} s ({sequential / args.seeds:.1f} s per trial)")
        parallel = timed_run(text, Path(tmp) / "two", max_parallel=2)
        print(f"two at a time: {parallel:.1f} s ({parallel / args.seeds:.1f} s per trial)")
    print(f"ratio: {100 * parallel / sequential:.0f} % (goal <= 60 %); "
          f"load average after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
