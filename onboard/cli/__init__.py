"""The `racer` command: one entry point, a subcommand per job.

Each subcommand lives in its own module exposing ``add_arguments(parser)`` and ``run(args) -> int``.
Modules are imported only when their subcommand is chosen, so the robot's install (the ``onboard``
extra, no torch) runs every onboard subcommand, and an offline subcommand says which extra it needs.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, extra it needs, one-line help)
COMMANDS: dict[str, tuple[str, str, str]] = {
    "kobuki": ("kobuki.cli.kobuki", "onboard", "talk to a Kobuki base: emulate, info, monitor, stop, drive"),
    "onboard": ("onboard.cli.onboard", "onboard", "run the robot daemon: camera -> policy -> Kobuki at 5 Hz"),
    "detect": ("onboard.cli.detect", "onboard", "detect ArUco markers from a camera and print the state"),
    "calibrate": ("onboard.cli.calibrate", "onboard", "camera intrinsics from a ChArUco board"),
    "record": ("onboard.cli.record", "onboard", "record a camera session as a RealSense recording (.db3)"),
    "markers": ("offline.cli.markers", "offline", "printable marker sheets (PNG and PDF) at true size"),
    "report": ("offline.cli.report", "offline", "the paper's real-world table from field-evaluation logs"),
    "track": ("offline.cli.track", "offline", "show a track spec as a top-down picture"),
    "render": ("offline.cli.render", "offline", "render a camera frame of a track from a robot pose"),
    "train": ("offline.cli.train", "offline", "train a DQN or TD3 policy in the simulator"),
    "export": ("offline.cli.export", "offline", "export a checkpoint to an ONNX policy with its contract"),
    "evaluate": (
        "offline.cli.evaluate", "offline", "the paper's simulated tables for a policy or the baseline"
    ),
    "sweep": ("offline.cli.sweep", "sweep", "many trainings on Ray (a study), and statistics across seeds"),
    "sil": ("offline.cli.sil", "offline", "software in the loop: the onboard daemon races the simulator"),
    "demo": (
        "offline.cli.demo", "offline", "one oval lap in software in the loop with the shipped TD3 policy"
    ),
}


def _load(name: str):
    module, extra, _ = COMMANDS[name]
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.split(".")[0] in ("kobuki", "onboard", "offline"):
            raise
        sys.stderr.write(
            f"racer {name}: needs the '{extra}' extra ({exc.name} is missing): "
            f"pip install 'aruco-racer[{extra}]'\n"
        )
        raise SystemExit(3) from None


def build_parser(chosen: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="racer", description="aruco-racer: learn to race an ArUco track, then drive the robot."
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, (_, _, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = _load(name)
            module.add_arguments(p)
            p.set_defaults(func=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from kobuki.errors import KobukiError
    from onboard.errors import RacerError

    argv = sys.argv[1:] if argv is None else list(argv)
    chosen = argv[0] if argv and argv[0] in COMMANDS else None
    args = build_parser(chosen).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (RacerError, KobukiError) as exc:
        sys.stderr.write(f"racer {args.command}: error: {exc}\n")
        return getattr(exc, "exit_code", 1)
    except KeyboardInterrupt:
        sys.stderr.write(f"racer {args.command}: interrupted\n")
        return 130
