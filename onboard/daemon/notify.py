"""sd_notify without a library: tell systemd we are ready, how we are, and that we are alive.

systemd passes a datagram socket in $NOTIFY_SOCKET (a path, or ``@name`` in the abstract namespace)
to a Type=notify service. A message is newline-separated KEY=VALUE lines: READY=1, STATUS=...,
WATCHDOG=1, STOPPING=1. With WatchdogSec= set, systemd also passes $WATCHDOG_USEC (and
$WATCHDOG_PID) and kills the service when no WATCHDOG=1 arrives within that time; we ping at half the
interval and only while the control loop is healthy, so a hung loop is restarted.

Outside systemd ($NOTIFY_SOCKET unset) every call is a no-op.
"""

from __future__ import annotations

import logging
import os
import socket
import time
from collections.abc import Callable, Mapping

log = logging.getLogger(__name__)


class Notifier:
    """Sends sd_notify messages; ``Notifier.from_environment()`` is what the daemon uses."""

    def __init__(
        self,
        socket_address: str | None,
        *,
        watchdog_interval_s: float | None = None,
        now: Callable[[], float] = time.monotonic,
    ):
        self.address = socket_address or None
        # Ping at half the interval systemd enforces.
        self.ping_period_s = watchdog_interval_s / 2.0 if watchdog_interval_s else None
        self._now = now
        self._last_ping: float | None = None
        self._socket: socket.socket | None = None
        self._warned = False

    @classmethod
    def from_environment(cls, environ: Mapping[str, str] | None = None, **kwargs) -> Notifier:
        env = os.environ if environ is None else environ
        interval = None
        usec, pid = env.get("WATCHDOG_USEC"), env.get("WATCHDOG_PID")
        if usec and usec.isdigit() and int(usec) > 0 and (not pid or pid == str(os.getpid())):
            interval = int(usec) / 1e6
        return cls(env.get("NOTIFY_SOCKET"), watchdog_interval_s=interval, **kwargs)

    @property
    def enabled(self) -> bool:
        return self.address is not None

    def send(self, **fields: object) -> bool:
        """One datagram of KEY=VALUE lines; False (and one warning) when it cannot be sent."""
        if self.address is None:
            return False
        message = "\n".join(f"{key}={value}" for key, value in fields.items()).encode()
        address = "\0" + self.address[1:] if self.address.startswith("@") else self.address
        try:
            if self._socket is None:
                self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM | socket.SOCK_CLOEXEC)
            self._socket.sendto(message, address)
            return True
        except OSError as exc:
            if not self._warned:
                log.warning("sd_notify to %s failed: %s", self.address, exc)
                self._warned = True
            return False

    def ready(self, status: str | None = None) -> bool:
        return self.send(READY=1, **({"STATUS": status} if status else {}))

    def status(self, text: str) -> bool:
        return self.send(STATUS=text.replace("\n", " "))

    def stopping(self, status: str | None = None) -> bool:
        return self.send(STOPPING=1, **({"STATUS": status} if status else {}))

    def watchdog(self, healthy: bool) -> bool:
        """Ping WATCHDOG=1 when due (half of $WATCHDOG_USEC) and only if ``healthy``."""
        if self.ping_period_s is None or not healthy:
            return False
        now = self._now()
        if self._last_ping is not None and now - self._last_ping < self.ping_period_s:
            return False
        self._last_ping = now
        return self.send(WATCHDOG=1)

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None
