"""The emulator on a real pty, stepped: feedback shape and rate, answers, motion, faults."""

from __future__ import annotations

import math
import os

import pytest

from kobuki import protocol as p
from kobuki.emulator import KobukiEmulator
from kobuki.kinematics import Odometry


class Port:
    """The host end: the pty slave opened like a serial port, with a parser."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        self.parser = p.StreamParser()

    def send(self, *records: p.Record) -> None:
        os.write(self.fd, p.encode(*records))

    def read_raw(self) -> bytes:
        chunks = []
        while True:
            try:
                chunk = os.read(self.fd, 65536)
            except BlockingIOError:
                break
            if not chunk:
                break
            chunks.append(chunk)
        return b"".join(chunks)

    def packets(self) -> list[dict[str, p.Record]]:
        return [p.decode_feedback(payload) for payload in self.parser.feed(self.read_raw())]

    def close(self) -> None:
        os.close(self.fd)


@pytest.fixture
def emulator(tmp_path):
    with KobukiEmulator(stepped=True, link=str(tmp_path / "kobuki"), accel_limits=False) as emu:
        yield emu


@pytest.fixture
def port(emulator):
    host = Port(emulator.path)
    yield host
    host.close()


def test_streams_fifty_packets_a_second_shaped_like_the_base(emulator, port):
    emulator.step(1.0)
    payloads = port.parser.feed(port.read_raw())
    assert len(payloads) == 50
    assert {len(payload) for payload in payloads} <= {0x4D, 0x53}  # 2 or 3 raw gyro samples
    assert 0x4D in {len(payload) for payload in payloads}
    for payload in payloads:
        assert [kind for kind, _ in p.iter_subpayloads(payload)] == [1, 3, 4, 5, 6, 13, 16]
    stamps = [p.decode_feedback(payload)["basic_sensor_data"].timestamp_ms for payload in payloads]
    assert stamps == list(range(20, 1001, 20))
    assert port.parser.stats.rejected_bytes == 0


def test_steps_of_any_size_emit_the_packets_due(emulator, port):
    for _ in range(30):
        emulator.step(0.007)
    emulator.step(0.0)
    assert len(port.packets()) == int(30 * 0.007 / 0.02)


def test_answers_request_extra_and_controller_gain(emulator, port):
    port.send(p.RequestExtra(p.RequestExtra.ALL))
    port.send(p.SetControllerGain(1, 90000, 50, 1000), p.GetControllerGain())
    emulator.step(0.0)  # answers come without emulated time passing
    records = {}
    for packet in port.packets():
        records.update(packet)
    assert records["firmware_version"].major == 1
    assert records["hardware_version"].text == "1.0.4"
    assert records["unique_device_id"] == p.UniqueDeviceId(*emulator.udid)
    assert records["controller_info"] == p.ControllerInfo(1, 90000, 50, 1000)


def test_odometry_from_the_feedback_follows_commanded_motion(emulator, port):
    odometry = Odometry()

    def run(seconds: float) -> None:
        for _ in range(round(seconds / 0.02)):
            emulator.step(0.02)
            for packet in port.packets():
                basic = packet["basic_sensor_data"]
                odometry.update(basic.left_encoder, basic.right_encoder, basic.timestamp_ms)

    run(0.02)  # baseline
    port.send(p.BaseControl(200, 0))
    run(2.0)
    assert emulator.commanded == (200, 0)
    assert emulator.pose == pytest.approx((0.4, 0.0, 0.0), abs=1e-3)
    assert (odometry.x_m, odometry.y_m) == pytest.approx((0.4, 0.0), abs=2e-3)
    assert odometry.v_m_s == pytest.approx(0.2, abs=0.01)
    port.send(p.BaseControl(115, 1))  # 1 rad/s on the spot
    run(math.pi / 2)
    assert emulator.pose[2] == pytest.approx(math.pi / 2, abs=0.03)
    assert odometry.theta_rad == pytest.approx(emulator.pose[2], abs=0.01)
    assert (odometry.x_m, odometry.y_m) == pytest.approx(emulator.pose[:2], abs=3e-3)
    port.send(p.BaseControl(-150, 300))  # reverse along an arc, long enough to wrap the encoders
    run(8.0)
    x, y, theta = emulator.pose
    assert (odometry.x_m, odometry.y_m) == pytest.approx((x, y), abs=0.03)
    assert math.remainder(odometry.theta_rad - theta, math.tau) == pytest.approx(0.0, abs=0.03)


def test_without_limits_the_wheels_take_a_command_at_once():
    """The firmware's way (the default): the host's driver limits, the base does not."""
    with KobukiEmulator(stepped=True) as emulator:
        host = Port(emulator.path)
        host.send(p.BaseControl(400, 0))
        emulator.step(0.02)
        assert emulator.velocity[0] == pytest.approx(0.4)
        host.close()


def test_acceleration_limits_when_asked_ramp_the_wheels(tmp_path):
    with KobukiEmulator(stepped=True, accel_limits=True) as emulator:
        host = Port(emulator.path)
        host.send(p.BaseControl(400, 0))
        emulator.step(0.1)
        assert emulator.velocity[0] == pytest.approx(0.5 * 0.1)
        emulator.step(1.0)
        assert emulator.velocity[0] == pytest.approx(0.4)
        host.send(p.BaseControl(0, 0))
        emulator.step(0.5)
        assert emulator.velocity[0] == pytest.approx(0.4 - 0.6 * 0.5)
        host.close()


def test_contact_faults_and_buttons_show_in_the_feedback(emulator, port):
    emulator.set_bumper(0x04)
    emulator.set_cliff(0x02)
    emulator.set_wheel_drop(0x01)
    emulator.press_button(1, duration_s=0.1)
    emulator.step(0.2)
    basics = [packet["basic_sensor_data"] for packet in port.packets()]
    assert all((b.bumper, b.cliff, b.wheel_drop) == (0x04, 0x02, 0x01) for b in basics)
    assert [b.buttons for b in basics] == [0x02] * 4 + [0] * 6
    emulator.set_bumper(0)
    emulator.step(0.02)
    assert port.packets()[0]["basic_sensor_data"].bumper == 0


def test_garbage_corruption_and_silence(emulator, port):
    emulator.inject_garbage(b"\x00\xaa\x55\x10junk")
    emulator.corrupt_next(2)
    emulator.step(0.1)
    assert len(port.packets()) == 3
    assert port.parser.stats.rejected_packets >= 2
    emulator.silence(True)
    emulator.step(0.1)
    assert port.read_raw() == b""
    port.send(p.BaseControl(50, 0))
    emulator.step(0.02)
    assert emulator.commanded == (50, 0)  # still obeys while silent
    emulator.silence(False)
    emulator.step(0.1)
    assert len(port.packets()) == 5


def test_disconnect_and_reconnect_keep_the_link(emulator, port, tmp_path):
    link = str(tmp_path / "kobuki")
    emulator.disconnect()
    assert not os.path.lexists(link)
    emulator.step(0.1)  # time goes on without a wire
    try:  # the host side sees the device go away: end of file or an I/O error
        gone = os.read(port.fd, 100) == b""
    except OSError:
        gone = True
    assert gone
    emulator.reconnect()
    assert os.path.islink(link) and os.path.exists(link) and emulator.path == link
    again = Port(link)
    again.send(p.BaseControl(80, 0))
    emulator.step(0.04)
    assert len(again.packets()) == 2
    assert emulator.commanded == (80, 0)
    again.close()


def test_held_steps_go_out_with_the_next_write_in_order(tmp_path):
    """A held step writes nothing; the next write carries its packets first, the bytes on the line the
    same as an unheld run's."""
    lines = []
    for hold in (False, True):
        with KobukiEmulator(stepped=True, link=str(tmp_path / f"kobuki-{hold}"), accel_limits=False) as emu:
            host = Port(emu.path)
            emu.step(0.1, hold=hold)
            held = host.read_raw()
            emu.step(0.06)
            lines.append((held, host.read_raw()))
            host.close()
    (unheld_first, unheld_rest), (held_first, held_rest) = lines
    assert held_first == b""
    assert held_rest == unheld_first + unheld_rest
    stamps = [p.decode_feedback(payload)["basic_sensor_data"].timestamp_ms
              for payload in p.StreamParser().feed(held_rest)]
    assert stamps == list(range(20, 161, 20))
