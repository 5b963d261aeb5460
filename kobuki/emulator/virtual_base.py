"""A virtual Kobuki base on a pseudo-terminal: the base's side of the serial line.

The emulator owns the master side of a pty; the driver (or any serial program) opens the slave path
exactly as it would open /dev/kobuki. Commands are parsed with the same protocol code the driver
uses; the commanded (speed, radius) moves the base through :mod:`kobuki.emulator.motion` (exact
arcs; acceleration limits only when asked). Feedback is streamed every 20 ms of emulated time in
packets shaped like the real base's: basic sensor data, docking IR, inertial, cliff ADC, current,
raw gyro (2 or 3 samples) and general-purpose input in one packet (LEN 0x4D with 2 gyro samples).
Request-extra is answered with hardware version, firmware version and unique device id;
get-controller-gain with the controller info.

Time: with ``stepped=False`` a thread follows ``clock`` in real time. With ``stepped=True`` nothing
moves until the caller calls ``step(dt_s)``, which reads every pending command byte (non-blocking),
then integrates ``dt_s`` of emulated time and emits the feedback packets due in it; ``step(0)`` only
answers what has arrived. A software-in-the-loop run drives it from a virtual clock.

Faults for tests and drills: press_button, set_bumper, set_cliff, set_wheel_drop, inject_garbage,
corrupt_next, silence, disconnect / reconnect (the pty vanishes and a new one appears; a ``link``
symlink, if given, follows it like the udev /dev/kobuki link).
"""

from __future__ import annotations

import math
import os
import select
import threading
import time
import tty
from collections.abc import Callable

from kobuki import protocol as p
from kobuki.emulator.motion import RobotMotion
from kobuki.errors import KobukiError
from kobuki.kinematics import KOBUKI_CORE_LIMITS, TICKS_PER_M, AccelerationLimits, speed_radius_to_velocity

FEEDBACK_PERIOD_S = 0.02  # the base streams at 50 Hz
GYRO_RATE_HZ = 108.0  # raw gyro samples per second: 2 or 3 per packet
_TIME_EPSILON_S = 1e-9  # so that a packet due at exactly the end of a step is emitted in that step
# The cliff mask bits in the order of the cliff ADC channels: right, centre, left.
_CLIFF_BITS = (p.BasicSensorData.CLIFF_RIGHT, p.BasicSensorData.CLIFF_CENTRE, p.BasicSensorData.CLIFF_LEFT)


def _rounded_int16(value: float) -> int:
    return max(-32768, min(32767, round(value)))


class KobukiEmulator:
    def __init__(
        self,
        *,
        link: str | None = None,
        stepped: bool = False,
        accel_limits: bool | AccelerationLimits = False,
        motion: RobotMotion | None = None,
        clock: Callable[[], float] = time.monotonic,
        hardware_version: tuple[int, int, int] = (1, 0, 4),
        firmware_version: tuple[int, int, int] = (1, 2, 0),
        udid: tuple[int, int, int] = (0x4B4F4255, 0x4B49454D, 0x00000001),
        battery_v: float = 16.2,
    ) -> None:
        """Versions are (major, minor, patch). accel_limits: False (the firmware's way: the wheels take
        each command at once; the driver limits), True for kobuki_core's defaults, or explicit
        AccelerationLimits, for a host that does not limit. motion: the ground truth to move (anything
        with RobotMotion's interface, e.g. a physics engine's body; accel_limits then does not apply),
        by default RobotMotion's exact arcs."""
        self.link = link
        self.stepped = stepped
        self._clock = clock
        if motion is None:
            motion = RobotMotion(KOBUKI_CORE_LIMITS if accel_limits is True else accel_limits or None)
        self._motion = motion
        self.hardware_version = hardware_version
        self.firmware_version = firmware_version
        self.udid = udid
        self.battery_v = battery_v

        self._master_fd: int | None = None
        self._slave_fd: int | None = None
        self._slave_path: str | None = None
        self._parser = p.StreamParser()
        self._lock = threading.RLock()
        self._thread: threading.Thread | None = None
        self._closing = threading.Event()

        self._time_s = 0.0  # emulated time since start
        self._packets_emitted = 0  # feedback packet k is due at (k + 1) * FEEDBACK_PERIOD_S
        self._commanded = (0, 0)
        self._gyro_phase = 0.0
        self._gains = p.ControllerInfo(
            0, p.SetControllerGain.DEFAULT_P, p.SetControllerGain.DEFAULT_I, p.SetControllerGain.DEFAULT_D
        )
        self.outputs = p.GeneralPurposeOutput.DEFAULT
        self.last_sound: p.Record | None = None
        self.commands_received = 0

        self._bumper = self._cliff = self._wheel_drop = 0
        self._buttons_until: dict[int, float] = {}  # button bit -> emulated time it is released
        self._corrupt_remaining = 0
        self._silent = False
        self._held: list[bytes] = []  # packets of held steps, not yet written

    # ---- lifecycle -----------------------------------------------------------------------------------

    def start(self) -> KobukiEmulator:
        with self._lock:
            self._open_pty()
        if not self.stepped:
            self._closing.clear()
            self._thread = threading.Thread(target=self._run_real_time, name="kobuki-emulator", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        self._closing.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        with self._lock:
            self._close_pty()

    def __enter__(self) -> KobukiEmulator:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def path(self) -> str:
        """What a driver opens: the stable link if one was asked for, else the current pty slave."""
        return self.link or self._slave_path or ""

    @property
    def connected(self) -> bool:
        return self._master_fd is not None

    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        # Holding the slave open keeps the pty alive (and its raw settings) between driver sessions.
        self._master_fd, self._slave_fd = master, slave
        self._slave_path = os.ttyname(slave)
        self._parser = p.StreamParser()
        if self.link:
            try:
                self._make_link()
            except (OSError, KobukiError):
                self._close_pty()
                raise

    def _make_link(self) -> None:
        """Point the link at the current pty; an existing symlink (a stale one) is replaced, anything
        else at that path is refused."""
        if os.path.lexists(self.link) and not os.path.islink(self.link):
            raise KobukiError(f"{self.link} exists and is not a symlink: choose another --link path")
        temporary = f"{self.link}.{os.getpid()}.tmp"
        try:
            if os.path.lexists(temporary):
                os.unlink(temporary)
            os.symlink(self._slave_path, temporary)
            os.replace(temporary, self.link)
        except OSError as exc:
            raise KobukiError(f"cannot make the link {self.link}: {exc.strerror}") from None

    def _close_pty(self) -> None:
        if self.link and os.path.islink(self.link):
            os.unlink(self.link)
        for fd in (self._master_fd, self._slave_fd):
            if fd is not None:
                os.close(fd)
        self._master_fd = self._slave_fd = None

    def disconnect(self) -> None:
        """The cable is pulled: the pty (and the link) disappear; the driver's reads fail."""
        with self._lock:
            self._close_pty()

    def reconnect(self) -> None:
        """The cable is back: a new pty, and the link points at it."""
        with self._lock:
            if self._master_fd is None:
                self._open_pty()

    # ---- state and faults ----------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        """Emulated time since start."""
        return self._time_s

    @property
    def pose(self) -> tuple[float, float, float]:
        """Ground truth (x_m, y_m, theta_rad) of the robot's centre."""
        with self._lock:
            return self._motion.x_m, self._motion.y_m, self._motion.theta_rad

    def set_pose(self, x_m: float, y_m: float, theta_rad: float) -> None:
        """Move the robot without touching the encoders or the gyro heading."""
        with self._lock:
            self._motion.x_m, self._motion.y_m, self._motion.theta_rad = x_m, y_m, theta_rad

    @property
    def commanded(self) -> tuple[int, int]:
        """The last base-control command received: (speed_mm_s, radius_mm)."""
        return self._commanded

    @property
    def velocity(self) -> tuple[float, float]:
        """The robot's actual (v_m_s, w_rad_s) (after the acceleration limits, when on)."""
        return self._motion.v_m_s, self._motion.w_rad_s

    def press_button(self, n: int, duration_s: float = 0.1) -> None:
        """Hold button Bn (0, 1 or 2) for duration_s of emulated time."""
        with self._lock:
            self._buttons_until[1 << n] = self._time_s + duration_s

    def set_bumper(self, mask: int) -> None:
        """0x01 right, 0x02 centre, 0x04 left; held until changed."""
        self._bumper = mask

    def set_cliff(self, mask: int) -> None:
        """0x01 right, 0x02 centre, 0x04 left; held until changed."""
        self._cliff = mask

    def set_wheel_drop(self, mask: int) -> None:
        """0x01 right, 0x02 left; held until changed."""
        self._wheel_drop = mask

    def inject_garbage(self, data: bytes) -> None:
        """Write raw bytes into the feedback stream now."""
        with self._lock:
            self._write(data)

    def corrupt_next(self, n: int = 1) -> None:
        """Send the next n feedback packets with a wrong checksum."""
        with self._lock:
            self._corrupt_remaining += n

    def silence(self, on: bool = True) -> None:
        """Stop (or resume) all output while still obeying commands."""
        self._silent = on

    # ---- time ----------------------------------------------------------------------------------------

    def step(self, dt_s: float, *, hold: bool = False) -> None:
        """Read pending commands, then advance dt_s of emulated time, emitting the packets due; with
        ``hold`` they go out with the next write instead (for a caller that needs no answer between)."""
        with self._lock:
            self._read_commands()
            end_s = self._time_s + max(0.0, dt_s)
            while (self._packets_emitted + 1) * FEEDBACK_PERIOD_S <= end_s + _TIME_EPSILON_S:
                due_s = (self._packets_emitted + 1) * FEEDBACK_PERIOD_S
                self._integrate(due_s - self._time_s)
                self._packets_emitted += 1
                self._held.append(self._next_feedback())
            self._integrate(end_s - self._time_s)
            # The packets of a step (and of the held steps before it) in one write: a stepped run's
            # reader wakes once per write, not per packet (the bytes on the line are the same).
            if self._held and not hold:
                self._write(b"")

    def _run_real_time(self) -> None:
        last = self._clock()
        while not self._closing.is_set():
            with self._lock:
                master = self._master_fd
                wait_s = (self._packets_emitted + 1) * FEEDBACK_PERIOD_S - self._time_s
            wait_s = min(max(wait_s, 0.0), FEEDBACK_PERIOD_S)
            if master is None:
                self._closing.wait(wait_s)
            else:
                try:  # wake early for commands, so that they take effect (and get answers) at once
                    select.select([master], [], [], wait_s)
                except (OSError, ValueError):  # closed by disconnect() meanwhile
                    self._closing.wait(0.005)
            now = self._clock()
            self.step(now - last)
            last = now

    def _integrate(self, dt_s: float) -> None:
        if dt_s <= 0.0:
            return
        self._motion.advance(speed_radius_to_velocity(*self._commanded), dt_s)
        self._time_s += dt_s

    # ---- wire ----------------------------------------------------------------------------------------

    def _write(self, data: bytes) -> None:
        data, self._held = b"".join(self._held) + data, []  # held packets first, in order
        if self._master_fd is None or self._silent:
            return
        try:
            os.write(self._master_fd, data)
        except OSError:  # nobody reading and the pty buffer is full: the bytes are lost, as on a wire
            pass

    def _read_commands(self) -> None:
        if self._master_fd is None:
            return
        while True:
            try:
                data = os.read(self._master_fd, 4096)
            except OSError:  # BlockingIOError: nothing pending
                return
            if not data:
                return
            for payload in self._parser.feed(data):
                for record in p.decode_commands(payload):
                    self._obey(record)

    def _obey(self, command: p.Record) -> None:
        self.commands_received += 1
        if isinstance(command, p.BaseControl):
            self._commanded = (command.speed_mm_s, command.radius_mm)
        elif isinstance(command, p.RequestExtra):
            self._answer_request(command.flags)
        elif isinstance(command, p.GeneralPurposeOutput):
            self.outputs = command.flags
        elif isinstance(command, p.SetControllerGain):
            self._gains = p.ControllerInfo(command.gain_type, command.p, command.i, command.d)
        elif isinstance(command, p.GetControllerGain):
            self._write(p.encode(self._gains))
        elif isinstance(command, p.Sound | p.SoundSequence):
            self.last_sound = command

    def _answer_request(self, flags: int) -> None:
        records: list[p.Record] = []
        if flags & p.RequestExtra.HARDWARE_VERSION:
            major, minor, patch = self.hardware_version
            records.append(p.HardwareVersion(patch, minor, major))
        if flags & p.RequestExtra.FIRMWARE_VERSION:
            major, minor, patch = self.firmware_version
            records.append(p.FirmwareVersion(patch, minor, major))
        if flags & p.RequestExtra.UDID:
            records.append(p.UniqueDeviceId(*self.udid))
        if records:
            self._write(p.encode(*records))

    def _next_feedback(self) -> bytes:
        """The next stream packet as sent: with a broken checksum while corrupt_next(n) is pending."""
        packet = self.feedback_packet()
        if self._corrupt_remaining > 0:
            self._corrupt_remaining -= 1
            packet = packet[:-1] + bytes((packet[-1] ^ 0xFF,))
        return packet

    def feedback_packet(self) -> bytes:
        """The 50 Hz stream packet for the present state (advances the raw gyro's frame and phase)."""
        motion = self._motion
        left_m_s, right_m_s = motion.wheel_speeds
        self._gyro_phase += GYRO_RATE_HZ * FEEDBACK_PERIOD_S
        samples = min(3, max(2, int(self._gyro_phase)))
        self._gyro_phase -= samples
        # Sensor axes: robot x = -y_raw, y = x_raw, z = z_raw; the robot turns about z only.
        z_raw = _rounded_int16(math.degrees(motion.w_rad_s) / p.GYRO_DEG_S_PER_DIGIT)
        floor, drop = 2400, 40  # cliff ADC counts over the floor and over an edge
        return p.encode(
            self._basic_sensor_data(left_m_s, right_m_s),
            p.DockingIR(0, 0, 0),
            p.Inertial(
                angle=_rounded_int16(math.degrees(motion.gyro_heading_rad) * 100),
                angle_rate=_rounded_int16(math.degrees(motion.w_rad_s) * 100),
            ),
            p.CliffADC(*(drop if self._cliff & bit else floor for bit in _CLIFF_BITS)),
            p.Current(min(255, 5 + round(abs(left_m_s) * 60)), min(255, 5 + round(abs(right_m_s) * 60))),
            p.RawGyro(self._packets_emitted & 0xFF, ((0, 0, z_raw),) * samples),
            p.GeneralPurposeInput(0),
        )

    def _basic_sensor_data(self, left_m_s: float, right_m_s: float) -> p.BasicSensorData:
        """Timestamp, contact sensors, encoders, PWM (100 at 0.7 m/s), the buttons held now, battery."""
        now = self._time_s
        buttons = 0
        for bit, until in list(self._buttons_until.items()):
            if now < until:
                buttons |= bit
            else:
                del self._buttons_until[bit]
        return p.BasicSensorData(
            timestamp_ms=round(now * 1000) & 0xFFFF,
            bumper=self._bumper,
            wheel_drop=self._wheel_drop,
            cliff=self._cliff,
            left_encoder=round(self._motion.left_m * TICKS_PER_M) & 0xFFFF,
            right_encoder=round(self._motion.right_m * TICKS_PER_M) & 0xFFFF,
            left_pwm=max(-100, min(100, round(left_m_s / 0.7 * 100))),
            right_pwm=max(-100, min(100, round(right_m_s / 0.7 * 100))),
            buttons=buttons,
            charger=p.BasicSensorData.DISCHARGING,
            battery=max(0, min(255, round(self.battery_v * 10))),
            overcurrent=0,
        )
