"""The daemon's loop against real parts: rendered frames, the real detector and policy runtime, the
real KobukiDriver on the Kobuki emulator's pty; the daemon itself on a virtual clock.

At the start of every cycle the scripted camera first waits until the emulated base has received the
driver's latest command (the emulator reads the pty in its own thread), then samples what the base
was last commanded: ``base[k]`` is what the base had been told when cycle k began, i.e. the effect of
cycle k - 1.
"""

from __future__ import annotations

import socket

import pytest
from daemon_rig import Rig, wait_for, write_linear_td3_policy

from kobuki.kinematics import velocity_to_speed_radius
from onboard import contract as C
from onboard.clocks import VirtualClock
from onboard.daemon.notify import Notifier


class _NoFeedback:
    bumper = cliff = wheel_drop = buttons = timestamp_ms = 0


def sensors(driver):
    """The driver's newest basic sensor record (all clear before the first one arrived)."""
    latest = driver.latest("basic_sensor_data")
    return _NoFeedback if latest is None else latest[0]


def moving(command) -> bool:
    return command[0] != 0


def tap(emulator, driver, button: int, duration_s: float = 0.04) -> None:
    """Press button Bn for less than a control cycle, and return once the driver's newest record shows
    it released again: the cycle that follows reads the button up, and must still see the press."""
    emulator.press_button(button, duration_s)
    released_ms = round((emulator.time_s + duration_s) * 1000)  # at or after the emulated release
    assert wait_for(lambda: sensors(driver).timestamp_ms > released_ms + 20)  # a whole packet after it
    assert not sensors(driver).buttons & (1 << button)


def test_watchdog_stops_on_exactly_the_tenth_cycle_without_a_pair(
    tmp_path, scenes, detector, emulator, driver
):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair" if k < 3 else "none")
    result = rig.run()
    assert result.stop_reasons == ["no_pair"] and result.runs == 1
    (log,) = rig.logs()
    stop = [c for c in log.cycles if c.safety.stop]
    assert len(stop) == 1 and stop[0].n == 3 + C.PAIR_WATCHDOG_STEPS
    assert stop[0].safety.no_pair == C.PAIR_WATCHDOG_STEPS
    assert all(c.safety.move for c in log.cycles[:-1]) and not log.cycles[-1].safety.move
    assert log.cycles[-1] is stop[0]  # the run's log ends with the stop cycle, then the footer
    k_stop = stop[0].n - 1  # cycle index k of the stop
    assert all(moving(rig.base[k]) for k in range(1, k_stop + 1))  # moving up to the stop cycle
    assert rig.base[k_stop + 1] == (0, 0)  # zero sent within the stop cycle
    assert all(rig.base[k] == (0, 0) for k in range(k_stop + 1, 30))  # and held
    assert log.footer["stop_reason"] == "no_pair" and log.footer["cycles"] == stop[0].n
    assert log.footer["highest_pair"] == 3  # the lowest pair in view, which the robot never drove past:
    assert log.footer["pairs_passed"] == 0 and log.footer["progress"] == 0.0  # progress counts passed pairs
    assert log.footer["lap_time_s"] is None and log.footer["distance_m"] < 0.1
    feedback = [c.kobuki for c in log.cycles if c.kobuki]
    assert feedback and all(abs(f.age_s) < 60 for f in feedback)  # ages on one clock base


def _fault(name, rig):
    """Faults injected at the start of cycle 3, with the hand-over to the driver they need."""
    emu, drv = rig.emulator, rig.driver
    if name == "bumper":
        emu.set_bumper(0x02)
        assert wait_for(lambda: sensors(drv).bumper == 0x02)
    elif name == "cliff":
        emu.set_cliff(0x04)
        assert wait_for(lambda: sensors(drv).cliff == 0x04)
    elif name == "wheel_drop":
        emu.set_wheel_drop(0x01)
        assert wait_for(lambda: sensors(drv).wheel_drop == 0x01)
    elif name == "link_lost":
        emu.silence(True)
        assert wait_for(lambda: not drv.alive)
    elif name == "camera_lost":
        rig.camera.lost_flag = True
    elif name == "disarmed":
        tap(emu, drv, 1)
    elif name == "shutdown":
        rig.daemon.request_stop("shutdown")


def script_with(scene_from_3, first="pair"):
    return lambda k: first if k < 3 else scene_from_3


@pytest.mark.parametrize(
    "reason, script, fault",
    [
        ("finish", script_with("finish", first="ahead"), None),  # the last pairs were in view
        ("frame_size", script_with("resized"), None),
        ("proximity", script_with("close"), None),
        ("stale_frame", script_with(("pair", 2.5 / C.CONTROL_RATE_HZ)), None),
        ("stale_frame", script_with(None), None),
        ("bumper", script_with("pair"), "bumper"),
        ("cliff", script_with("pair"), "cliff"),
        ("wheel_drop", script_with("pair"), "wheel_drop"),
        ("link_lost", script_with("pair"), "link_lost"),
        ("camera_lost", script_with("pair"), "camera_lost"),
        ("disarmed", script_with("pair"), "disarmed"),
    ],
)
def test_each_stop_reason_zeroes_the_base_in_its_cycle_and_holds(
    tmp_path, scenes, detector, emulator, driver, reason, script, fault
):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, script)
    if fault:
        rig.hooks[3] = lambda: _fault(fault, rig)
    result = rig.run(max_cycles=8)
    assert result.stop_reasons == [reason]
    (log,) = rig.logs()
    assert [c.safety.stop for c in log.cycles] == [None, None, None, reason]
    assert log.footer["stop_reason"] == reason
    assert moving(rig.base[3])
    if reason == "frame_size":  # the detector's FrameSizeError became this stop, not an exception
        assert "848x480" in log.footer["stop_detail"] and "640x480" in log.footer["stop_detail"]
        assert log.cycles[-1].frame_error == log.footer["stop_detail"]
    if reason != "link_lost":  # a silent base still obeys: it got the zero, but the hand-over cannot tell
        assert all(rig.base[k] == (0, 0) for k in range(4, 8))


def test_requested_shutdown_ends_the_run_with_a_footer(tmp_path, scenes, detector, emulator, driver):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair")
    rig.hooks[3] = lambda: rig.daemon.request_stop("shutdown")
    result = rig.run()
    assert result.stop_reasons == ["shutdown"] and result.cycles == 4
    (log,) = rig.logs()
    assert log.footer["stop_reason"] == "shutdown" and len(log.cycles) == 4
    assert wait_for(lambda: emulator.commanded == (0, 0))


def test_a_policy_error_stops_before_any_motion(tmp_path, scenes, detector, emulator, driver):
    policy = write_linear_td3_policy(tmp_path / "nan.onnx", [float("nan")] * C.OBS_SIZE)
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair", policy=policy)
    result = rig.run(max_cycles=5)
    assert result.stop_reasons == ["policy_error"]
    (log,) = rig.logs()
    assert len(log.cycles) == 1 and "non-finite" in log.footer["stop_detail"]
    assert all(rig.base[k] == (0, 0) for k in range(5))
    assert emulator.commanded == (0, 0)


def test_b0_arms_and_each_run_gets_its_own_log(tmp_path, scenes, detector, emulator, driver):
    def press_b0():
        tap(emulator, driver, 0)

    script = lambda k: "finish" if k in (6, 7) else "ahead"  # noqa: E731
    rig = Rig(tmp_path, scenes, detector, emulator, driver, script, **{"run.autostart": False})
    rig.hooks[2] = press_b0
    rig.hooks[12] = press_b0
    result = rig.run(max_cycles=16)
    assert all(rig.base[k] == (0, 0) for k in range(3))  # disarmed: never moved
    assert moving(rig.base[3]) and rig.base[8] == (0, 0) and moving(rig.base[13])
    assert result.stop_reasons == ["finish", "max_cycles"] and result.runs == 2
    first, second = rig.logs()
    assert first.cycles[0].n == 3 and first.footer["finished"] and first.footer["progress"] == 1.0
    assert second.header["run_index"] == 2 and second.footer["stop_reason"] == "max_cycles"


def test_presses_shorter_than_a_cycle_arm_and_disarm(tmp_path, scenes, detector, emulator, driver):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair", **{"run.autostart": False})
    tap(emulator, driver, 0)  # before the loop runs: a stale press, discarded at start-up
    rig.hooks[2] = lambda: tap(emulator, driver, 0)
    rig.hooks[6] = lambda: tap(emulator, driver, 1)
    result = rig.run(max_cycles=10)
    assert all(rig.base[k] == (0, 0) for k in range(3))  # disarmed until cycle 2
    assert all(moving(rig.base[k]) for k in range(3, 7))  # armed by cycle 2
    assert all(rig.base[k] == (0, 0) for k in range(7, 10))  # disarmed by cycle 6, and held
    assert result.runs == 1 and result.stop_reasons == ["disarmed"]
    (log,) = rig.logs()
    first, last = log.cycles[0], log.cycles[-1]
    assert first.n == 3 and first.safety.pressed == 0x01 and not first.kobuki.buttons
    assert last.n == 7 and last.safety.pressed == 0x02 and not last.kobuki.buttons
    assert last.safety.stop == "disarmed" and log.footer["stop_detail"] == "button B1"
    assert all(c.safety.pressed == 0 for c in log.cycles[1:-1])


def test_deployment_speed_scales_v_and_w_and_warns(tmp_path, scenes, detector, emulator, driver):
    weights = [0.02 * (i % 2 == 0) for i in range(C.OBS_SIZE)]  # steer by the markers' summed x
    policy = write_linear_td3_policy(tmp_path / "linear.onnx", weights)
    rig = Rig(
        tmp_path,
        scenes,
        detector,
        emulator,
        driver,
        lambda k: "pair",
        policy=policy,
        **{"drive.speed_scale": 0.5},
    )
    rig.run(max_cycles=3)
    (log,) = rig.logs()
    last = log.cycles[-1]
    v = C.LINEAR_SPEED_UNITS_S * C.UNIT_LENGTH_M * 0.5
    assert last.v == pytest.approx(v) and last.w == pytest.approx(0.5 * last.w_policy)
    assert last.w_policy != 0.0
    second = log.cycles[1]  # its command is what the base had when cycle 2 began
    assert rig.base[2] == second.command
    expected = velocity_to_speed_radius(v, 0.5 * second.w_policy)
    assert second.command == pytest.approx(expected, abs=1)  # the log rounds w to 1e-6
    assert any("differs from the training speed" in w for w in log.header["warnings"])
    assert log.header["deployment"]["linear_speed_m_s"] == pytest.approx(v)


def test_a_cycle_late_by_more_than_a_period_skips_ahead_and_counts_the_miss(
    tmp_path, scenes, detector, emulator, driver
):
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair")
    rig.hooks[3] = lambda: rig.clock.sleep_until(rig.clock.now() + 0.5)  # cycle 3 computes for 0.5 s
    result = rig.run(max_cycles=8)
    assert result.deadline_misses == 1 and result.stop_reasons == ["max_cycles"]
    (log,) = rig.logs()
    assert log.footer["deadline_misses"] == 1
    times = [c.t for c in log.cycles]
    assert times == pytest.approx([0.0, 0.2, 0.4, 0.6, 1.0, 1.2, 1.4, 1.6])  # slot 0.8 skipped


def test_sd_notify_ready_status_watchdog_stopping(tmp_path, scenes, detector, emulator, driver):
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(tmp_path / "notify"))
    clock = VirtualClock()
    notifier = Notifier(str(tmp_path / "notify"), watchdog_interval_s=1.0, now=clock.now)
    rig = Rig(tmp_path, scenes, detector, emulator, driver, lambda k: "pair", notifier=notifier, clock=clock)
    rig.hooks[10] = lambda: setattr(rig.camera, "lost_flag", True)  # unhealthy from cycle 10 on
    rig.run(max_cycles=20)
    sock.setblocking(False)
    messages = []
    while True:
        try:
            messages.append(sock.recv(4096).decode())
        except BlockingIOError:
            break
    sock.close()
    assert messages[0].startswith("READY=1\nSTATUS=")
    assert messages[-1].startswith("STOPPING=1")
    pings = [i for i, m in enumerate(messages) if m == "WATCHDOG=1"]
    assert len(pings) == 4  # every 0.5 s over cycles 0..9 (t = 0, 0.6, 1.2, 1.8), none once unhealthy
    assert any("armed" in m for m in messages if m.startswith("STATUS="))


def test_once_ends_the_daemon_with_its_first_run(tmp_path, scenes, detector, emulator, driver):
    script = lambda k: "ahead" if k < 3 else "finish"  # noqa: E731
    rig = Rig(tmp_path, scenes, detector, emulator, driver, script, **{"run.once": True})
    result = rig.run(max_cycles=30)
    assert result.stop_reasons == ["finish"] and result.cycles == 4 and result.runs == 1
    assert len(result.log_paths) == 1 and result.log_paths[0].exists()
