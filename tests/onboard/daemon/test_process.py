"""`racer onboard` as a process, as systemd runs it: signals, a kill, and refusals before any motion.

The daemon runs in a subprocess on real time with a replay camera (rendered frames played at 30 fps)
and talks to the Kobuki emulator on a pty owned by the test.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import cv2
import pytest
from daemon_rig import wait_for

from onboard.camera.intrinsics import D435_640X480, Intrinsics, save_calibration
from onboard.daemon.fieldlog import find_logs, read_log

REPLAY_FRAMES = 300  # 10 s at 30 fps: longer than any test needs


@pytest.fixture
def setup(tmp_path, scenes):
    """A replay directory of the start-line scene, a calibration file and a configuration file."""
    frames = tmp_path / "frames"
    frames.mkdir()
    first = frames / "f0000.png"
    cv2.imwrite(str(first), scenes["pair"])
    for i in range(1, REPLAY_FRAMES):
        (frames / f"f{i:04d}.png").symlink_to(first)
    calibration = tmp_path / "d435.json"
    save_calibration(D435_640X480, calibration)
    config = tmp_path / "racer.toml"
    config.write_text(
        f'[camera]\nuri = "replay:{frames}"\ncalibration = "{calibration}"\n'
        "[camera.options]\nfps = 30\n"
        '[run]\ntrack = "straight"\nstart = "C"\npairs = 15\n'
    )
    return tmp_path, config


def start_daemon(config, emulator, log_dir, *extra):
    command = [sys.executable, "-m", "onboard.cli", "onboard", "--config", str(config)]
    command += ["--port", emulator.path, "--log-dir", str(log_dir), *extra]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    env.pop("NOTIFY_SOCKET", None)
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def cycles_logged(log_dir) -> int:
    paths = find_logs([log_dir]) if log_dir.exists() else []
    return sum(1 for line in paths[0].read_text().splitlines() if '"type":"cycle"' in line) if paths else 0


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_zeroes_the_base_writes_the_footer_and_exits_0(setup, emulator, signum):
    tmp_path, config = setup
    log_dir = tmp_path / "logs"
    process = start_daemon(config, emulator, log_dir, "--autostart")
    try:
        assert wait_for(lambda: cycles_logged(log_dir) >= 3 or process.poll() is not None, timeout_s=30)
        assert wait_for(lambda: emulator.commanded[0] > 0)  # driving
        process.send_signal(signum)
        out, err = process.communicate(timeout=15)
    finally:
        process.kill()
    assert process.returncode == 0, err
    (path,) = find_logs([log_dir])
    log = read_log(path)
    assert log.footer["stop_reason"] == "shutdown" and len(log.cycles) >= 3
    assert all(c.safety.move for c in log.cycles)
    assert wait_for(lambda: emulator.commanded == (0, 0))
    assert "stops: shutdown" in err


def test_a_killed_daemon_leaves_a_readable_log(setup, emulator):
    tmp_path, config = setup
    log_dir = tmp_path / "logs"
    process = start_daemon(config, emulator, log_dir, "--autostart")
    try:
        assert wait_for(lambda: cycles_logged(log_dir) >= 3 or process.poll() is not None, timeout_s=30)
        process.send_signal(signal.SIGKILL)
        process.communicate(timeout=15)
    finally:
        process.kill()
    (path,) = find_logs([log_dir])
    log = read_log(path)
    assert log.footer is None and len(log.cycles) >= 3
    assert log.header["track"] == {"label": "straight", "start": "C", "pairs": 15, "spec": None}
    assert any("no footer" in w for w in log.warnings)
    assert [c.i for c in log.cycles] == list(range(1, len(log.cycles) + 1))


def bad_policy_file(tmp_path):
    path = tmp_path / "broken.onnx"
    path.write_bytes(b"not an onnx model")
    return ["--policy", str(path)]


def bad_config_value(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('[drive]\nspeed_scale = "fast"\n')
    return ["--config", str(path)]


def bad_calibration(tmp_path):
    path = tmp_path / "calibration.json"
    path.write_text('{"width": 640}')
    return ["--calibration", str(path)]


@pytest.mark.parametrize(
    "make_args, needle",
    [
        (lambda t: ["--policy", str(t / "missing.onnx")], "missing.onnx"),
        (bad_policy_file, "broken.onnx"),
        (bad_config_value, "drive.speed_scale"),
        (bad_calibration, "calibration.json"),
    ],
)
def test_a_bad_policy_config_or_calibration_exits_2_before_anything_is_commanded(
    setup, emulator, make_args, needle
):
    tmp_path, config = setup
    args = make_args(tmp_path)
    if args[0] == "--config":
        config = args[1]
        args = []
    process = start_daemon(config, emulator, tmp_path / "logs", "--autostart", *args)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("racer onboard: error: ") and needle in lines[0], err
    time.sleep(0.2)  # the emulator reads its pty every 20 ms: anything written would have arrived
    assert emulator.commands_received == 0
    assert not (tmp_path / "logs").exists()


def test_frames_of_another_size_than_the_calibration_exit_2_before_the_first_run(setup, emulator):
    tmp_path, config = setup
    calibration = tmp_path / "d435-848.json"
    save_calibration(Intrinsics.pinhole(848, 480, fx=612.4, fy=610.7, cx=424.0, cy=240.0), calibration)
    args = ["--autostart", "--calibration", str(calibration)]
    process = start_daemon(config, emulator, tmp_path / "logs", *args)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("racer onboard: error: "), err
    assert "frames are 640x480 but the calibration is for 848x480" in lines[0]
    time.sleep(0.2)  # the emulator reads its pty every 20 ms: anything written would have arrived
    assert emulator.commanded == (0, 0) and emulator.pose == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    assert not (tmp_path / "logs").exists()
