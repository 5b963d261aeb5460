"""A cycle's steps (onboard/daemon/cycle.py): the stopwatch of its stages, the age of what it perceived."""

import time

import numpy as np
import pytest

from onboard.camera.frames import Frame
from onboard.daemon.cycle import Perception, Stopwatch


def test_the_stopwatch_times_each_stage_and_the_whole():
    watch = Stopwatch()
    stages = {"capture": 0.0, "detect": 0.02, "state": 0.0, "policy": 0.01, "command": 0.0}  # s asleep
    for stage, seconds in stages.items():
        time.sleep(seconds)
        watch.lap(stage)
    timings = watch.timings()
    assert timings.detect >= 20.0 and timings.policy >= 10.0
    laps = [timings.capture, timings.detect, timings.state, timings.policy, timings.command]
    assert timings.total == pytest.approx(sum(laps))
    assert 0.0 <= timings.cpu < timings.total  # sleeping costs no CPU time


def test_a_frame_is_as_old_as_the_clock_says_when_it_was_taken():
    def seen(frame):
        nothing = {"detections": [], "state": np.zeros((1, 12)), "theta": np.zeros(1), "pair": None}
        nothing.update(has_pair=np.zeros(1, bool), reward=0.0, finish_seen=False, nearest_units=np.inf)
        return Perception(now_s=2.5, frame=frame, frame_error=None, **nothing)

    assert seen(Frame(np.zeros((4, 4, 3), np.uint8), t=2.45, seq=9)).frame_age_s == pytest.approx(0.05)
    assert seen(None).frame_age_s is None
