"""Feedback sub-payloads: byte-exact layouts from the reference, SI values, the table of ids."""

from __future__ import annotations

import pytest

from kobuki import protocol as p


def test_basic_sensor_data_layout():
    data = bytes.fromhex("34 12 04 02 01 FE FF 02 01 F6 0A 02 06 A5 01")
    record = p.decode_feedback(bytes([1, 15]) + data)["basic_sensor_data"]
    assert record == p.BasicSensorData(
        timestamp_ms=0x1234,
        bumper=4,
        wheel_drop=2,
        cliff=1,
        left_encoder=0xFFFE,
        right_encoder=0x0102,
        left_pwm=-10,
        right_pwm=10,
        buttons=2,
        charger=6,
        battery=0xA5,
        overcurrent=1,
    )
    assert record.battery_v == pytest.approx(16.5)
    assert record.battery_percent == pytest.approx(100.0)


def test_feedback_layouts():
    payload = bytes.fromhex(
        "03 03 01 02 04"  # docking IR right, central, left
        "04 07 10 27 F0 D8 00 00 00"  # inertial: angle 100.00 deg, rate -100.00 deg/s
        "05 06 01 00 02 00 FF 0F"  # cliff ADC
        "06 02 0A 14"  # current 0.1 A, 0.2 A
        "0D 0E 07 06 01 00 02 00 03 00 FF FF 00 00 FF 7F"  # raw gyro, 2 samples
        "10 10 05 00 01 00 02 00 03 00 04 00 00 00 00 00 00 00"  # GPI
        "0A 04 03 02 01 00"  # hardware 1.2.3
        "0B 04 00 02 01 00"  # firmware 1.2.0
        "13 0C 01 00 00 00 02 00 00 00 03 00 00 00"  # UDID
        "15 0D 00 A0 86 01 00 64 00 00 00 D0 07 00 00"  # controller info
    )
    records = p.decode_feedback(payload)
    assert records["docking_ir"] == p.DockingIR(1, 2, 4)
    assert records["inertial"].angle == 10000 and records["inertial"].angle_rate == -10000
    assert records["inertial"].angle_rad == pytest.approx(1.7453292519943295)
    assert records["cliff_adc"] == p.CliffADC(1, 2, 4095)
    assert (records["current"].left_a, records["current"].right_a) == pytest.approx((0.1, 0.2))
    assert records["raw_gyro"] == p.RawGyro(7, ((1, 2, 3), (-1, 0, 32767)))
    x, y, z = records["raw_gyro"].samples_rad_s[0]
    k = 0.00875 * 3.141592653589793 / 180
    assert (x, y, z) == pytest.approx((-2 * k, 1 * k, 3 * k))
    assert records["general_purpose_input"] == p.GeneralPurposeInput(5, (1, 2, 3, 4))
    assert records["hardware_version"].text == "1.2.3"
    assert records["firmware_version"] == p.FirmwareVersion(patch=0, minor=2, major=1)
    assert records["unique_device_id"] == p.UniqueDeviceId(1, 2, 3)
    assert records["controller_info"] == p.ControllerInfo(0, 100000, 100, 2000)


def test_old_two_byte_hardware_version():
    assert p.decode_feedback(bytes.fromhex("0A 02 04 03"))["hardware_version"] == p.HardwareVersion(4, 3, 0)


def test_the_feedback_table_covers_the_reference():
    assert sorted(p.FEEDBACK) == [1, 3, 4, 5, 6, 10, 11, 13, 16, 19, 21]
