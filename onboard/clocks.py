"""The clocks the robot's loop runs on: the robot's own, and virtual time for tests and simulation.

A clock is anything with ``now()`` (seconds on a monotonic base, the base frames are stamped on) and
``sleep_until(t)``. The camera sources and the Kobuki driver take a plain callable for ``now``;
pass ``clock.now``.
"""

from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float:
        """Seconds on a monotonic time base (frames must be stamped on the same base)."""

    def sleep_until(self, t: float) -> None:
        """Return at ``t`` (at once when ``t`` has passed)."""


class Stepper(Protocol):
    def advance_to(self, t: float) -> None:
        """Move a simulated world to virtual time ``t``, calling the clock's ``advance`` on the way."""


class MonotonicClock:
    """The robot's clock: time.monotonic, real sleeps."""

    def now(self) -> float:
        return time.monotonic()

    def sleep_until(self, t: float) -> None:
        delay = t - time.monotonic()
        if delay > 0:
            time.sleep(delay)


class VirtualClock:
    """Virtual seconds: time moves only when the clock's user sleeps.

    - ``world``: a simulated world (the software in the loop's) that ``sleep_until(t)`` steps to ``t``
      instead of waiting; the world moves the reading with ``advance`` as it goes.
    - ``realtime``: virtual time is also paced to the wall clock (a lap takes as long as on the robot).
    - ``follow_compute``: the time spent computing between sleeps (perf_counter) passes as well, so a
      slow cycle is late on virtual time exactly as it would be on the robot and deadline misses count.

    ``now()`` is safe to call from other threads (the Kobuki driver's): it reads one float.
    """

    def __init__(self, start_s: float = 0.0, *, world: Stepper | None = None, realtime: bool = False,
                 follow_compute: bool = False):
        self.world = world
        self.realtime = realtime
        self._now = float(start_s)
        self._follow = follow_compute
        self._mark = time.perf_counter()
        self._wall_origin: tuple[float, float] | None = None  # (virtual, wall) when pacing began

    def now(self) -> float:
        if self._follow:
            mark = time.perf_counter()
            self._now += mark - self._mark
            self._mark = mark
        return self._now

    def sleep_until(self, t: float) -> None:
        if float(t) <= self.now():
            return
        if self.world is None:
            self.advance(t)
        else:
            self.world.advance_to(t)  # steps the world and calls advance() along the way

    def sleep(self, seconds: float) -> None:
        self.sleep_until(self.now() + seconds)

    def advance(self, t: float) -> None:
        """Move the reading forward to ``t`` (with ``realtime``, not before the wall clock is there)."""
        t = float(t)
        if t <= self._now:
            return
        if self.realtime:
            if self._wall_origin is None:
                self._wall_origin = (self._now, time.monotonic())
            virtual0, wall0 = self._wall_origin
            delay = wall0 + (t - virtual0) - time.monotonic()
            if delay > 0:
                time.sleep(delay)
        self._now = t
