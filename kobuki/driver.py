"""The Kobuki serial driver: one I/O thread, the latest record of each kind, and a command keepalive.

The firmware keeps executing the last base command forever, so the driver is what makes motion safe:

- the current command is re-sent after every feedback packet (50 Hz, as kobuki_core's driver), and at
  ``keepalive_hz`` while no packets arrive;
- a command not refreshed by ``set_velocity`` within ``command_timeout_s`` becomes zero by itself;
- ``stop()`` sends zero at once and holds it; ``close()`` sends zero before closing the port.

Acceleration, as kobuki_core: ``set_velocity`` sets a target (v, w); what is streamed is the target
through kobuki_core's acceleration limiter (kobuki.kinematics limit_acceleration, its default limits
unless ``acceleration_limits`` says otherwise, None for none), advanced at ``set_velocity`` and at
every feedback packet by the time since it last ran, so a step in the command becomes a ramp of
0.5 m/s^2 up and 0.6 m/s^2 down (3.5 and 4.2 rad/s^2). A stop is not ramped: ``stop()``, the command
timeout and ``close()`` send zero at once, as the safety rules expect of them. The base's firmware
takes each streamed command at once (the emulator does the same by default).

The link is alive while valid packets keep arriving (none for ``link_timeout_s`` means dead). Serial
faults never escape the I/O thread: the driver drops the port, commands nothing, and reopens the same
path every ``reconnect_interval_s`` until the device is back. All times are read from ``clock``
(time.monotonic by default, a virtual clock in software-in-the-loop runs).

Buttons are latched: the I/O thread compares every basic sensor record with the one before it, and
``pressed_buttons()`` returns the presses since its previous call, so a press shorter than the caller's
polling period is not lost.
"""

from __future__ import annotations

import errno
import math
import threading
import time
from collections.abc import Callable

import serial

from kobuki import protocol as p
from kobuki.errors import KobukiError
from kobuki.kinematics import (
    KOBUKI_CORE_LIMITS,
    AccelerationLimits,
    Odometry,
    OdometryState,
    limit_acceleration,
    velocity_to_speed_radius,
)

BAUD_RATE = 115200
REQUEST_INTERVAL_S = 0.5  # resend the version request this often while waiting for the answer
READ_TIMEOUT_S = 0.01  # the I/O thread wakes at least this often to keep the keepalive on time
WRITE_TIMEOUT_S = 0.1  # a full output buffer drops a command instead of blocking the caller
SUPPORTED_FIRMWARE_MAJOR = 1
# The longest time one run of the limiter accounts for: after a gap in the feedback (the link down) a
# new command ramps from where the limiter was, rather than jumping by the whole gap's worth.
MAX_LIMITER_STEP_S = 0.1


def open_serial(port: str) -> serial.Serial:
    """The port at 115200 8N1, no flow control, raw. Raises KobukiError with what to do about it."""
    try:
        return serial.Serial(
            port,
            BAUD_RATE,
            bytesize=serial.EIGHTBITS,
            parity=serial.PARITY_NONE,
            stopbits=serial.STOPBITS_ONE,
            xonxoff=False,
            rtscts=False,
            dsrdtr=False,
            timeout=READ_TIMEOUT_S,
            write_timeout=WRITE_TIMEOUT_S,
        )
    except (serial.SerialException, OSError) as exc:
        code = getattr(exc, "errno", None)
        if code == errno.ENOENT:
            raise KobukiError(
                f"no device at {port}: is the Kobuki switched on and plugged in? "
                "(systemd/60-kobuki.rules makes /dev/kobuki; or pass the port, e.g. /dev/ttyUSB0)"
            ) from None
        if code in (errno.EACCES, errno.EPERM):
            raise KobukiError(
                f"permission denied opening {port}: add your user to the dialout group "
                "(sudo usermod -aG dialout $USER, then log in again) or install "
                "systemd/60-kobuki.rules into /etc/udev/rules.d/"
            ) from None
        raise KobukiError(f"cannot open {port}: {exc}") from None


class KobukiDriver:
    def __init__(
        self,
        port: str = "/dev/kobuki",
        *,
        command_timeout_s: float = 0.6,
        link_timeout_s: float = 0.2,
        clock: Callable[[], float] = time.monotonic,
        connect_timeout_s: float = 2.0,
        keepalive_hz: float = 50.0,
        reconnect_interval_s: float = 0.25,
        acceleration_limits: AccelerationLimits | None = KOBUKI_CORE_LIMITS,
    ) -> None:
        self.port = port
        self.command_timeout_s = command_timeout_s
        self.link_timeout_s = link_timeout_s
        self.clock = clock
        self.connect_timeout_s = connect_timeout_s
        self.keepalive_period_s = 1.0 / keepalive_hz
        self.reconnect_interval_s = reconnect_interval_s
        self.acceleration_limits = acceleration_limits

        self._serial: serial.Serial | None = None
        self._io_lock = threading.Lock()  # guards the port: writes from any thread, reopen and close
        self._state_lock = threading.Lock()  # guards the command, the odometry and the button latch
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()
        self._firmware_seen = threading.Event()
        self._parser = p.StreamParser()
        self._latest: dict[str, tuple[p.Record, float]] = {}
        self._last_packet_t: float | None = None
        self._odometry = Odometry()
        self._target = (0.0, 0.0)  # (v m/s, w rad/s) asked for by set_velocity
        self._limited = (0.0, 0.0)  # the target through the acceleration limiter: what is streamed
        self._limited_t: float | None = None  # when the limiter last ran
        self._command = (0, 0)  # self._limited as the base's (speed mm/s, radius mm)
        self._command_t = 0.0
        self._buttons_down = 0  # the button mask of the newest basic sensor record of this connection
        self._buttons_pressed = 0  # presses (up -> down) since the last pressed_buttons()
        self._last_sent_t = -math.inf
        self._refused_firmware: p.FirmwareVersion | None = None
        self.reconnects = 0
        self.watchdog_stops = 0

    # ---- lifecycle -----------------------------------------------------------------------------------

    def open(self) -> KobukiDriver:
        """Open the port, check the firmware, start streaming the (zero) command.

        Raises KobukiError: missing port, permission denied, no answer within connect_timeout_s, or a
        firmware major version other than 1."""
        self._serial = open_serial(self.port)
        self._closing.clear()
        self._thread = threading.Thread(target=self._run, name="kobuki-driver", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + self.connect_timeout_s
        while not self._firmware_seen.is_set():
            self.send(p.RequestExtra(p.RequestExtra.ALL))
            remaining = deadline - time.monotonic()
            if remaining <= 0 or self._firmware_seen.wait(min(REQUEST_INTERVAL_S, remaining)):
                break
        if not self._firmware_seen.is_set():
            self._shutdown()
            raise KobukiError(
                f"no answer from a Kobuki on {self.port} within {self.connect_timeout_s:g} s "
                "(is the base switched on, and is this its port?)"
            )
        if self._refused_firmware is not None:
            self._shutdown()
            raise KobukiError(
                f"Kobuki firmware {self._refused_firmware.text} on {self.port} is not supported: "
                f"this driver needs firmware {SUPPORTED_FIRMWARE_MAJOR}.x"
            )
        return self

    def close(self) -> None:
        """Send zero, then close the port and stop the I/O thread."""
        self.stop()
        self._shutdown()

    def __enter__(self) -> KobukiDriver:
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def _shutdown(self) -> None:
        self._closing.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        self._thread = None
        self._drop_port()

    def _drop_port(self) -> None:
        with self._io_lock:
            port, self._serial = self._serial, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass
        with self._state_lock:
            self._odometry.rebase()  # another session's encoders are a new baseline, not motion
            # Presses of a lost connection are stale by the time the base is back; the next one starts
            # with every button up, as at open.
            self._buttons_down = self._buttons_pressed = 0
        self._parser = p.StreamParser()

    # ---- commands ------------------------------------------------------------------------------------

    def set_velocity(self, v_m_s: float, w_rad_s: float) -> None:
        """Command (v m/s, w rad/s): sent at once through the acceleration limiter, then streamed
        (ramping toward it) until not refreshed for command_timeout_s."""
        if not (math.isfinite(v_m_s) and math.isfinite(w_rad_s)):
            raise ValueError(f"velocity must be finite, got v={v_m_s} w={w_rad_s}")
        with self._state_lock:
            self._target = (v_m_s, w_rad_s)
            self._command_t = self.clock()
            self._run_limiter(self._command_t)
        self._send_command()

    def stop(self) -> None:
        """Zero velocity at once (not ramped), held until the next set_velocity."""
        with self._state_lock:
            self._zero()
        self._send_command()

    def _zero(self) -> None:
        """Target, limiter and command all zero (call with the state lock held)."""
        self._target = self._limited = (0.0, 0.0)
        self._command = (0, 0)

    def _run_limiter(self, now: float) -> None:
        """Move the streamed command toward the target by what the time since the limiter last ran
        allows (call with the state lock held)."""
        if self.acceleration_limits is None:
            self._limited = self._target
        else:
            since = 0.0 if self._limited_t is None else now - self._limited_t
            dt_s = min(max(since, 0.0), MAX_LIMITER_STEP_S)
            self._limited = limit_acceleration(self._limited, self._target, dt_s, self.acceleration_limits)
        self._limited_t = now
        self._command = velocity_to_speed_radius(*self._limited)

    def steady_until(self) -> float:
        """The clock time (s) up to which every packet's answer is the command streamed now: -inf while
        the limiter ramps, the command timeout for a nonzero target it has reached, +inf at rest."""
        with self._state_lock:
            if self._limited != self._target:
                return -math.inf
            return math.inf if self._target == (0.0, 0.0) else self._command_t + self.command_timeout_s

    @property
    def last_command(self) -> tuple[int, int]:
        """The base command being streamed (after the limiter): (speed_mm_s, radius_mm)."""
        return self._command

    def send(self, *records: p.Record) -> bool:
        """Write command records now; False when there is no port (or its buffer is full)."""
        with self._io_lock:
            port = self._serial
            if port is None:
                return False
            try:
                port.write(p.encode(*records))
                return True
            except serial.SerialTimeoutException:
                return False
            except (serial.SerialException, OSError, TypeError, AttributeError):
                return False  # the I/O thread notices the fault on its next read and reconnects

    def _send_command(self) -> None:
        with self._state_lock:
            now = self.clock()
            if self._target != (0.0, 0.0) and now - self._command_t > self.command_timeout_s:
                self._zero()
                self.watchdog_stops += 1
            speed, radius = self._command
            self._last_sent_t = now
        if self._refused_firmware is None:
            self.send(p.BaseControl(speed, radius))

    # ---- feedback ------------------------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self._serial is not None

    @property
    def alive(self) -> bool:
        """Whether a valid packet arrived within link_timeout_s."""
        last = self._last_packet_t
        return self.connected and last is not None and self.clock() - last < self.link_timeout_s

    def latest(self, name: str) -> tuple[p.Record, float] | None:
        """The newest record of a sub-payload kind (e.g. "basic_sensor_data") and its receive time."""
        return self._latest.get(name)

    def pressed_buttons(self) -> int:
        """The buttons pressed since the previous call (mask 0x01 B0, 0x02 B1, 0x04 B2), then cleared.

        A press is a button going down in one 50 Hz record after being up in the one before (a button
        down in a connection's first record counts too); holding a button is one press. Presses are
        kept until asked for, however seldom that is, and dropped with the port on a disconnect."""
        with self._state_lock:
            pressed, self._buttons_pressed = self._buttons_pressed, 0
        return pressed

    @property
    def odometry(self) -> OdometryState:
        """Wheel odometry since open: (x_m, y_m, theta_rad, v_m_s, w_rad_s)."""
        with self._state_lock:
            return self._odometry.state

    @property
    def parser_stats(self) -> p.ParserStats:
        return self._parser.stats

    def _on_packet(self, payload: bytes) -> None:
        now = self.clock()
        records = p.decode_feedback(payload)
        self._last_packet_t = now
        basic = records.get("basic_sensor_data")
        if basic is not None:
            with self._state_lock:
                self._odometry.update(basic.left_encoder, basic.right_encoder, basic.timestamp_ms)
                self._buttons_pressed |= basic.buttons & ~self._buttons_down
                self._buttons_down = basic.buttons
        firmware = records.get("firmware_version")
        if firmware is not None:
            refused = firmware.major != SUPPORTED_FIRMWARE_MAJOR
            self._refused_firmware = firmware if refused else None
            if refused:
                self.stop()
        if firmware is not None or self._firmware_seen.is_set():
            # kobuki_core: the limited command goes out after every packet
            with self._state_lock:
                self._run_limiter(now)
            self._send_command()
        # Published after the answer is sent: whoever waits for this packet (the software in the loop)
        # finds its answer sent; and open() returns only once the firmware's record can be read.
        for name, record in records.items():
            self._latest[name] = (record, now)
        if firmware is not None:
            self._firmware_seen.set()

    # ---- the I/O thread ------------------------------------------------------------------------------

    def _run(self) -> None:
        while not self._closing.is_set():
            port = self._serial
            if port is None:
                self._reconnect()
                continue
            try:
                data = port.read(port.in_waiting or 1)
            except (serial.SerialException, OSError, TypeError, AttributeError):
                # Cable pulled or device gone (pyserial raises a SerialException or, when the port is
                # closed underneath it, assorted errors): drop it and start looking for it again.
                self._drop_port()
                continue
            for payload in self._parser.feed(data):
                self._on_packet(payload)
            if self._firmware_seen.is_set() and self.clock() - self._last_sent_t >= self.keepalive_period_s:
                self._send_command()

    def _reconnect(self) -> None:
        if self._closing.wait(self.reconnect_interval_s):
            return
        try:
            port = open_serial(self.port)
        except KobukiError:
            return
        with self._io_lock:
            self._serial = port
        self.reconnects += 1
        self.send(p.RequestExtra(p.RequestExtra.ALL))
