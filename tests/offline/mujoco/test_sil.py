"""`racer sil --world mujoco`: the daemon races the MuJoCo world (in-process through the racer CLI)."""

from __future__ import annotations

import builtins
import json
import sys

import numpy as np
import pytest

from offline.mujoco.scene import import_mujoco
from onboard.cli import main


@pytest.mark.parametrize("conditions", ["ideal", "lab"])
def test_the_pursuit_baseline_finishes_a_short_track_in_the_mujoco_world(tmp_path, capsys, conditions):
    out = tmp_path / "sil"
    assert main(["sil", "pursuit", "--track", "0x8", "--start", "C", "--world", "mujoco", "--quiet",
                 "--conditions", conditions, "--out", str(out)]) == 0
    [run] = json.loads((out / "sil-summary.json").read_text())
    assert (run["stop_reason"], run["crashed"], run["progress"]) == ("finish", False, 1.0)
    assert run["cycles"] >= 10  # the finish marker came into reach on the way
    assert "0x8 Finish %" in capsys.readouterr().out


def test_the_physics_moves_the_emulators_base_the_same_every_time(tmp_path):
    from offline.sil.session import SilSession

    paths = []
    for run in range(2):
        with SilSession("pursuit", "0x8", "L", log_dir=tmp_path / str(run), world_kind="mujoco",
                        max_cycles=10) as session:
            paths.append(session.run().path)
            body = session.renderer.scene.data.qpos[:2]  # the MuJoCo body's x, y (m)
            assert np.allclose(session.emulator.pose[:2], body) and abs(body[0]) > 0
    # Ten cycles at 0.5 units/s from the left start, steering back toward the centre line (y = 0).
    start_x, start_y, _ = session.track.start_pose("L")
    assert paths[0][-1, 1] - start_x > 0.5 and paths[0][-1, 2] < start_y
    assert np.array_equal(paths[0], paths[1])


def test_without_mujoco_one_line_names_the_extra(monkeypatch, tmp_path, capsys):
    real_import = builtins.__import__

    def no_mujoco(name, *args, **kwargs):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    monkeypatch.delitem(sys.modules, "mujoco", raising=False)
    assert main(["sil", "pursuit", "--track", "0x8", "--start", "C", "--world", "mujoco",
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["racer sil: error: the MuJoCo world needs MuJoCo: pip install 'aruco-racer[mujoco]'"]
    monkeypatch.undo()
    import_mujoco()  # and with it, the module is back
