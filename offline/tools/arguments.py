"""Argument helpers of the workstation's commands (offline/cli/): track specs as option values."""

from __future__ import annotations

import argparse
import re

from onboard.errors import ConfigError


def accept_track_specs(parser: argparse.ArgumentParser) -> None:
    """Let `parser` read a spec that starts with a minus sign (a left turn, "-90,45") as a value.

    argparse takes any word starting with "-" for an option unless it looks like a negative number;
    widening its notion of a number to spec strings makes "--track -90,45" work without "=".
    """
    parser._negative_number_matcher = re.compile(r"^-\d[\d.,@x+-]*$")


def check_track_specs(specs: list[str]) -> None:
    """Refuse a track spec that cannot be built, before anything runs: a one-line ConfigError."""
    from offline.world.track import TrackSpecError, parse_spec

    for spec in specs:
        try:
            parse_spec(spec)
        except TrackSpecError as exc:
            raise ConfigError(str(exc)) from None
