"""Which part of `bright` crashes models/td3.onnx in the software in the loop: glare or over-exposure.

    python benches/bench_sil_bright_glare.py

The five protocol runs that crashed under `bright` in docs/results/conditions/sil-td3-bright-fast.json
made with 3 runs per track and start (left from L, C and R with seed 0, right from R with seeds 0 and
1; run i of `racer sil --runs N --noise` has track-noise and conditions seed i), alone, under bright,
bright without glare and bright at the
lab's light (light 1, which also weakens the glare, whose strength follows the signal). Each run's
other draws are the same (a fixed range still takes its number from the generator). Prints each run.
The variants are registered for this process only; they are not conditions of the project.
"""

from __future__ import annotations

import dataclasses
import tempfile

from offline.sil import session as sil
from offline.world import conditions as named

VARIANTS = {
    "bright": named.BRIGHT,
    "bright, no glare": dataclasses.replace(named.BRIGHT, name="bright-no-glare", glare=(0.0, 0.0)),
    "bright at the lab's light": dataclasses.replace(named.BRIGHT, name="bright-lab-light", light=(1.0, 1.0)),
}
RUNS = (("left", "L", 0), ("left", "C", 0), ("left", "R", 0), ("right", "R", 0), ("right", "R", 1))


def main() -> None:
    for label, variant in VARIANTS.items():
        named.CONDITIONS[variant.name] = variant
        for spec, start, seed in RUNS:
            with tempfile.TemporaryDirectory() as logs:
                result = sil.run_once("models/td3.onnx", spec, start, log_dir=logs, noise=True, seed=seed,
                                      conditions=variant.name, conditions_seed=seed)
            print(f"{label}: seed {seed}: {sil.describe(result)}; hand-over timeouts "
                  f"{result.handover_timeouts}", flush=True)


if __name__ == "__main__":
    main()
