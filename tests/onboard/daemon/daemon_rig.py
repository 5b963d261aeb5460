"""Helpers of the daemon's tests (imported by name: conftest puts this directory on sys.path)."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from onboard.camera.frames import Frame, FrameSource
from onboard.camera.intrinsics import D435_640X480
from onboard.clocks import VirtualClock
from onboard.config import load_config
from onboard.control.policy import load_policy
from onboard.daemon.fieldlog import (
    CurrentPair,
    CycleRecord,
    FrameStamp,
    KobukiStatus,
    SafetyStatus,
    StageTimings,
    find_logs,
    read_log,
)
from onboard.daemon.loop import Daemon

SCENE_POSES = {
    # Scene name -> (renderer, pose on that renderer's track). "normal" and "low" render the straight
    # segment (15 pairs), "oval" the oval-acw track (90 pairs, the finish marker 3 units past the start).
    # the start line: pairs 3 to 9 in view
    "pair": ("normal", lambda t: t.start_pose("C")),
    # 1 unit before pair 8: pairs 10 to 15 in view, the finish marker not yet
    "ahead": ("normal", lambda t: (t.pair_midpoints[7][0] - 1.0, t.pair_midpoints[7][1], 0.0)),
    # facing back from the start: no marker at all
    "none": ("normal", lambda t: (*t.start_pose("C")[:2], math.pi)),
    # past the last pair, looking at the finish marker 2.5 units ahead
    "finish": ("normal", lambda t: (t.marker_xy[-1][0] - 2.5, t.marker_xy[-1][1], 0.0)),
    # 0.45 units behind the low left marker of pair 1, camera at its height
    "close": ("low", lambda t: (t.marker_xy[0][0] - 0.45, t.marker_xy[0][1], 0.0)),
    # the oval's start: pairs 2 to 6 and the finish marker 3 units ahead in view
    "oval_start": ("oval", lambda t: t.start_pose("C")),
    # 6 units before the end of the lap: pairs 87 to 90, the finish marker and the next lap's pair 1
    "oval_lap_end": ("oval", lambda t: (t.pair_midpoints[-1][0] - 6.0, t.pair_midpoints[-1][1], 0.0)),
}


class ScriptedCamera(FrameSource):
    """A FrameSource playing a script: cycle k (k = elapsed clock time / period) shows ``script(k)``.

    ``script(k)`` returns a scene name, ``None`` (no frame) or ``(scene, age_s)`` for an old frame; the
    frame is stamped on the daemon's clock. ``lost`` is set by the test. ``on_latest`` is called with
    the cycle index before each frame is handed out (tests sample the emulated base there).
    """

    def __init__(self, scenes, script: Callable[[int], object], clock, period_s: float = 0.2):
        self.scenes, self.script, self.clock, self.period_s = scenes, script, clock, period_s
        self.intrinsics = D435_640X480
        self.lost_flag = False
        self.t0 = clock.now()
        self.on_latest: Callable[[int], None] | None = None
        self.calls = 0

    def latest(self):
        now = self.clock.now()
        k = round((now - self.t0) / self.period_s)
        self.calls += 1
        if self.on_latest is not None:
            self.on_latest(k)
        entry = self.script(k)
        if entry is None:
            return None
        scene, age = entry if isinstance(entry, tuple) else (entry, 1.0 / 30.0)
        return Frame(self.scenes[scene], self.clock.now() - age, k)  # the hook may have moved the clock

    @property
    def lost(self) -> bool:
        return self.lost_flag


def wait_for(condition: Callable[[], bool], timeout_s: float = 3.0) -> bool:
    """Poll ``condition`` until true or ``timeout_s`` (real time) has passed; returns the last value."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            return condition()
        time.sleep(0.005)
    return True


def write_linear_td3_policy(path, weights) -> str:
    """A real ONNX TD3 policy file: action = obs @ weights (12,), with the contract in its metadata.

    NaN weights make a policy whose output is not finite (the daemon's policy_error stop).
    """
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from onboard import contract as C

    obs = helper.make_tensor_value_info(C.INPUT_NAME, TensorProto.FLOAT, ["batch", C.OBS_SIZE])
    action = helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 1])
    w = numpy_helper.from_array(np.asarray(weights, dtype=np.float32).reshape(C.OBS_SIZE, 1), "w")
    graph = helper.make_graph(
        [helper.make_node("MatMul", [C.INPUT_NAME, "w"], ["action"])], "linear", [obs], [action], [w]
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 9
    for key, value in C.encode_contract(C.PolicyContract("td3"), training_preset="test").items():
        model.metadata_props.append(onnx.StringStringEntryProto(key=key, value=value))
    onnx.save(model, str(path))
    return str(path)


class Rig:
    """A daemon wired to the emulated base and a scripted camera; ``hooks[k]`` run as cycle k begins."""

    def __init__(
        self,
        tmp_path,
        scenes,
        detector,
        emulator,
        driver,
        script,
        *,
        policy="pursuit",
        notifier=None,
        clock=None,
        **overrides,
    ):
        self.emulator, self.driver = emulator, driver
        self.clock = clock or VirtualClock()
        self.camera = ScriptedCamera(scenes, script, self.clock)
        self.camera.on_latest = self._on_latest
        self.hooks: dict[int, callable] = {}
        self.base: dict[int, tuple[int, int]] = {}
        settings = {"run.autostart": True, "run.track": "straight", "run.start": "C", "run.pairs": 15}
        settings.update(overrides)
        self.config = load_config(None, settings)
        self.log_dir = tmp_path / "logs"
        self.daemon = Daemon(
            self.config,
            camera=self.camera,
            detector=detector,
            policy=load_policy(policy),
            driver=driver,
            clock=self.clock,
            log_dir=self.log_dir,
            notifier=notifier,
        )

    def _on_latest(self, k: int) -> None:
        if k in self.base:  # the start-up wait for the first frame also asks for one
            return
        assert wait_for(lambda: self.emulator.commanded == tuple(self.driver.last_command))
        self.base[k] = self.emulator.commanded
        if k in self.hooks:
            self.hooks[k]()

    def run(self, max_cycles=30):
        return self.daemon.run(max_cycles=max_cycles)

    def logs(self):
        return [read_log(p) for p in find_logs([self.log_dir])]


def cycle_record(i: int = 1, **changes) -> CycleRecord:
    """A cycle as the daemon records it: a pair in view, feedback from the base, moving."""
    record = CycleRecord(
        i=i,
        n=i + 2,
        t=0.2 * i,
        late_s=0.001,
        frame=FrameStamp(seq=7, t=0.19, age_s=0.011),
        frame_error=None,
        detections=[(5, -0.4, 1.5), (6, 0.4, 1.5)],
        state=[-0.4, 1.5, 0.4, 1.5] + [0.0, 10.0] * 4,
        pair=CurrentPair(left=5, right=6, index=3),
        theta=0.0,
        reward=10.0,
        nearest=1.55,
        w_policy=0.1,
        v=0.425,
        w=0.1,
        command=(425, 4250),
        kobuki=KobukiStatus(0, 0, 0, 0, 16.2, 0, 0, age_s=0.004, alive=True),
        odom=[0.1, 0.0, 0.01, 0.425, 0.1],
        timing_ms=StageTimings(0.01, 4.0, 0.1, 0.2, 0.3, 4.61, 4.5),
        safety=SafetyStatus("armed", move=True, no_pair=0, highest_seen=9, stop=None, pressed=0),
    )
    return dataclasses.replace(record, **changes)


def write_racing_policy(path, bias) -> str:
    """A real ONNX racing policy file (contract version 2): action (steering, speed) = ``bias`` whatever
    it sees, so it commands w = bias[0] x 0.8 rad/s and v = (bias[1] + 1) / 2 x 0.7 m/s."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    from onboard import contract as C

    racing = C.PolicyContract(
        "td3",
        linear_speed_units_s=C.RACE_MAX_SPEED_UNITS_S,
        max_angular_velocity_rad_s=C.RACE_MAX_ANGULAR_VELOCITY,
        learned_speed=True,
    )
    obs = helper.make_tensor_value_info(C.INPUT_NAME, TensorProto.FLOAT, ["batch", C.OBS_SIZE])
    action = helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", 2])
    weights = numpy_helper.from_array(np.zeros((C.OBS_SIZE, 2), np.float32), "w")
    offset = numpy_helper.from_array(np.asarray(bias, np.float32), "b")
    nodes = [
        helper.make_node("MatMul", [C.INPUT_NAME, "w"], ["xw"]),
        helper.make_node("Add", ["xw", "b"], ["action"]),
    ]
    graph = helper.make_graph(nodes, "racing", [obs], [action], [weights, offset])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 9
    for key, value in C.encode_contract(racing, training_preset="test").items():
        model.metadata_props.append(onnx.StringStringEntryProto(key=key, value=value))
    onnx.save(model, str(path))
    return str(path)
