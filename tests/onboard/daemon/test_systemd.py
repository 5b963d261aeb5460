"""The systemd unit and the udev rule: what the issue requires, and `systemd-analyze verify` is quiet."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

SYSTEMD = Path(__file__).resolve().parents[3] / "systemd"
INSTALLED_RACER = "/opt/aruco-racer/.venv/bin/racer"


def directives(text: str) -> dict[str, list[str]]:
    found: dict[str, list[str]] = {}
    for line in text.splitlines():
        line = line.strip()
        if line and not line.startswith(("#", "[")) and "=" in line:
            key, value = line.split("=", 1)
            found.setdefault(key, []).append(value)
    return found


def test_unit_has_the_required_directives():
    unit = directives((SYSTEMD / "racer.service").read_text())
    assert unit["Type"] == ["notify"] and unit["Restart"] == ["on-failure"]
    assert unit["RestartPreventExitStatus"] == ["2"]  # a bad configuration is not retried
    assert float(unit["WatchdogSec"][0]) > 0
    assert any("racer kobuki stop --port /dev/kobuki" in v for v in unit["ExecStopPost"])
    assert unit["LogsDirectory"] == ["racer"] and unit["StateDirectory"] == ["racer"]
    assert set(unit["SupplementaryGroups"][0].split()) == {"dialout", "video"}
    assert unit["DevicePolicy"] == ["closed"]
    assert {"char-ttyUSB rw", "char-video4linux rw"} <= set(unit["DeviceAllow"])
    assert "PrivateDevices" not in unit
    assert "racer onboard" in unit["ExecStart"][0]


def test_udev_rule_matches_the_kobuki_and_sets_the_latency_timer():
    rules = (SYSTEMD / "60-kobuki.rules").read_text()
    for needle in (
        'ATTRS{idVendor}=="0403"',
        'ATTRS{idProduct}=="6001"',
        'ATTRS{serial}=="kobuki*"',
        'SYMLINK+="kobuki"',
        'GROUP="dialout"',
        'ATTR{latency_timer}="1"',
    ):
        assert needle in rules


@pytest.mark.skipif(shutil.which("systemd-analyze") is None, reason="systemd-analyze is not installed")
def test_systemd_analyze_verify_prints_no_warning(tmp_path):
    # verify checks that ExecStart's binary exists: point it at this checkout's racer.
    racer = Path(sys.executable).with_name("racer")
    assert racer.exists()
    unit = tmp_path / "racer.service"
    unit.write_text((SYSTEMD / "racer.service").read_text().replace(INSTALLED_RACER, str(racer)))
    done = subprocess.run(
        ["systemd-analyze", "verify", "--man=no", str(unit)], capture_output=True, text=True, timeout=60
    )
    assert done.stderr.strip() == "" and done.returncode == 0, done.stderr
