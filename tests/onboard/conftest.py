"""Fixtures of the onboard tests: a Kobuki emulator on a pty, started and closed around a test."""

from __future__ import annotations

import pytest


@pytest.fixture
def emulator():
    from kobuki.emulator import KobukiEmulator

    emu = KobukiEmulator()
    emu.start()
    yield emu
    emu.close()
