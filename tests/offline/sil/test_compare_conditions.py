"""racer sil --compare-sim runs the simulator under the SIL run's conditions and speed scale: a slower
robot takes more steps over the same track, and a world that blurs changes what the simulator sees."""

from __future__ import annotations

import numpy as np
import pytest

from offline.learning import evaluate
from offline.sil.compare import compare_with_simulator
from offline.sil.session import SilResult
from onboard.daemon.speeds import episode_cycles


def finished(spec: str, start: str) -> SilResult:
    return SilResult(label=spec, spec=spec, start=start, log_path=None, stop_reason="finish", crash=None,
                     progress=1.0, cycles=10, virtual_s=2.0, wall_s=0.1, path=np.zeros((0, 4)))


def test_the_simulator_side_takes_the_conditions_and_the_speed_scale(monkeypatch):
    seen = []
    run_batch = evaluate.run_batch

    def recording(*args, **kwargs):
        rows = run_batch(*args, **kwargs)
        seen.append((kwargs["conditions"], kwargs["speed_scale"], kwargs["max_steps"],
                     [r["steps"] for r in rows]))
        return rows

    monkeypatch.setattr(evaluate, "run_batch", recording)
    results = [finished("0x25", "C")]  # longer than the detector sees, so the robot drives
    for scale in (1.0, 0.5):
        rows = compare_with_simulator("pursuit", results, noise=False, camera="d435", seed=0, max_cycles=None,
                                      conditions="lab", speed_scale=scale)
        assert rows[-1]["sim_finish_pct"] == 100.0
    (cond1, scale1, limit1, steps1), (cond2, scale2, limit2, steps2) = seen
    assert (cond1, scale1, limit1) == ("lab", 1.0, episode_cycles(1.0))
    assert (cond2, scale2, limit2) == ("lab", 0.5, episode_cycles(0.5))
    assert steps2[0] == pytest.approx(2 * steps1[0], rel=0.15)
