"""`racer onboard`: run the robot daemon (camera -> policy -> Kobuki at 5 Hz), as systemd does.

Start-up order is the safety order: configuration, policy and calibration are checked first (a bad one
exits 2 with one line), then the camera opens, and only then the Kobuki; nothing moves before the
run is armed (button B0, or --autostart). SIGTERM and SIGINT zero the base, write the log's footer
and exit 0.
"""

from __future__ import annotations

import argparse
import logging
import signal
import sys

from onboard.config import load_config


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--config", metavar="FILE", help="TOML configuration (systemd/racer.toml.example)")
    add("--policy", metavar="P", help="ONNX policy file or 'pursuit' [policy.path]")
    add("--camera", metavar="URI", help="v4l2:DEV, v4l2:auto, realsense[:FILE.db3], replay:PATH [camera.uri]")
    add("--port", metavar="P", help="Kobuki serial port [kobuki.port, /dev/kobuki]")
    add("--calibration", metavar="FILE", help="camera intrinsics file [camera.calibration]")
    add("--log-dir", metavar="DIR", help="field-log directory [log.dir, $LOGS_DIRECTORY]")
    add("--track", metavar="LABEL", help="track label for the report, e.g. left [run.track]")
    add("--start", choices=("L", "C", "R"), help="start position [run.start]")
    add("--pairs", type=int, metavar="N", help="marker pairs of the track [run.pairs]")
    add("--track-spec", metavar="SPEC", help="the track's sim spec [run.track_spec]")
    add("--finish", choices=("seen", "line"), help="finish at the marker's sight or the line [run.finish]")
    add("--speed-scale", type=float, metavar="S", help="deployment/training speed [drive.speed_scale]")
    add("--autostart", action="store_true", default=None, help="arm the first run at once [run.autostart]")
    add("--once", action="store_true", default=None, help="exit when the first run ends [run.once]")
    add("--max-cycles", type=int, metavar="N", help="exit after N control cycles [run.max_cycles]")


def _config(args: argparse.Namespace):
    """The configuration file's keys with the flags that were given on top."""
    return load_config(
        args.config,
        {
            "policy.path": args.policy,
            "camera.uri": args.camera,
            "camera.calibration": args.calibration,
            "kobuki.port": args.port,
            "log.dir": args.log_dir,
            "run.track": args.track,
            "run.start": args.start,
            "run.pairs": args.pairs,
            "run.track_spec": args.track_spec,
            "run.finish": args.finish,
            "drive.speed_scale": args.speed_scale,
            "run.autostart": args.autostart,
            "run.once": args.once,
            "run.max_cycles": args.max_cycles,
        },
    )


def run(args: argparse.Namespace) -> int:
    config = _config(args)
    logging.basicConfig(
        level=config.log.level.upper(), stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s"
    )

    from kobuki.driver import KobukiDriver
    from onboard.camera.intrinsics import load_calibration
    from onboard.camera.uri import open_camera
    from onboard.control.policy import load_policy
    from onboard.daemon.loop import Daemon
    from onboard.daemon.notify import Notifier
    from onboard.daemon.speeds import DeploymentSpeeds
    from onboard.errors import ConfigError
    from onboard.perception.detect import build_detector

    policy = load_policy(config.policy.path)
    speeds = DeploymentSpeeds.from_contract(policy.contract, config.drive)
    calibration = load_calibration(config.camera.calibration) if config.camera.calibration else None
    notifier = Notifier.from_environment()

    daemon: Daemon | None = None
    stop_reason: list[str] = []

    def on_signal(signum, _frame):
        name = signal.Signals(signum).name
        stop_reason.append(name)
        if daemon is not None:
            daemon.request_stop("shutdown")

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    camera = open_camera(config.camera.uri, **{"realtime": True, **config.camera.options})
    try:
        intrinsics = calibration or camera.intrinsics
        if intrinsics is None:
            raise ConfigError(f"{config.camera.uri} has no intrinsics of its own: set camera.calibration")
        detector = build_detector(config, intrinsics, speeds.unit_length_m)
        with KobukiDriver(config.kobuki.port) as driver:
            daemon = Daemon(
                config, camera=camera, detector=detector, policy=policy, driver=driver, notifier=notifier
            )
            if stop_reason:  # a signal arrived while the devices were opening
                daemon.request_stop("shutdown")
            result = daemon.run()
    finally:
        camera.close()
        notifier.close()
    reasons = ", ".join(result.stop_reasons) or "none"
    sys.stderr.write(
        f"racer onboard: {result.cycles} cycles, {result.runs} run(s) (stops: {reasons}), "
        f"{result.deadline_misses} deadline misses\n"
    )
    return 0

