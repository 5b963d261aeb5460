"""The driver against the emulator over a real pty (real time): commands, odometry, keepalive, faults."""

from __future__ import annotations

import math
import os
import threading
import time

import pytest

from kobuki.driver import KobukiDriver
from kobuki.emulator import KobukiEmulator
from kobuki.errors import KobukiError


def wait_for(condition, timeout_s: float = 5.0, what: str = "condition") -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.005)


@pytest.fixture
def emulator(tmp_path):
    with KobukiEmulator(link=str(tmp_path / "kobuki"), accel_limits=False) as emu:
        yield emu


@pytest.fixture
def driver(emulator):
    """Without the acceleration limiter: each command goes out as given (the limiter's own tests below)."""
    with KobukiDriver(emulator.path, acceleration_limits=None) as drv:
        yield drv


def test_open_reads_versions_and_streams_feedback(driver, emulator):
    firmware, _ = driver.latest("firmware_version")
    assert firmware.major == 1
    assert driver.latest("unique_device_id")[0].udid0 == emulator.udid[0]
    wait_for(lambda: driver.alive and driver.latest("basic_sensor_data"), what="sensor data")
    record, t_received = driver.latest("basic_sensor_data")
    assert record.battery_v == pytest.approx(emulator.battery_v)
    assert t_received <= time.monotonic()
    assert driver.latest("raw_gyro") is not None and driver.latest("inertial") is not None


def test_commands_reach_the_emulator_and_odometry_follows(driver, emulator):
    driver.set_velocity(0.25, 0.0)
    assert driver.last_command == (250, 0)
    wait_for(lambda: emulator.commanded == (250, 0), what="command at the emulator")
    deadline = time.monotonic() + 0.8
    while time.monotonic() < deadline:  # the caller refreshes well within the command timeout
        driver.set_velocity(0.25, 0.0)
        time.sleep(0.1)
    driver.set_velocity(0.0, 1.5)
    time.sleep(0.3)
    driver.stop()
    wait_for(lambda: emulator.commanded == (0, 0), what="stop at the emulator")
    assert driver.last_command == (0, 0)
    moved_at = emulator.time_s
    wait_for(lambda: emulator.time_s > moved_at + 0.1, what="packets after stopping")
    x, y, theta = emulator.pose
    assert x > 0.15 and theta > 0.2
    odometry = driver.odometry
    assert (odometry.x_m, odometry.y_m, odometry.theta_rad) == pytest.approx((x, y, theta), abs=0.01)
    assert odometry.v_m_s == pytest.approx(0.0, abs=1e-6)


def test_keepalive_resends_and_the_timeout_stops_the_wheels(emulator):
    with KobukiDriver(emulator.path, command_timeout_s=0.3, acceleration_limits=None) as driver:
        driver.set_velocity(0.1, 0.0)
        wait_for(lambda: emulator.commanded == (100, 0), what="command at the emulator")
        received = emulator.commands_received
        wait_for(lambda: emulator.commands_received > received + 3, what="keepalive resends")
        assert emulator.commanded == (100, 0)
        wait_for(lambda: emulator.commanded == (0, 0), what="watchdog zero")  # never refreshed
        assert driver.last_command == (0, 0)
        assert driver.watchdog_stops == 1
        wait_for(lambda: emulator.velocity == (0.0, 0.0), what="wheels stopped")


def test_close_sends_zero(emulator):
    driver = KobukiDriver(emulator.path).open()
    driver.set_velocity(0.2, 0.0)
    wait_for(lambda: emulator.commanded == (200, 0), what="command at the emulator")
    driver.close()
    wait_for(lambda: emulator.commanded == (0, 0), what="zero after close")
    assert not driver.connected


def test_a_pulled_link_recovers(driver, emulator):
    wait_for(lambda: driver.alive, what="link alive")
    emulator.disconnect()
    wait_for(lambda: not driver.alive and not driver.connected, what="link dead")
    driver.set_velocity(0.1, 0.0)  # commands nothing, raises nothing
    emulator.reconnect()
    wait_for(lambda: driver.alive, what="link back")
    assert driver.reconnects == 1
    driver.set_velocity(0.15, 0.0)
    wait_for(lambda: emulator.commanded == (150, 0), what="command after reconnect")
    assert driver.latest("firmware_version")[1] > 0  # versions asked for again


def wait_for_packet_after(driver, emulator, duration_s: float) -> None:
    """Wait until the driver's newest basic sensor record is stamped a whole packet after duration_s
    of emulated time from now (e.g. after a button press of that duration has ended)."""
    after_ms = round((emulator.time_s + duration_s) * 1000) + 20
    wait_for(lambda: (newest_stamp(driver) or 0) > after_ms, what="a newer packet")


def test_a_press_shorter_than_the_callers_period_is_latched_once(driver, emulator):
    wait_for(lambda: driver.alive, what="link alive")
    driver.pressed_buttons()
    emulator.press_button(1, duration_s=0.03)  # one or two 50 Hz packets
    wait_for_packet_after(driver, emulator, 0.03)
    assert driver.latest("basic_sensor_data")[0].buttons == 0  # the level is already up again
    assert driver.pressed_buttons() == 0x02
    assert driver.pressed_buttons() == 0  # cleared by the call
    emulator.press_button(0, duration_s=0.03)
    emulator.press_button(2, duration_s=0.3)
    wait_for_packet_after(driver, emulator, 0.03)
    assert driver.pressed_buttons() == 0x05  # both, B2 still held
    wait_for_packet_after(driver, emulator, 0.3)
    assert driver.pressed_buttons() == 0  # holding a button is one press


def test_presses_are_dropped_with_the_link(driver, emulator):
    wait_for(lambda: driver.alive, what="link alive")
    emulator.press_button(0, duration_s=0.03)
    wait_for_packet_after(driver, emulator, 0.03)  # seen, not yet asked for
    emulator.disconnect()
    wait_for(lambda: not driver.connected, what="link dead")
    emulator.reconnect()
    wait_for(lambda: driver.alive, what="link back")
    wait_for_packet_after(driver, emulator, 0.0)
    assert driver.pressed_buttons() == 0
    emulator.press_button(1, duration_s=0.03)  # the new connection latches presses again
    wait_for_packet_after(driver, emulator, 0.03)
    assert driver.pressed_buttons() == 0x02


def test_silence_and_garbage(driver, emulator):
    wait_for(lambda: driver.alive, what="link alive")
    emulator.silence(True)
    wait_for(lambda: not driver.alive, what="silent link dead")
    assert driver.connected  # silence is not a pulled cable
    emulator.silence(False)
    emulator.inject_garbage(b"\xaa\x55\x30" + bytes(range(40)))
    emulator.corrupt_next(3)
    wait_for(lambda: driver.parser_stats.rejected_packets >= 3, what="refused packets")
    wait_for(lambda: driver.alive, what="link alive again")


def test_refuses_other_firmware(tmp_path):
    with KobukiEmulator(firmware_version=(2, 0, 0)) as emulator:
        with pytest.raises(KobukiError, match=r"firmware 2\.0\.0 .* needs firmware 1\.x"):
            KobukiDriver(emulator.path).open()
        assert emulator.commanded == (0, 0)


def test_missing_port_and_no_answer(tmp_path):
    with pytest.raises(KobukiError, match="no device at .*plugged in"):
        KobukiDriver(str(tmp_path / "nothing")).open()
    master, slave = os.openpty()  # a port where nothing answers
    try:
        with pytest.raises(KobukiError, match="no answer from a Kobuki on .* within 0.3 s"):
            KobukiDriver(os.ttyname(slave), connect_timeout_s=0.3).open()
    finally:
        os.close(master)
        os.close(slave)


@pytest.mark.skipif(os.geteuid() == 0, reason="root opens any device")
def test_permission_denied_hints_at_dialout_and_udev(tmp_path):
    master, slave = os.openpty()
    link = tmp_path / "locked"
    os.symlink(os.ttyname(slave), link)
    mode = os.stat(link).st_mode
    try:
        os.chmod(link, 0)
        with pytest.raises(KobukiError, match="dialout.*60-kobuki.rules"):
            KobukiDriver(str(link)).open()
    finally:
        os.chmod(link, mode)
        os.close(master)
        os.close(slave)


class VirtualClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def test_on_a_virtual_clock_with_a_stepped_emulator():
    """The software-in-the-loop arrangement: all timeouts follow the injected clock."""
    clock = VirtualClock()
    with KobukiEmulator(stepped=True, accel_limits=False) as emulator:
        driver = KobukiDriver(emulator.path, clock=clock, acceleration_limits=None)
        failures = []
        opener = threading.Thread(target=lambda: _open_or_record(driver, failures))
        opener.start()
        while opener.is_alive():  # the stepped base answers the version request only when stepped
            emulator.step(0.0)
            time.sleep(0.002)
        assert failures == []

        def advance(seconds: float) -> None:
            for _ in range(round(seconds / 0.02)):
                clock.t += 0.02
                emulator.step(0.02)
                stamp = round(emulator.time_s * 1000) & 0xFFFF
                wait_for(lambda s=stamp: newest_stamp(driver) == s, what="driver has the newest packet")

        try:
            driver.set_velocity(0.2, 0.0)
            emulator.step(0.0)
            assert emulator.commanded == (200, 0)
            advance(0.5)  # within the 0.6 s command timeout of virtual time
            assert driver.alive and driver.last_command == (200, 0)
            assert driver.odometry.x_m == pytest.approx(emulator.pose[0], abs=0.005)
            advance(0.2)

            def zero_at_the_emulator() -> bool:
                emulator.step(0.0)
                return emulator.commanded == (0, 0)

            wait_for(zero_at_the_emulator, what="watchdog zero in virtual time")
            clock.t += 0.3  # virtual time passes without feedback
            assert not driver.alive
        finally:
            driver.close()


def newest_stamp(driver: KobukiDriver) -> int | None:
    newest = driver.latest("basic_sensor_data")
    return None if newest is None else newest[0].timestamp_ms


def _open_or_record(driver: KobukiDriver, failures: list) -> None:
    try:
        driver.open()
    except KobukiError as exc:
        failures.append(exc)


def open_on_a_virtual_clock(emulator, clock, **options) -> KobukiDriver:
    driver = KobukiDriver(emulator.path, clock=clock, **options)
    failures = []
    opener = threading.Thread(target=lambda: _open_or_record(driver, failures))
    opener.start()
    while opener.is_alive():
        emulator.step(0.0)
        time.sleep(0.002)
    assert failures == []
    return driver


def stream(driver, emulator, clock, seconds: float) -> list[tuple[int, int]]:
    """Step the base packet by packet; the command it holds after each (the driver answers every one)."""
    held = []
    for _ in range(round(seconds / 0.02)):
        clock.t += 0.02
        emulator.step(0.02)
        stamp = round(emulator.time_s * 1000) & 0xFFFF
        wait_for(lambda s=stamp: newest_stamp(driver) == s, what="driver has the newest packet")
        emulator.step(0.0)
        held.append(emulator.commanded)
    return held


def test_the_driver_streams_a_step_as_kobuki_cores_ramp():
    """A step to 0.425 m/s arrives as kobuki_core sends it: +10 mm/s per 20 ms packet (0.5 m/s^2)
    until reached after 0.85 s; a step down to 0.2 m/s falls 12 mm/s per packet (0.6 m/s^2); a stop
    is at once."""
    clock = VirtualClock()
    with KobukiEmulator(stepped=True) as emulator:
        driver = open_on_a_virtual_clock(emulator, clock)
        try:
            driver.set_velocity(0.425, 0.0)
            held = []
            for _ in range(5):  # refreshed every 0.2 s, as the daemon does
                held += stream(driver, emulator, clock, 0.2)
                driver.set_velocity(0.425, 0.0)
            speeds = [speed for speed, radius in held]
            assert speeds[:3] == [10, 20, 30]
            assert speeds.index(425) in (41, 42)  # the 42nd or 43rd packet: 0.85 s
            assert max(speeds) == 425 and emulator.velocity[0] == pytest.approx(0.425)
            driver.set_velocity(0.2, 0.0)
            down = [speed for speed, _ in stream(driver, emulator, clock, 0.1)]
            assert down == pytest.approx([413, 401, 389, 377, 365], abs=1)  # mm/s truncated, as kobuki_core
            driver.stop()
            emulator.step(0.0)
            assert driver.last_command == emulator.commanded == (0, 0)
            driver.set_velocity(0.0, 1.0)  # from the stop, the turn ramps from zero at 3.5 rad/s^2
            turn = [driver_w(c) for c in stream(driver, emulator, clock, 0.1)]
            assert turn == pytest.approx([0.07, 0.14, 0.21, 0.28, 0.35], abs=0.01)
        finally:
            driver.close()


def driver_w(command: tuple[int, int]) -> float:
    from kobuki.kinematics import speed_radius_to_velocity

    return speed_radius_to_velocity(*command)[1]


def test_steady_until_says_how_long_the_streamed_command_holds():
    """-inf while the limiter ramps; once at a moving target, until the command times out; +inf at rest."""
    clock = VirtualClock()
    with KobukiEmulator(stepped=True) as emulator:
        driver = open_on_a_virtual_clock(emulator, clock)
        try:
            assert driver.steady_until() == math.inf
            driver.set_velocity(0.1, 0.0)
            assert driver.steady_until() == -math.inf
            stream(driver, emulator, clock, 0.4)  # 0.1 m/s at +10 mm/s per packet: reached in 0.2 s
            driver.set_velocity(0.1, 0.0)
            assert driver.last_command == (100, 0)
            assert driver.steady_until() == pytest.approx(clock.t + driver.command_timeout_s)
            driver.stop()
            assert driver.steady_until() == math.inf
        finally:
            driver.close()
