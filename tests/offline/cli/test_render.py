"""`racer render`: the pose argument, the start pose by default, the detector's view beside the truth, and
the command as a subprocess with its one-line error."""

from __future__ import annotations

import argparse
import math
import subprocess
import sys

import cv2
import pytest

from offline.cli.render import parse_pose
from onboard.cli import main


def test_a_pose_in_units_and_radians_or_degrees():
    assert parse_pose("1,-0.5,0.25") == (1.0, -0.5, 0.25)
    assert parse_pose(" 2, 0.3, 90deg") == pytest.approx((2.0, 0.3, math.pi / 2))
    for text in ("1,2", "1,2,north"):
        with pytest.raises(argparse.ArgumentTypeError, match="X,Y,YAW"):
            parse_pose(text)


def test_the_start_pose_frame_and_what_the_detector_sees(tmp_path, capsys):
    out = tmp_path / "frame.png"
    assert main(["render", "-90", "--start", "L", "--out", str(out), "--detect"]) == 0
    text = capsys.readouterr().out
    assert text.startswith(f"wrote {out}: -90 from x=0.000 y=0.500 yaw=0.0 deg")
    assert cv2.imread(str(out)).shape == (480, 640, 3)
    seen = [line for line in text.splitlines() if line.strip().startswith("id")]
    assert seen and all("(true" in line for line in seen)
    assert f"{len(seen)} markers detected" in text


def racer(*args):
    return subprocess.run([sys.executable, "-m", "onboard.cli", *map(str, args)], capture_output=True,
                          text=True, timeout=120)


def test_render_writes_a_frame_the_detector_reads(tmp_path):
    out = tmp_path / "frame.png"
    result = racer("render", "0,-90", "--pose", "1,0.2,-5deg", "--out", out, "--detect")
    assert result.returncode == 0, result.stderr
    image = cv2.imread(str(out))
    assert image.shape == (480, 640, 3)
    assert "markers detected" in result.stdout and "id    7" in result.stdout


def test_render_bad_output_is_one_line(tmp_path):
    result = racer("render", "0", "--out", tmp_path / "missing" / "frame.png")
    assert result.returncode != 0 and result.stdout == "" and "Traceback" not in result.stderr
    assert result.stderr.strip().count("\n") == 0 and result.stderr.startswith("racer render: error:")
