"""The live realsense source without a camera: the SDK's absence, no camera, [camera.options] checked
and applied (against a software sensor with the D435 colour sensor's option ranges)."""

from __future__ import annotations

import sys

import pytest

from onboard.camera.realsense import ColourOptions, SdkMissing, import_pyrealsense2
from onboard.camera.uri import open_camera
from onboard.errors import ConfigError, RacerError


def test_without_the_sdk_it_is_one_line_naming_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import fails as when not installed
    with pytest.raises(SdkMissing, match=r"'realsense' extra.*aruco-racer\[onboard,realsense\].*v4l2:auto"):
        import_pyrealsense2()
    assert SdkMissing.exit_code == 3


def test_no_camera_connected_is_one_clear_line(rs):
    if len(rs.context().query_devices()):
        pytest.skip("a RealSense camera is connected here")
    with pytest.raises(RacerError, match="no RealSense camera connected"):
        open_camera("realsense", exposure_ms=10.0)


def test_an_unknown_option_names_the_known_ones(rs):
    with pytest.raises(ConfigError, match="exposure unknown for RealSenseSource.*exposure_ms"):
        open_camera("realsense", exposure=100)


@pytest.fixture
def colour_sensor(rs):
    """A software sensor with the D435 colour sensor's options and ranges (exposure in 100 us)."""
    device = rs.software_device()
    sensor = device.add_sensor("RGB Camera")
    for option, low, high, default in [
        (rs.option.enable_auto_exposure, 0, 1, 1),
        (rs.option.exposure, 1, 10000, 156),
        (rs.option.gain, 0, 128, 64),
        (rs.option.auto_exposure_priority, 0, 1, 1),
        (rs.option.enable_auto_white_balance, 0, 1, 1),
        (rs.option.white_balance, 2800, 6500, 4600),
    ]:
        # pyrealsense2 2.59 takes option_range's last two as (default, step), though its doc says
        # (step, default): range.default and range.step read back what is meant
        sensor.add_option(option, rs.option_range(low, high, default, 1), True)
        sensor.set_option(option, default)
    yield sensor
    del device  # the device lives as long as the test uses its sensor


def test_options_are_set_in_the_sensors_units(rs, colour_sensor):
    ColourOptions(exposure_ms=8.0, gain=32, auto_exposure_priority=False, white_balance_k=4000).apply(
        rs, colour_sensor
    )
    get = colour_sensor.get_option
    assert get(rs.option.enable_auto_exposure) == 0  # a manual exposure turns auto exposure off
    assert get(rs.option.exposure) == 80  # 8 ms in 100 us units
    assert get(rs.option.gain) == 32 and get(rs.option.auto_exposure_priority) == 0
    assert get(rs.option.enable_auto_white_balance) == 0 and get(rs.option.white_balance) == 4000


def test_auto_exposure_without_priority_keeps_the_rest(rs, colour_sensor):
    ColourOptions(auto_exposure=True, auto_exposure_priority=False).apply(rs, colour_sensor)
    assert colour_sensor.get_option(rs.option.enable_auto_exposure) == 1
    assert colour_sensor.get_option(rs.option.exposure) == 156  # untouched


def test_an_out_of_range_value_names_the_sensors_range_in_the_keys_units(rs, colour_sensor):
    with pytest.raises(ConfigError, match=r"exposure_ms: 2000 is outside the sensor's 0.1..1000"):
        ColourOptions(exposure_ms=2000.0).apply(rs, colour_sensor)
    with pytest.raises(ConfigError, match=r"gain: 200 is outside the sensor's 0..128"):
        ColourOptions(gain=200).apply(rs, colour_sensor)


def test_an_option_the_sensor_lacks_is_one_line(rs):
    device = rs.software_device()
    sensor = device.add_sensor("RGB Camera")
    with pytest.raises(RacerError, match="camera.options.auto_exposure: the colour sensor has no"):
        ColourOptions(gain=10).apply(rs, sensor)


def test_manual_settings_contradicting_auto_exposure_are_refused():
    with pytest.raises(ConfigError, match="exposure_ms sets a manual exposure"):
        ColourOptions(auto_exposure=True, exposure_ms=5.0)
    with pytest.raises(ConfigError, match="gain applies with manual exposure"):
        ColourOptions(auto_exposure=True, gain=5)
