"""Fault drills in software in the loop: the unchanged daemon, the real driver on a pty, the emulator.

Each drill ends with the base at zero velocity and a readable field log that says why it stopped.
Runs use the pursuit baseline on short straight tracks, so every one takes a second or two.
"""

from __future__ import annotations

import math

import numpy as np

from offline.sil.camera import CAMERA_INTRINSICS, SimCamera
from offline.sil.session import SilSession, run_once
from offline.sil.world import World
from onboard.clocks import VirtualClock
from onboard.daemon.fieldlog import read_log

SHORT = "0x8"  # a straight of 8 pairs: the finish marker (3 units past pair 8) is seen in 17 cycles
LONG = "0x30"  # 30 pairs: about 120 cycles before the finish is in sight, room for a drill


def session(tmp_path, spec=LONG, start="C", **options) -> SilSession:
    return SilSession("pursuit", spec, start, log_dir=tmp_path, **options)


def stopped_base(s: SilSession) -> bool:
    """Zero commanded at the base, and the wheels at rest (after the deceleration limit)."""
    return s.emulator.commanded == (0, 0) and s.emulator.velocity == (0.0, 0.0)


def assert_stopped(s: SilSession, result, reason: str) -> dict:
    """The run stopped for ``reason``, zero went out in the stopping cycle, the base comes to rest."""
    assert result.stop_reason == reason
    log = read_log(result.log_path)
    assert log.footer is not None and log.footer["stop_reason"] == reason
    last = log.cycles[-1]
    assert last.safety.stop == reason and last.command == (0, 0)
    assert s.settle(lambda: stopped_base(s)), (s.emulator.commanded, s.emulator.velocity)
    return log


def test_a_clean_run_finishes_and_is_the_same_every_time(tmp_path):
    first = run_once("pursuit", SHORT, "L", log_dir=tmp_path / "a")
    second = run_once("pursuit", SHORT, "L", log_dir=tmp_path / "b")
    assert first.stop_reason == "finish" and first.progress == 1.0 and first.crash is None
    a, b = read_log(first.log_path), read_log(second.log_path)
    assert [c.command for c in a.cycles] == [c.command for c in b.cycles]
    assert [c.detections for c in a.cycles] == [c.detections for c in b.cycles]
    assert [c.kobuki.age_s for c in a.cycles] == [c.kobuki.age_s for c in b.cycles]
    # The path to rounding (1e-16 units seen under load): which packets the world hands over in one
    # write while the driver holds its command follows the driver thread's timing.
    np.testing.assert_allclose(first.path, second.path, rtol=0, atol=1e-12)
    assert first.handover_timeouts == 0
    # The robot really drove: forward at the policy's 0.5 units/s (after the acceleration limit),
    # steering from the L start toward the centre line.
    driven = first.path[-1, 1] - first.path[0, 1]
    assert 0.8 * 0.5 * first.virtual_s < driven <= 0.5 * first.virtual_s
    assert abs(first.path[-1, 2]) < abs(first.path[0, 2]) == 0.5


def test_markers_covered_stops_the_base_on_the_10th_cycle_without_a_pair(tmp_path):
    with session(tmp_path) as s:

        def cover(on: bool):
            s.camera.covered = on

        # Covered for cycles 6..14 (9 cycles: no stop), free again, then covered from cycle 20 on.
        s.at(s.cycle_time(6), lambda: cover(True))
        s.at(s.cycle_time(15), lambda: cover(False))
        s.at(s.cycle_time(20), lambda: cover(True))
        result = s.run()
        log = assert_stopped(s, result, "no_pair")
        counts = [c.safety.no_pair for c in log.cycles]
        assert counts[5:14] == list(range(1, 10)) and counts[14] == 0  # 9 covered cycles, no stop
        assert all(c.safety.move for c in log.cycles[:19])
        assert counts[19:] == list(range(1, 11))  # stopped on exactly the 10th
        assert len(log.cycles) == 29 and log.cycles[-1].n == 29


def test_a_frozen_camera_is_a_stale_frame_stop(tmp_path):
    with session(tmp_path) as s:
        s.at(s.cycle_time(5), lambda: setattr(s.camera, "frozen", True))
        result = s.run()
        log = assert_stopped(s, result, "stale_frame")
        # Frames older than two periods (0.4 s) are no observation: the stop comes within 3 cycles.
        assert 5 <= len(log.cycles) <= 7
        assert log.cycles[-1].frame.age_s > 0.4 - 1e-9


def test_garbage_and_corrupted_packets_do_not_disturb_the_run(tmp_path):
    rng = np.random.default_rng(1)
    with session(tmp_path, SHORT) as s:
        for k in range(1, 10):
            noise = rng.integers(0, 256, 64, dtype=np.uint8).tobytes()
            s.at(0.37 * k, lambda noise=noise: s.emulator.inject_garbage(noise))
            s.at(0.37 * k + 0.1, lambda: s.emulator.inject_garbage(b"\xaa\x55\x20garbage after a header"))
            s.at(0.37 * k + 0.2, lambda: s.emulator.corrupt_next(2))
        result = s.run()
        stats = s.driver.parser_stats
        assert stats.rejected_packets >= 18 and stats.rejected_bytes > 9 * 64
        log = assert_stopped(s, result, "finish")
        assert all(c.kobuki.alive for c in log.cycles)


def test_a_burst_of_corrupted_packets_is_a_lost_link(tmp_path):
    with session(tmp_path) as s:
        s.at(s.cycle_time(6), lambda: s.emulator.corrupt_next(20))  # 0.4 s without a valid packet
        result = s.run()
        log = assert_stopped(s, result, "link_lost")
        assert 6 <= len(log.cycles) <= 8


def test_link_pulled_and_restored(tmp_path):
    with session(tmp_path) as s:
        s.at(s.cycle_time(6), s.emulator.disconnect)
        s.at(s.cycle_time(6) + 1.0, s.emulator.reconnect)
        result = s.run()
        log = assert_stopped(s, result, "link_lost")
        assert 6 <= len(log.cycles) <= 8
        # The cable is back: the driver reopens the link by itself and the base stays at zero.
        assert s.settle(lambda: s.driver.alive and s.driver.reconnects >= 1)
        assert s.settle(lambda: stopped_base(s))
        assert s.driver.last_command == (0, 0)


def test_bumper_hit(tmp_path):
    with session(tmp_path) as s:
        s.at(s.cycle_time(8) - 0.05, lambda: s.emulator.set_bumper(0x04))
        result = s.run()
        log = assert_stopped(s, result, "bumper")
        assert len(log.cycles) == 8 and log.footer["stop_detail"] == "mask 0x04"
        assert result.crash is None


def test_touching_a_marker_is_a_crash_and_a_bumper_stop(tmp_path):
    with session(tmp_path) as s:
        (index,) = np.flatnonzero(s.track.marker_ids == 9)  # pair 5, left
        marker = s.track.marker_xy[index]

        def shove():  # the robot is pushed next to the marker, heading along the track
            s.emulator.set_pose((marker[0] - 0.2) * 0.85, (marker[1] - 0.4) * 0.85, 0.0)

        s.at(s.cycle_time(4) + 0.01, shove)
        result = s.run()
        assert result.crash is not None and result.crash.marker_id == 9
        assert result.crash.distance_units <= 0.5
        assert_stopped(s, result, "bumper")


def test_the_crash_rule_is_the_simulators(tmp_path):
    """True distance <= 0.5 units to an existing marker; markers beyond the world window do not count."""
    from kobuki.emulator import KobukiEmulator
    from offline.world.track import build_track

    track = build_track("oval-acw")
    with KobukiEmulator(stepped=True) as emulator:
        world = World(track, emulator, VirtualClock(), start="L")
        # The L start is 0.5 units from the lap's last left marker (id 179, over the start), but that
        # marker lies at the end of the lap: not a crash, as in the simulator.
        assert math.isclose(np.min(np.hypot(*(track.marker_xy - world.tick_pose[:2]).T)), 0.5)
        world.clock.sleep_until(0.5)
        assert world.crash is None
        (index,) = np.flatnonzero(track.marker_ids == 3)
        x, y = track.marker_xy[index]
        for offset, crashed in ((0.51, False), (0.49, True)):
            emulator.set_pose((x - offset) * 0.85, y * 0.85, 0.0)
            world.clock.sleep_until(world.clock.now() + 0.05)
            assert (world.crash is not None) == crashed
        assert world.crash.marker_id == 3


def test_the_oval_start_shows_neither_the_finish_nor_the_end_of_the_lap(tmp_path):
    from kobuki.emulator import KobukiEmulator
    from offline.world.track import build_track
    from onboard.perception.detect import MarkerDetector

    track = build_track("oval-acw")
    with KobukiEmulator(stepped=True) as emulator:
        world = World(track, emulator, VirtualClock(), start="C")
        camera = SimCamera(world, CAMERA_INTRINSICS["d435"])
        frame = camera.latest()
        ids = {d.id for d in MarkerDetector(CAMERA_INTRINSICS["d435"]).detect(frame.image)}
        assert ids and max(ids) < 30 and 0 not in ids
        assert frame.t == 0.0 and camera.latest() is frame  # one render per tick


def test_the_session_detector_is_the_onboard_one_and_drops_ids_beyond_the_track(tmp_path):
    with session(tmp_path, spec=SHORT) as s:
        assert s.config.run.pairs == 8
        detector = s.daemon.detector
        assert detector.max_id == 16
        frame = s.camera.latest()
        ids = {d.id for d in detector.detect(frame.image)}
        assert ids and max(ids) <= 16
