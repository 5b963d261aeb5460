"""Which part of the `lab` world costs a policy its finishes: lab with one effect taken out at a time.

    python benches/bench_lab_ablation.py [--policy P ...] [--speed-scale S] [--noise off|on]

The 169 segment tracks from the centre (racer evaluate's segments batch, seed 0) under: ideal; lab; lab
without motion blur (the measured detector sees each frame as if the robot stood still during the
exposure: its light, noise and range stay); lab without latency; lab without kobuki_core's acceleration
limiter; lab without the tape-measure placement error; and lab with the geometric camera (no exposure,
so the simulator's 8-unit clip instead of the measured detector). Prints Finish % and jitter per policy
and variant. The blur-free variant replaces Sight.of_arrays' velocities by zero for the run (a bench
patch, not a world of the project).
"""

from __future__ import annotations

import argparse
import dataclasses
from contextlib import contextmanager
from unittest import mock

from offline.learning import evaluate
from offline.world.conditions import conditions
from offline.world.imaging import detection_model
from onboard.control.policy import load_policy
from onboard.daemon.speeds import episode_cycles

LAB = conditions("lab")
VARIANTS = {
    "ideal": conditions("ideal"),
    "lab": LAB,
    "lab, no blur": LAB,
    "lab, no latency": dataclasses.replace(LAB, name="lab-no-latency", latency_ms=(0.0, 0.0)),
    "lab, no limiter": dataclasses.replace(LAB, name="lab-no-limiter", acceleration_limits=False),
    "lab, no placement error": dataclasses.replace(LAB, name="lab-placed", placement_error_m=(0.0, 0.0),
                                                   placement_error_deg=(0.0, 0.0)),
    "lab, geometric camera": dataclasses.replace(LAB, name="lab-geometric", exposure_ms=(0.0, 0.0)),
}


@contextmanager
def without_blur():
    original = detection_model.Sight.of_arrays.__func__

    def still(cls, exposure_ms, gain, light, v_units_s, w_rad_s, *rest, **options):
        return original(cls, exposure_ms, gain, light, 0.0 * v_units_s, 0.0 * w_rad_s, *rest, **options)

    with mock.patch.object(detection_model.Sight, "of_arrays", classmethod(still)):
        yield


def run(policy, variant: str, scale: float, noise: bool) -> dict:
    episodes = [evaluate.Episode(s, "C") for s in evaluate.segment_specs()]
    args = dict(noise=noise, condition=evaluate.EvaluationSetting(), seed=0, max_steps=episode_cycles(scale),
                conditions=VARIANTS[variant], speed_scale=scale)
    if variant == "lab, no blur":
        with without_blur():
            return evaluate.summarise(evaluate.run_batch(policy, episodes, **args))
    return evaluate.summarise(evaluate.run_batch(policy, episodes, **args))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy", action="append", default=[])
    parser.add_argument("--speed-scale", type=float, default=1.0)
    parser.add_argument("--noise", choices=("off", "on"), default="off")
    args = parser.parse_args()
    print(f"segments (169, centre start), track noise {args.noise}, speed scale {args.speed_scale:g}")
    print("| policy | " + " | ".join(VARIANTS) + " |")
    print("|---|" + "---|" * len(VARIANTS))
    for name in args.policy or ["pursuit", "models/td3.onnx"]:
        policy = load_policy(name)
        cells = []
        for variant in VARIANTS:
            g = run(policy, variant, args.speed_scale, args.noise == "on")
            cells.append(f"{g['finish_pct']:.1f} ({g['jitter']:.3f})")
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    print("cells: Finish % (jitter rad/s per step)")


if __name__ == "__main__":
    main()
