"""Errors of the Kobuki layer that a user can act on (missing port, no answer, wrong firmware)."""


class KobukiError(Exception):
    """An expected Kobuki failure; the `racer` command prints it as one line and exits non-zero."""

    exit_code = 1
