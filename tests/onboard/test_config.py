"""Configuration (onboard/config.py): TOML, validation naming the bad key, overrides; the example file."""

import re
import typing
from pathlib import Path

import pytest

from onboard.config import DaemonConfig, load_config
from onboard.errors import ConfigError

EXAMPLE = Path(__file__).resolve().parents[2] / "systemd" / "racer.toml.example"


def write(tmp_path, text):
    path = tmp_path / "racer.toml"
    path.write_text(text)
    return path


def test_file_values_and_flag_overrides(tmp_path):
    path = write(tmp_path, '[drive]\nspeed_scale = 0.5\n[run]\ntrack = "left"\nstart = "L"\npairs = 15\n')
    config = load_config(path, {"run.start": "R", "policy.path": None})
    assert config.drive.speed_scale == 0.5 and config.run.track == "left" and config.run.pairs == 15
    assert config.run.start == "R"  # the flag wins
    assert config.policy.path == "pursuit"  # an unset flag leaves the default


@pytest.mark.parametrize(
    "text, key",
    [
        ('[drive]\nspeed_scale = "fast"\n', "drive.speed_scale"),
        ("[drive]\nspeed_scale = -1\n", "drive.speed_scale"),
        ("[drive]\nsped_scale = 1\n", "drive.sped_scale"),
        ("[drve]\n", "[drve]"),
        ('[run]\nstart = "X"\n', "run.start"),
        ('[run]\nfinish = "gate"\n', "run.finish"),
        ("[run]\npairs = 0\n", "run.pairs"),
        ("[run]\nautostart = 1\n", "run.autostart"),
        ("[drive]\nlinear_speed_m_s = 2.0\n", "drive.linear_speed_m_s"),
        ("[drive]\nlinear_speed_m_s = 0.2\nspeed_scale = 0.5\n", "drive.linear_speed_m_s"),
        ('[log]\nlevel = "LOUD"\n', "log.level"),
        ("policy = 3\n", "policy"),
        ("[run\n", "not valid TOML"),
    ],
)
def test_a_bad_file_names_the_bad_key(tmp_path, text, key):
    with pytest.raises(ConfigError) as err:
        load_config(write(tmp_path, text))
    assert key in str(err.value) and err.value.exit_code == 2


def test_a_bad_flag_is_refused_like_a_bad_file():
    with pytest.raises(ConfigError, match="drive.speed_scale"):
        load_config(None, {"drive.speed_scale": 0.0})


def test_missing_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.toml")


def test_the_example_documents_every_key_and_loads_as_the_defaults():
    text = EXAMPLE.read_text()
    assert load_config(EXAMPLE) == DaemonConfig()
    documented, section = set(), None
    for line in text.splitlines():
        if m := re.match(r"^\[([a-z_.]+)\]", line):
            section = m.group(1)
        elif (m := re.match(r"^#? ?([a-z_]+) = ", line)) and section:
            documented.add(f"{section}.{m.group(1)}")
    expected = set()
    for name, cls in typing.get_type_hints(DaemonConfig).items():
        expected |= {f"{name}.{key}" for key in typing.get_type_hints(cls) if key != "options"}
    assert expected <= documented, expected - documented
    assert "[camera.options]" in text
