"""`racer evaluate`: the paper's simulated tables for a policy file or the pursuit baseline."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from offline.learning.evaluate import NOISE_SETTINGS, EvaluationSetting, evaluate, markdown, suite_names
from offline.tools.arguments import accept_track_specs
from onboard.daemon.speeds import episode_cycles
from onboard.errors import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    accept_track_specs(parser)
    parser.add_argument("policy", help="an ONNX policy file, or 'pursuit' / 'pursuit-race' for a baseline")
    parser.add_argument("--suite", action="append", default=[], metavar="NAME[,NAME]",
                        help="segments, oval, stress, race or all (segments + oval + stress); repeatable, "
                             "or a comma list; default: all, or none when --track is given")
    parser.add_argument("--track", action="append", default=[], metavar="SPEC",
                        help="also evaluate this track spec from every start (repeatable)")
    parser.add_argument("--noise", choices=tuple(NOISE_SETTINGS), default="both",
                        help="track noise: off, on or both (default both)")
    parser.add_argument("--camera", default="paper", help="camera preset (paper, d435)")
    parser.add_argument("--detection-noise", type=float, metavar="REL",
                        help="std of detected x and z per unit of distance, e.g. 0.05 (default: preset's)")
    parser.add_argument("--dropout", type=float, metavar="P",
                        help="probability that a visible marker is not detected (default: the preset's)")
    parser.add_argument("--conditions", default="ideal", metavar="NAME",
                        help="world conditions: ideal (default), lab, dim, bright or random "
                             "(docs/conditions.md)")
    parser.add_argument("--speed-scale", type=float, default=1.0, metavar="S",
                        help="v and w x S, as the robot's drive.speed_scale (default 1: the training speed)")
    parser.add_argument("--width", type=float, default=2.0, help="track width, units (default 2)")
    parser.add_argument("--runs", type=int, metavar="N",
                        help="runs per track and start (default: segments 1, oval 30, stress 3, "
                             "race 1 (its ovals x10), track 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the whole evaluation (default 0)")
    parser.add_argument("--max-steps", type=int, metavar="N",
                        help="episode step limit (default 2000 / speed scale: 2000 at the training speed)")
    parser.add_argument("--json", type=Path, metavar="OUT", help="write the results as JSON")
    parser.add_argument("--markdown", type=Path, metavar="OUT", help="write the tables as markdown")


def run(args: argparse.Namespace) -> int:
    from offline.world.conditions import conditions

    conditions(args.conditions)  # an unknown name fails before anything runs
    if not 0.0 < args.speed_scale <= 2.0:
        raise ConfigError(f"--speed-scale must lie in (0, 2], as drive.speed_scale, got {args.speed_scale}")
    if args.runs is not None and args.runs < 1:
        raise ConfigError("--runs must be at least 1")
    for name, value in (("--detection-noise", args.detection_noise), ("--dropout", args.dropout)):
        if value is not None and not 0 <= value < 1:
            raise ConfigError(f"{name} must lie in [0, 1), got {value}")
    suites = suite_names(args.suite or ([] if args.track else ["all"]))
    if args.track:
        from offline.world.track import parse_spec

        for spec in args.track:
            parse_spec(spec)  # a bad spec fails before anything runs
        suites.append("track")
    condition = EvaluationSetting(args.camera, args.detection_noise, args.dropout, args.width)
    max_steps = args.max_steps or episode_cycles(args.speed_scale)
    result = evaluate(args.policy, suites=suites, tracks=args.track, noise=args.noise, condition=condition,
                      runs=args.runs, seed=args.seed, max_steps=max_steps, conditions=args.conditions,
                      speed_scale=args.speed_scale)
    text = markdown(result)
    print(text)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(text + "\n")
    return 0
