"""Drill: the daemon process is killed with SIGKILL while driving; `racer kobuki stop` (the service's
ExecStopPost) zeroes the base, and the field log survives.

The base is the Kobuki emulator on a pty in this process, in real time, behind a stable link as udev's
/dev/kobuki; the daemon is `racer onboard` in a subprocess with a replay camera of rendered frames of
the track's start.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import cv2

from kobuki.emulator import KobukiEmulator
from offline.world.render import TrackRenderer
from offline.world.track import build_track
from onboard.camera.intrinsics import D435_640X480, save_calibration
from onboard.daemon.fieldlog import find_logs, read_log

RACER = [sys.executable, "-m", "onboard.cli"]


def wait_for(condition, timeout_s: float = 20.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.02)


def moving_cycles(log_dir) -> int:
    logs = find_logs([log_dir]) if log_dir.is_dir() else []
    if not logs:
        return 0
    return sum(1 for c in read_log(logs[0]).cycles if c.command[0] > 0)


def test_sigkill_then_racer_kobuki_stop_zeroes_the_base(tmp_path):
    track = build_track("0x30")
    frame = TrackRenderer(track, D435_640X480).render(track.start_pose("C"))
    frames = tmp_path / "frames"
    frames.mkdir()
    cv2.imwrite(str(frames / "frame-0000.png"), frame)
    for i in range(1, 900):  # 30 s at 30 fps: the same view, as if the robot were held in place
        os.symlink(frames / "frame-0000.png", frames / f"frame-{i:04d}.png")
    calibration = tmp_path / "calibration.json"
    save_calibration(D435_640X480, calibration)
    config = tmp_path / "racer.toml"
    config.write_text("[camera]\noptions = { fps = 30.0 }\n")
    logs = tmp_path / "logs"

    with KobukiEmulator(link=str(tmp_path / "kobuki")) as base:
        daemon = subprocess.Popen(
            [*RACER, "onboard", "--config", str(config), "--policy", "pursuit",
             "--camera", f"replay:{frames}", "--calibration", str(calibration), "--port", base.path,
             "--log-dir", str(logs), "--track", "0x30", "--start", "C", "--autostart"],
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )
        try:
            wait_for(lambda: moving_cycles(logs) >= 5 or daemon.poll() is not None,
                     what="the daemon to drive")
            assert daemon.poll() is None, daemon.stderr.read().decode()
            assert base.commanded[0] > 0
            daemon.send_signal(signal.SIGKILL)
            daemon.wait(timeout=10)
        finally:
            if daemon.poll() is None:
                daemon.kill()
            daemon.stderr.close()
        # Nobody refreshes the command, and the firmware has no timeout: the base keeps driving.
        time.sleep(0.3)
        assert base.commanded[0] > 0
        stop = subprocess.run([*RACER, "kobuki", "stop", "--port", base.path], capture_output=True, text=True,
                              timeout=30)
        assert stop.returncode == 0, stop.stderr
        wait_for(lambda: base.velocity == (0.0, 0.0), what="the wheels to stop")
        assert base.commanded == (0, 0)

    (log_path,) = find_logs([logs])
    log = read_log(log_path)
    assert log.footer is None and any("killed" in w for w in log.warnings)
    assert len(log.cycles) >= 5 and log.header["track"]["label"] == "0x30"
