"""open_camera: each URI scheme opens its source; an unknown or offline-only camera is a clear error."""

from __future__ import annotations

import pytest

from onboard.camera.replay import ReplaySource
from onboard.camera.uri import open_camera
from onboard.errors import ConfigError


def test_unknown_camera_uri():
    with pytest.raises(ConfigError, match="v4l2:auto"):
        open_camera("usb:0")


def test_the_sim_camera_is_only_in_the_software_in_the_loop():
    with pytest.raises(ConfigError, match="racer sil"):
        open_camera("sim")


def test_replay_uri_passes_its_options_to_the_source(tmp_path, write_images):
    write_images(tmp_path / "run", ["0.png"])
    with open_camera(f"replay:{tmp_path / 'run'}", fps=5.0) as source:
        assert isinstance(source, ReplaySource) and source.fps == 5.0
