"""offline/tools/arguments.py: track specs that start with a minus sign are values; bad specs fail first."""

from __future__ import annotations

import argparse

import pytest

from offline.tools.arguments import accept_track_specs, check_track_specs
from onboard.errors import ConfigError


def test_a_left_turn_spec_is_an_option_value():
    parser = argparse.ArgumentParser()
    parser.add_argument("--track", action="append")
    parser.add_argument("spec", nargs="?")
    accept_track_specs(parser)
    args = parser.parse_args(["--track", "-90,45", "--track", "-135@6x20,60", "-45x3"])
    assert args.track == ["-90,45", "-135@6x20,60"] and args.spec == "-45x3"
    with pytest.raises(SystemExit):
        parser.parse_args(["--bogus"])


def test_a_bad_spec_is_a_one_line_config_error():
    check_track_specs(["left", "-90,45", "oval-cw"])
    with pytest.raises(ConfigError, match="'sideways'") as caught:
        check_track_specs(["left", "sideways"])
    assert "\n" not in str(caught.value)
