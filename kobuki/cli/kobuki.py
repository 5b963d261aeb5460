"""`racer kobuki`: emulate a base, or talk to one (info, monitor, stop, drive)."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time

from kobuki import protocol as p
from kobuki.driver import KobukiDriver, open_serial
from kobuki.errors import KobukiError

DEFAULT_PORT = "/dev/kobuki"
ANSWER_TIMEOUT_S = 2.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    emulate = actions.add_parser("emulate", help="run a virtual Kobuki on a pseudo-terminal until stopped")
    emulate.add_argument(
        "--link", metavar="PATH", help="make PATH a symlink to the pty (kept across reconnects)"
    )
    limits = emulate.add_mutually_exclusive_group()
    limits.add_argument(
        "--no-accel-limits", action="store_true",
        help="the default: the wheels take each command at once, as the base's firmware (the host's "
        "driver limits acceleration, as kobuki_core's)",
    )
    limits.add_argument(
        "--accel-limits", action="store_true",
        help="limit the wheels' acceleration as kobuki_core would, for a host that does not",
    )
    emulate.set_defaults(handler=_emulate)

    info = _with_port(actions, "info", "print hardware and firmware versions, UDID and battery")
    info.set_defaults(handler=_info)

    monitor = _with_port(actions, "monitor", "print decoded feedback, one line per packet")
    monitor.add_argument("--count", type=int, metavar="N", help="exit after N packets")
    monitor.add_argument(
        "--json", action="store_true", help="one JSON object per packet, keyed by sub-payload"
    )
    monitor.set_defaults(handler=_monitor)

    stop = _with_port(actions, "stop", "send zero velocity (several times) and exit")
    stop.add_argument("--repeat", type=int, default=5, help="how many zero commands, 20 ms apart (default 5)")
    stop.set_defaults(handler=_stop)

    drive = _with_port(actions, "drive", "drive at (v, w) for some seconds, then stop")
    drive.add_argument("--v", type=float, required=True, metavar="M_PER_S", help="linear velocity, m/s")
    drive.add_argument("--w", type=float, default=0.0, metavar="RAD_PER_S", help="angular velocity, rad/s")
    drive.add_argument("--seconds", type=float, required=True, metavar="S", help="how long to drive")
    drive.set_defaults(handler=_drive)


def _with_port(actions, name: str, help_text: str) -> argparse.ArgumentParser:
    """An action that talks to a base: it takes --port."""
    action = actions.add_parser(name, help=help_text, description=help_text)
    action.add_argument("--port", default=DEFAULT_PORT, help=f"serial port (default {DEFAULT_PORT})")
    return action


def run(args: argparse.Namespace) -> int:
    return args.handler(args)


def _emulate(args: argparse.Namespace) -> int:
    from kobuki.emulator import KobukiEmulator

    stopped = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stopped.set())
    with KobukiEmulator(link=args.link, accel_limits=args.accel_limits) as emulator:
        print(emulator.path, flush=True)
        stopped.wait()
    return 0


def _info(args: argparse.Namespace) -> int:
    with KobukiDriver(args.port, connect_timeout_s=ANSWER_TIMEOUT_S) as driver:
        deadline = time.monotonic() + ANSWER_TIMEOUT_S
        while driver.latest("basic_sensor_data") is None:
            if time.monotonic() > deadline:
                raise KobukiError(f"the Kobuki on {args.port} answered but sends no sensor data")
            time.sleep(0.01)
        hardware = driver.latest("hardware_version")
        udid = driver.latest("unique_device_id")
        basic = driver.latest("basic_sensor_data")[0]
        print(f"port:     {args.port}")
        print(f"hardware: {hardware[0].text if hardware else 'unknown'}")
        print(f"firmware: {driver.latest('firmware_version')[0].text}")
        print(f"udid:     {udid[0].text if udid else 'unknown'}")
        print(f"battery:  {basic.battery_v:.1f} V ({basic.battery_percent:.0f} %)")
    return 0


def _describe(records: dict[str, p.Record]) -> str:
    parts = []
    for name, record in records.items():
        values = " ".join(f"{key}={_short(value)}" for key, value in record.as_dict().items())
        parts.append(f"{name}: {values}")
    return " | ".join(parts)


def _short(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _monitor(args: argparse.Namespace) -> int:
    port = open_serial(args.port)
    parser = p.StreamParser()
    printed = 0
    try:
        port.write(p.encode(p.RequestExtra(p.RequestExtra.ALL)))  # the versions show up once too
        last_packet = time.monotonic()
        while args.count is None or printed < args.count:
            payloads = parser.feed(port.read(port.in_waiting or 1))
            now = time.monotonic()
            if not payloads and now - last_packet > ANSWER_TIMEOUT_S:
                raise KobukiError(f"no valid packet from {args.port} for {ANSWER_TIMEOUT_S:g} s")
            for payload in payloads:
                last_packet = now
                records = p.decode_feedback(payload)
                if args.json:
                    line = json.dumps({name: record.as_dict() for name, record in records.items()})
                else:
                    line = _describe(records)
                print(line, flush=True)
                printed += 1
                if args.count is not None and printed >= args.count:
                    break
    except BrokenPipeError:  # the reader went away (e.g. `| head`): that is the end, not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except OSError as exc:
        raise KobukiError(f"lost {args.port}: {exc}") from None
    finally:
        port.close()
    return 0


def _stop(args: argparse.Namespace) -> int:
    port = open_serial(args.port)
    try:
        for _ in range(max(1, args.repeat)):
            port.write(p.encode(p.BaseControl(0, 0)))
            port.flush()
            time.sleep(0.02)
    except OSError as exc:
        raise KobukiError(f"could not send zero velocity to {args.port}: {exc}") from None
    finally:
        port.close()
    print(f"sent zero velocity to {args.port}")
    return 0


def _drive(args: argparse.Namespace) -> int:
    if args.seconds < 0:
        raise KobukiError("--seconds must be >= 0")
    with KobukiDriver(args.port, connect_timeout_s=ANSWER_TIMEOUT_S) as driver:
        end = time.monotonic() + args.seconds
        try:
            while time.monotonic() < end:
                driver.set_velocity(args.v, args.w)
                time.sleep(min(0.05, max(0.0, end - time.monotonic())))
        finally:
            driver.stop()
        x, y, theta, _, _ = driver.odometry
        speed, radius = driver.last_command
        print(f"drove {args.seconds:g} s at v={args.v:g} m/s w={args.w:g} rad/s; stopped ({speed}, {radius})")
        print(f"odometry: x={x:.3f} m y={y:.3f} m theta={theta:.3f} rad")
    return 0
