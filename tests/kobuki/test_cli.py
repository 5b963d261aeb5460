"""`racer kobuki` as a user runs it: subprocesses against the emulator."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from kobuki import protocol as p
from kobuki.emulator import KobukiEmulator


def racer(*args: str, timeout_s: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "onboard.cli", "kobuki", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


@pytest.fixture
def emulator(tmp_path):
    with KobukiEmulator(link=str(tmp_path / "kobuki")) as emu:
        yield emu


def assert_one_line_error(result: subprocess.CompletedProcess, pattern: str) -> None:
    assert result.returncode != 0
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("racer kobuki: error: ")
    assert pattern in lines[0]


def test_emulate_prints_its_port_first_and_stops_on_sigterm(tmp_path):
    link = tmp_path / "kobuki"
    process = subprocess.Popen(
        [sys.executable, "-m", "onboard.cli", "kobuki", "emulate", "--link", str(link)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout.readline().strip() == str(link)
        assert os.path.islink(link) and os.path.exists(link)
        info = racer("info", "--port", str(link))
        assert info.returncode == 0, info.stderr
        assert "firmware: 1.2.0" in info.stdout and "hardware: 1.0.4" in info.stdout
        assert "battery:  16.2 V" in info.stdout and "udid:" in info.stdout
    finally:
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=10) == 0
    assert not os.path.lexists(link)


def test_monitor_json_prints_one_object_per_packet(emulator):
    result = racer("monitor", "--port", emulator.path, "--count", "6", "--json")
    assert result.returncode == 0, result.stderr
    objects = [json.loads(line) for line in result.stdout.splitlines()]
    assert len(objects) == 6
    assert all(set(obj) <= set(p.FEEDBACK_NAMES) and obj for obj in objects)
    stream = [obj for obj in objects if "basic_sensor_data" in obj]
    assert len(stream) >= 5
    basic = stream[-1]["basic_sensor_data"]
    assert {"timestamp_ms", "bumper", "left_encoder", "battery_v"} <= set(basic)
    assert basic["battery_v"] == pytest.approx(emulator.battery_v)
    assert len(stream[-1]["raw_gyro"]["samples"]) in (2, 3)


def test_monitor_text(emulator):
    emulator.set_bumper(0x02)
    result = racer("monitor", "--port", emulator.path, "--count", "3")
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 3
    assert any("basic_sensor_data:" in line and "bumper=2" in line for line in lines)


def test_drive_then_stop(emulator):
    result = racer("drive", "--port", emulator.path, "--v", "0.2", "--w", "0.0", "--seconds", "0.6")
    assert result.returncode == 0, result.stderr
    assert "stopped (0, 0)" in result.stdout
    assert emulator.commanded == (0, 0)
    assert emulator.pose[0] > 0.01


def test_stop_zeroes_a_moving_base(emulator):
    host = os.open(emulator.path, os.O_RDWR | os.O_NOCTTY)
    try:
        os.write(host, p.encode(p.BaseControl(300, 0)))
        deadline = time.monotonic() + 5
        while emulator.commanded != (300, 0) and time.monotonic() < deadline:
            time.sleep(0.005)
        assert emulator.commanded == (300, 0)
        result = racer("stop", "--port", emulator.path)
        assert result.returncode == 0, result.stderr
        assert emulator.commanded == (0, 0)
    finally:
        os.close(host)


def test_errors_are_one_line(tmp_path):
    missing = str(tmp_path / "no-such-port")
    for action in (["info"], ["monitor"], ["stop"], ["drive", "--v", "0.1", "--seconds", "1"]):
        assert_one_line_error(racer(*action, "--port", missing), "no device at")
    regular_file = tmp_path / "a-file"
    regular_file.write_text("keep me")
    assert_one_line_error(racer("emulate", "--link", str(regular_file)), "is not a symlink")
    assert regular_file.read_text() == "keep me"
    assert_one_line_error(
        racer("emulate", "--link", str(tmp_path / "no-dir" / "kobuki")), "cannot make the link"
    )
    master, slave = os.openpty()  # a port where nothing answers
    try:
        assert_one_line_error(racer("info", "--port", os.ttyname(slave)), "no answer from a Kobuki")
    finally:
        os.close(master)
        os.close(slave)
