"""The simulator's side of a committed software-in-the-loop file again, on the current simulator.

    python benches/sim_on_sil_episodes.py docs/results/conditions/sil-td3-bright-fast.json [POLICY]

Reads the runs of a `racer sil --compare-sim` file made by benches/results_by_condition.py (its
tracks, starts, conditions and track noise; POLICY defaults to the one in its command) and runs the
simulator on the same episodes as `--compare-sim` does (offline/sil/compare.py, seed 0, the d435
camera preset), without running the software in the loop again. Prints the SIL's finishes per track
and start, both sides' Finish % per track and in all (gap = SIL - simulator), and the rows as JSON.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

from offline.sil.compare import compare_with_simulator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sil_file", type=Path)
    parser.add_argument("policy", nargs="?", help="an ONNX file or pursuit (default: the file's)")
    args = parser.parse_args()
    made = json.loads(args.sil_file.read_text())
    argv = made["generated"]["argv"]
    runs = [SimpleNamespace(spec=r["spec"], start=r["start"], finished=r["finished"], progress=r["progress"],
                            log_path=None) for r in made["runs_detail"]]
    rows = compare_with_simulator(args.policy or argv[1], runs, noise="--noise" in argv, camera="d435",
                                  seed=0, max_cycles=None, conditions=made["conditions"],
                                  speed_scale=float(made["speed_scale"]))
    sil = Counter(f"{r.spec} {r.start}" for r in runs if r.finished)
    print("SIL finishes per track and start:", dict(sorted(sil.items())))
    for row in rows:
        gap = row["sil_finish_pct"] - row["sim_finish_pct"]
        print(f"{row['track']:>9}: {row['runs']} runs, SIL {row['sil_finish_pct']:.2f} %, "
              f"simulator {row['sim_finish_pct']:.2f} %, gap {gap:+.2f}")
    print(json.dumps(rows))


if __name__ == "__main__":
    main()
