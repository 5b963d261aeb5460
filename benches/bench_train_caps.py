"""CAPS smoothness regularisation on and off: the same fast-preset TD3 run twice, then the segments table.

    python benches/bench_train_caps.py [EPISODES]    (default 1500 episodes per run)

Prints, per run, the training wall / CPU time and, on the 169 segment tracks (no track noise, then the
d435 camera with detection noise 0.05 and dropout 0.2), finish %, jitter (mean |delta w| per step,
rad/s) and mean deviation from the centre line.
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from offline.learning.evaluate import EvaluationSetting, evaluate
from offline.learning.export import export_checkpoint
from offline.learning.train import train

RUNS = {"CAPS on (fast preset)": {}, "CAPS off": {"caps_temporal": 0.0, "caps_spatial": 0.0}}
CONDITIONS = {"paper camera": EvaluationSetting(),
              "d435, noise 0.05, dropout 0.2": EvaluationSetting("d435", 0.05, 0.2)}


def main(episodes: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        for name, overrides in RUNS.items():
            out = Path(tmp) / name.split()[1]
            checkpoint = train("td3", episodes=episodes, out=out, progress=False, overrides=overrides)
            policy = export_checkpoint(out / "checkpoint.pt", out / "policy.onnx")
            print(f"{name}: {checkpoint['episodes']} episodes in {checkpoint['wall_time_s'] / 60:.1f} min "
                  f"({checkpoint['cpu_time_s'] / 60:.1f} CPU min)")
            for label, condition in CONDITIONS.items():
                result = evaluate(str(policy), suites=["segments"], tracks=[], noise="off",
                                  condition=condition)
                g = result["suites"]["segments"]["groups"]["no-noise track"]
                print(f"  segments, {label}: finish {g['finish_pct']:.2f} %, jitter {g['jitter']:.4f} rad/s, "
                      f"deviation {g['deviation']:.3f} units")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1500)
