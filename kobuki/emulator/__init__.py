"""A virtual Kobuki base for tests, drills and software in the loop.

- :mod:`~kobuki.emulator.virtual_base`: :class:`KobukiEmulator`, the base's side of the serial line on a
  pseudo-terminal (commands obeyed, feedback streamed at 50 Hz, faults);
- :mod:`~kobuki.emulator.motion`: how it moves (:class:`RobotMotion`).
"""

from kobuki.emulator.motion import RobotMotion
from kobuki.emulator.virtual_base import FEEDBACK_PERIOD_S, KobukiEmulator

__all__ = ["FEEDBACK_PERIOD_S", "KobukiEmulator", "RobotMotion"]
